"""File reading helpers shared by every layer (base layer: imports nothing of kitetow)."""

from __future__ import annotations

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
