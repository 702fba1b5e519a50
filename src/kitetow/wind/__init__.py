"""Wind sources behind one interface (:class:`~kitetow.wind.base.WindSource`).

:func:`make_wind` builds the source named by the ``kind`` of a wind configuration.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from kitetow.wind.analytic import ConstantWind, LinearWind, LogNoiseWind, LogWind
from kitetow.wind.base import WindSource

_FACTORIES: dict[str, Callable[[Any], WindSource]] = {
    "constant": ConstantWind.from_config,
    "linear": LinearWind.from_config,
    "log": LogWind.from_config,
    "lognoise": LogNoiseWind.from_config,
}


def register_wind(kind: str, factory: Callable[[Any], WindSource]) -> None:
    """Register a factory ``factory(config_section) -> WindSource`` for ``kind``."""
    _FACTORIES[kind] = factory


def _gridded_factory(cfg: Any) -> WindSource:
    # Imported on first use: reading netCDF pulls in xarray and h5netcdf.
    gridded = importlib.import_module("kitetow.wind.gridded")
    if not cfg.path.is_file():
        what = "is a directory" if cfg.path.is_dir() else "no such file"
        raise gridded.GriddedWindError(
            f"wind.path = '{cfg.path}': {what}; expected a gridded wind file (netCDF-4, see "
            "docs/wind.md)"
        )
    source = gridded.GriddedWind.from_config(cfg)
    return source.mean_profile() if cfg.frozen_mean else source


def _synthetic_factory(cfg: Any) -> WindSource:
    # Imported on first use: generation needs the optional hipersim package.
    synthetic = importlib.import_module("kitetow.wind.synthetic")
    source = synthetic.SyntheticWind.from_config(cfg)
    return source.mean_profile() if cfg.frozen_mean else source


register_wind("gridded", _gridded_factory)
register_wind("synthetic", _synthetic_factory)


def make_wind(cfg: Any) -> WindSource:
    """Build the wind source described by a wind configuration section."""
    try:
        factory = _FACTORIES[cfg.kind]
    except KeyError:
        raise ValueError(
            f"unknown wind kind {cfg.kind!r}; valid: {', '.join(sorted(_FACTORIES))}"
        ) from None
    return factory(cfg)


def check_wind(cfg: Any) -> None:
    """Make the checks that building the source of ``cfg`` makes, without generating a field:
    a gridded file is read and validated; a synthetic field needs its optional extra (it is
    generated, or found in the cache, when a run starts)."""
    if cfg.kind == "synthetic":
        importlib.import_module("kitetow.wind.synthetic")._hipersim()
        return
    make_wind(cfg)


#: Kinds whose sampler the SIMD batch kernel fuses into its vectorised step (the sources'
#: own :attr:`~kitetow.wind.base.WindSource.vectorisable`).
VECTORISABLE_KINDS: tuple[str, ...] = tuple(
    c.kind for c in (ConstantWind, LinearWind, LogWind, LogNoiseWind) if c.vectorisable
)


def wind_kinds() -> tuple[str, ...]:
    """Registered wind kinds."""
    return tuple(sorted(_FACTORIES))


__all__ = [
    "VECTORISABLE_KINDS",
    "ConstantWind",
    "LinearWind",
    "LogNoiseWind",
    "LogWind",
    "WindSource",
    "check_wind",
    "make_wind",
    "register_wind",
    "wind_kinds",
]
