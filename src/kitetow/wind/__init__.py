"""Wind sources behind one interface (:class:`~kitetow.wind.base.WindSource`).

:func:`make_wind` builds the source named by the ``kind`` of a wind configuration.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from kitetow.wind.analytic import ConstantWind, LinearWind, LogNoiseWind, LogWind
from kitetow.wind.base import WindSource

BatchMode = Literal["fused", "staged", "prefetched"]


@dataclass(frozen=True)
class WindKind:
    """One registered wind kind: the ``kind`` key of a ``[wind]`` section and its source."""

    #: The ``kind`` of the configuration section (``config/_registry.WIND_KINDS`` lists them).
    kind: str
    #: ``factory(config_section) -> WindSource``.
    factory: Callable[[Any], WindSource]
    #: How the SIMD batch kernel samples it with semi-implicit Euler (what its sources say of
    #: themselves, :func:`kitetow.physics.batch.batch_wind`): ``fused`` into the vectorised
    #: step, ``staged`` (cell cached per lane), ``prefetched`` per lane before each step.
    batch_mode: BatchMode
    #: One line for listings.
    description: str = ""


#: Every wind kind by name.
REGISTRY: dict[str, WindKind] = {}


def register_wind(
    kind: str,
    factory: Callable[[Any], WindSource],
    batch_mode: BatchMode = "prefetched",
    description: str = "",
) -> None:
    """Register ``factory(config_section) -> WindSource`` as the wind ``kind``."""
    REGISTRY[kind] = WindKind(kind, factory, batch_mode, description)


def _analytic_mode(cls: type[WindSource]) -> BatchMode:
    return "fused" if cls.vectorisable and not cls.stochastic else "prefetched"


for _cls, _text in (
    (ConstantWind, "uniform wind"),
    (LinearWind, "u = u0 + shear z"),
    (LogWind, "logarithmic profile"),
    (LogNoiseWind, "logarithmic profile plus white noise"),
):
    register_wind(_cls.kind, _cls.from_config, _analytic_mode(_cls), _text)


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


register_wind("gridded", _gridded_factory, "staged", "frames of a gridded flow (netCDF)")
register_wind("synthetic", _synthetic_factory, "staged", "synthetic Mann-model turbulence")


def make_wind(cfg: Any) -> WindSource:
    """Build the wind source described by a wind configuration section."""
    try:
        entry = REGISTRY[cfg.kind]
    except KeyError:
        raise ValueError(
            f"unknown wind kind {cfg.kind!r}; valid: {', '.join(sorted(REGISTRY))}"
        ) from None
    return entry.factory(cfg)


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
    k for k, e in REGISTRY.items() if e.batch_mode == "fused"
)


def wind_kinds() -> tuple[str, ...]:
    """Registered wind kinds."""
    return tuple(sorted(REGISTRY))


__all__ = [
    "REGISTRY",
    "VECTORISABLE_KINDS",
    "ConstantWind",
    "LinearWind",
    "LogNoiseWind",
    "LogWind",
    "WindKind",
    "WindSource",
    "check_wind",
    "make_wind",
    "register_wind",
    "wind_kinds",
]
