"""Checks and creation of the output paths of a command: refused before any work when
they cannot be used, removed again when the command fails.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(ValueError):
    """An output path cannot be used: it is a file, it cannot be created, or it holds files
    that would be replaced. The message names the option, the path and what was expected."""


def _listing(names: Collection[str], n: int = 3) -> str:
    shown = sorted(names)[:n]
    more = len(names) - len(shown)
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def _check_creatable(path: Path, option: str) -> None:
    """``OutputError`` unless the nearest existing ancestor of ``path`` is a writable directory."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{option} {path}: cannot be created, {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: cannot be created, {parent} is not writable")


def check_output_dir(
    path: str | Path,
    option: str = "--out",
    *,
    own: Collection[str] = (),
    overwrite: bool = False,
) -> Path:
    """Check, before any work, that the directory ``path`` can receive a command's outputs.

    ``path`` may be missing (it is created later, with its parents) or an empty directory. A
    directory that holds other entries is refused, and one that holds some of the command's
    own outputs ``own`` (names of files or folders) is refused too unless ``overwrite`` is
    given: then those outputs are replaced and the other entries are left alone. Raises
    :class:`OutputError` naming ``option`` and ``path``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file; expected a directory (new or empty)")
    if not path.exists():
        _check_creatable(path, option)
        return path
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: directory is not writable")
    entries = {p.name for p in path.iterdir()}
    if not entries or overwrite:
        return path
    clash = entries & set(own)
    if clash:
        raise OutputError(
            f"{option} {path}: holds outputs of an earlier run ({_listing(clash)}); give "
            "--overwrite to replace them, or another directory"
        )
    raise OutputError(
        f"{option} {path}: directory is not empty ({_listing(entries)}); expected a new or "
        "empty directory (--overwrite writes into it anyway)"
    )


def check_output_file(path: str | Path, option: str = "--out", *, overwrite: bool = False) -> Path:
    """Check, before any work, that the file ``path`` can be written: not a directory, its
    folder can be made, and not an existing file unless ``overwrite``. Raises
    :class:`OutputError` naming ``option`` and ``path``."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a directory; expected a file name")
    if path.exists():
        if not overwrite:
            raise OutputError(
                f"{option} {path}: file exists; give --overwrite to replace it, or another name"
            )
        if not os.access(path, os.W_OK):
            raise OutputError(f"{option} {path}: file is not writable")
        return path
    _check_creatable(path, option)
    return path


@contextmanager
def created_dir(path: str | Path) -> Iterator[Path]:
    """Make ``path`` (with its parents) for the outputs of a command; if the block fails with
    an exception, remove what was made here (nothing is left of a failed command). A
    directory that existed before is kept, whatever happens."""
    path = Path(path)
    top: Path | None = None
    probe = path
    while not probe.exists():
        top = probe
        if probe == probe.parent:
            break
        probe = probe.parent
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except Exception:
        if top is not None:
            shutil.rmtree(top, ignore_errors=True)
        raise
