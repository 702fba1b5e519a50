"""Content-addressed cache of generated wind fields.

A generated field is stored as ``<cache_dir>/<kind>-<digest>.nc`` where ``digest`` is the first
16 hex digits of a SHA-256 over exactly the parameters that determine the field (canonical
JSON, sorted keys). Changing any of them names a different file instead of silently loading an
old one; a second request with the same parameters is a file lookup.

The cache directory is ``$KITETOW_CACHE`` if set, else ``~/.cache/kitetow``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any


def cache_dir() -> Path:
    """The cache directory (created on demand)."""
    root = os.environ.get("KITETOW_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "kitetow"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _canonical(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)  # exact, so 0.1 and 0.1000000001 differ
    if isinstance(obj, Path):
        return str(obj)
    return obj


def param_digest(params: dict[str, Any]) -> str:
    """16 hex digits identifying ``params`` (order of keys does not matter)."""
    text = json.dumps(_canonical(params), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def cached_path(kind: str, params: dict[str, Any], suffix: str = ".nc") -> Path:
    """Where the field of ``kind`` made with ``params`` is (or will be) cached."""
    return cache_dir() / f"{kind}-{param_digest(params)}{suffix}"
