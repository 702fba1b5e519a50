"""File helpers shared by every layer (base layer: imports nothing of kitetow)."""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Callable, Iterator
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


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> None:
    """Create or replace ``path`` atomically: ``write(tmp)`` writes a temporary file beside it
    (a name of its own per process and call), which is fsynced and renamed onto ``path``, then
    the folder is fsynced. A reader sees the old file or the new one, never a part of one; if
    ``write`` raises, the temporary file is removed and ``path`` is untouched. The one atomic
    writer of the package (JSON, ``.npz`` archives, netCDF wind files, model files)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def write_json(path: Path, data: dict[str, Any], *, sort_keys: bool = True) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically (:func:`atomic_write`)."""
    text = json.dumps(data, indent=2, sort_keys=sort_keys) + "\n"
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def savez(path: str | Path, arrays: dict[str, Any]) -> None:
    """``numpy.savez`` of ``arrays`` to ``path`` atomically (:func:`atomic_write`); the name is
    kept as given (numpy adds ``.npz`` only to a name it opens itself)."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    atomic_write(path, write)
