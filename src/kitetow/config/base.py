"""Strict configuration base: unknown keys and wrong types are errors that name the key."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """A configuration file or value is invalid. The message names file, key path and value."""


#: Error type of a rule that spans sections (raised with ``pydantic_core.PydanticCustomError``
#: and the context ``key`` = the key path to name, ``value`` = its value).
KEY_ERROR = "kitetow_key"


class StrictModel(BaseModel):
    """Frozen pydantic model that rejects unknown keys and non-finite numbers (nan, inf).

    No physical parameter, duration or count of kitetow is meaningful as nan or infinity: the
    kernels would run every episode to a non-finite state and still report it complete.
    """

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=False, validate_default=True, allow_inf_nan=False
    )


def _key_path(loc: tuple[int | str, ...], data: Any) -> str:
    """``loc`` as the key path of the file: the tags pydantic adds for a model chosen by a
    key (``wind.gridded.path`` for ``kind = "gridded"``) are dropped when ``data`` is given."""
    parts = []
    for part in loc:
        if isinstance(data, dict) and part not in data and part in data.values():
            continue  # the tag of a discriminated union, not a key of the file
        parts.append(str(part))
        if isinstance(data, dict):
            data = data.get(part)
        elif isinstance(data, list | tuple) and isinstance(part, int) and part < len(data):
            data = data[part]
        else:
            data = None
    return ".".join(parts) or "<root>"


def format_validation_error(
    err: ValidationError, source: str | Path | None = None, data: Any = None
) -> str:
    """Turn a pydantic error into lines ``file: key.path = value: rule`` (``data``: the input
    that was validated, to name keys as they are written)."""
    where = f"{source}: " if source is not None else ""
    lines = []
    for e in err.errors():
        loc = _key_path(tuple(e["loc"]), data)
        value: Any = e.get("input", None)
        if e["type"] == KEY_ERROR:
            ctx = e.get("ctx", {})
            loc, value = str(ctx.get("key", loc)), ctx.get("value", value)
        if e["type"] == "extra_forbidden":
            lines.append(
                f"{where}{loc} = {value!r}: unknown key (check the spelling; see docs/config.md)"
            )
        elif e["type"] == "missing":
            lines.append(f"{where}{loc}: required key is missing")
        elif e["type"] == "union_tag_not_found":
            key = e.get("ctx", {}).get("discriminator", "kind").strip("'")
            lines.append(f"{where}{loc}.{key}: required key is missing (it selects the model)")
        elif e["type"] == KEY_ERROR and e["msg"].startswith(f"{loc} = "):
            lines.append(f"{where}{e['msg']}")  # the message names the key and the value
        else:
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"{where}{loc} = {shown}: {e['msg']}")
    if len(lines) == 1:
        return f"invalid configuration: {lines[0]}"
    return "invalid configuration:\n  " + "\n  ".join(lines)
