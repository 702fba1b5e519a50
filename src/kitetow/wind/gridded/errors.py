"""The error of every gridded-wind module: an invalid file, array or option."""

from __future__ import annotations


class GriddedWindError(ValueError):
    """A gridded wind file or array is invalid; the message names the file and the variable."""
