"""File helpers shared by every layer (base layer: imports nothing of kitetow)."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


@contextmanager
def open_npz(path: str | Path) -> Iterator[Any]:
    """``numpy.load`` of the ``.npz`` archive ``path`` (no pickles), closed on leaving.

    The file is opened here, not by numpy: ``numpy.load`` hands the file it opened to the
    archive before reading it, and leaves it open when a damaged archive (a truncated
    checkpoint, say) fails to read. Raises what ``numpy.load`` raises (``OSError``,
    ``ValueError``, ``zipfile.BadZipFile``, ``EOFError``).
    """
    with Path(path).open("rb") as fh, np.load(fh, allow_pickle=False) as z:
        yield z


def fsync_dir(folder: Path) -> None:
    """fsync a directory so that a rename in it is durable (no-op where unsupported)."""
    try:
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def write_json(path: Path, data: dict[str, Any], *, sort_keys: bool = True) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically: a temporary file beside it,
    fsync, rename, fsync of the folder (a reader sees the old file or the new one)."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2, sort_keys=sort_keys)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)
