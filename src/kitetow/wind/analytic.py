"""Analytic winds (spec 2.1): uniform, linear shear, logarithmic, logarithmic + white noise."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from kitetow._jit import njit_inline
from kitetow._rng import normal_pair
from kitetow.config import ConstantWindConfig, LinearWindConfig, LogNoiseWindConfig, LogWindConfig
from kitetow.wind.base import WindSource


@njit_inline
def constant_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """u = (u_x, u_y, u_z) everywhere. ``data = (velocity[3],)``."""
    v = data[0]
    return v[0], v[1], v[2]


@njit_inline
def linear_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """u_x = v_ground + shear z. ``data = ([v_ground, shear],)``."""
    c = data[0]
    return c[0] + c[1] * z, 0.0, 0.0


@njit_inline
def _log_profile(v_ref: float, z0: float, z: float) -> float:
    # Zero at and below the roughness length (the spec's formula would turn negative there).
    return v_ref * np.log(z / z0) if z > z0 else 0.0


@njit_inline
def log_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """u_x = v_ref ln(z / z0) for z > z0, else 0. ``data = ([v_ref, z0],)``."""
    c = data[0]
    return _log_profile(c[0], c[1], z), 0.0, 0.0


@njit_inline
def lognoise_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """Log profile plus independent N(0, sigma_i^2) noise at every call (white noise).

    ``data = ([v_ref, z0, sigma_x, sigma_y, sigma_z],)``. The noise is drawn from the
    environment's own generator ``rng``.
    """
    c = data[0]
    n1, n2 = normal_pair(rng)
    n3, _ = normal_pair(rng)
    return _log_profile(c[0], c[1], z) + c[2] * n1, c[3] * n2, c[4] * n3


class _ArrayWind(WindSource):
    """A source whose data is one float64 parameter array."""

    _kernel: Callable[..., tuple[float, float, float]]

    def __init__(self, values: tuple[float, ...], names: tuple[str, ...]) -> None:
        self._values = np.asarray(values, dtype=np.float64)
        self._names = names
        if not np.all(np.isfinite(self._values)):
            raise ValueError(
                f"{self.kind} wind: non-finite parameter in {dict(zip(names, values, strict=True))}"
            )

    @property
    def kernel(self) -> Callable[..., tuple[float, float, float]]:
        return type(self)._kernel

    @property
    def data(self) -> tuple[Any, ...]:
        return (self._values,)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            **{n: float(v) for n, v in zip(self._names, self._values, strict=True)},
        }


class ConstantWind(_ArrayWind):
    """Uniform steady wind."""

    kind = "constant"
    vectorisable = True
    _kernel = constant_kernel

    def __init__(self, velocity: tuple[float, float, float] = (12.0, 0.0, 0.0)) -> None:
        super().__init__(tuple(velocity), ("u_x", "u_y", "u_z"))

    @classmethod
    def from_config(cls, cfg: ConstantWindConfig) -> ConstantWind:
        """Build from its configuration section."""
        return cls(cfg.velocity)


class LinearWind(_ArrayWind):
    """Linear shear."""

    kind = "linear"
    vectorisable = True
    _kernel = linear_kernel

    def __init__(self, v_ground: float = 8.0, shear: float = 0.14) -> None:
        super().__init__((v_ground, shear), ("v_ground", "shear"))

    @classmethod
    def from_config(cls, cfg: LinearWindConfig) -> LinearWind:
        """Build from its configuration section."""
        return cls(cfg.v_ground, cfg.shear)


class LogWind(_ArrayWind):
    """Logarithmic profile."""

    kind = "log"
    _kernel = log_kernel

    def __init__(self, v_ref: float = 2.4, z0: float = 0.1) -> None:
        if z0 <= 0:
            raise ValueError(f"log wind: z0 must be > 0 m, got {z0}")
        super().__init__((v_ref, z0), ("v_ref", "z0"))

    @classmethod
    def from_config(cls, cfg: LogWindConfig) -> LogWind:
        """Build from its configuration section."""
        return cls(cfg.v_ref, cfg.z0)


class LogNoiseWind(_ArrayWind):
    """Logarithmic profile plus white Gaussian noise."""

    kind = "lognoise"
    stochastic = True
    _kernel = lognoise_kernel

    def __init__(
        self,
        v_ref: float = 2.4,
        z0: float = 0.1,
        sigma: tuple[float, float, float] = (1.5, 0.1, 0.1),
    ) -> None:
        if z0 <= 0:
            raise ValueError(f"lognoise wind: z0 must be > 0 m, got {z0}")
        if min(sigma) < 0:
            raise ValueError(f"lognoise wind: sigma must be >= 0 m/s, got {list(sigma)}")
        super().__init__((v_ref, z0, *sigma), ("v_ref", "z0", "sigma_x", "sigma_y", "sigma_z"))

    @classmethod
    def from_config(cls, cfg: LogNoiseWindConfig) -> LogNoiseWind:
        """Build from its configuration section."""
        return cls(cfg.v_ref, cfg.z0, cfg.sigma)
