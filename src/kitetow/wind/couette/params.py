"""The parameters of a generated Couette field (SI units), the presets and their parsing.

:class:`CouetteParams` holds everything that determines a field (hashed for the cache);
:data:`PRESETS` are the named sets of ``kitetow wind couette --preset``; :func:`couette_params`
and :func:`parse_assignments` turn a preset and ``KEY=VALUE`` overrides into validated
parameters (:class:`~kitetow.config.base.ConfigError` naming the field otherwise).
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

from pydantic import Field, ValidationError, model_validator

from kitetow.config.base import ConfigError, StrictModel, format_validation_error

#: The ``kind`` of a Couette file and of its cache entry.
KIND = "couette"


class CouetteParams(StrictModel):
    """Everything that determines a generated Couette field (SI units; hashed for the cache).

    ``Re = U_W (H/2) / (2 nu)``; the code's time unit is ``H / U_W`` seconds.
    """

    Re: float = Field(
        2000.0, gt=0, description="Reynolds number U_W delta / (2 nu), delta = H/2 [-]"
    )
    nx: int = Field(48, ge=4, description="Fourier modes in x (even) [-]")
    ny: int = Field(48, ge=4, description="Fourier modes in y (even) [-]")
    nz: int = Field(48, ge=8, description="Chebyshev modes in z [-]")
    Lx: float = Field(100.0 * math.pi, gt=0, description="streamwise period [m] (2 pi delta)")
    Ly: float = Field(50.0 * math.pi, gt=0, description="spanwise period [m] (pi delta)")
    H: float = Field(100.0, gt=0, description="wall distance [m]")
    U_W: float = Field(30.0, gt=0, description="speed of the top wall [m/s]")
    sgs_coefficient: float = Field(
        0.0, ge=0, le=0.5, description="Smagorinsky constant C_s; 0 = DNS [-]"
    )
    out_nx: int | None = Field(None, ge=2, description="output points in x (None: nx) [-]")
    out_ny: int | None = Field(None, ge=2, description="output points in y (None: ny) [-]")
    out_nz: int = Field(31, ge=2, description="output heights, uniform in [0, out_z_max] [-]")
    out_z_max: float = Field(60.0, gt=0, description="highest output height above ground [m]")
    frame_interval: float = Field(0.2, gt=0, description="time between frames [s]")
    record_duration: float = Field(600.0, gt=0, description="length of the record [s]")
    spinup_mode: Literal["detect", "fixed"] = Field(
        "detect", description="'detect': until statistically steady; 'fixed': exactly min_spinup"
    )
    min_spinup: float = Field(100.0, ge=0, description="shortest spin-up [s]")
    max_spinup: float = Field(1000.0, gt=0, description="longest spin-up before giving up [s]")
    steady_window: float = Field(
        80.0, gt=0, description="averaging window of the steadiness test [s]"
    )
    steady_tol: float = Field(
        0.05, gt=0, description="relative change of windowed means accepted as steady [-]"
    )
    require_turbulence: bool = Field(
        True,
        description="fail if the flow is laminar when the spin-up ends (both spin-up modes)",
    )
    dt_max: float = Field(0.0833, gt=0, description="largest time step [s] (0.025 time units)")
    cfl_safety: float = Field(
        0.4, gt=0, le=20, description="CFL safety factor on the summed advective frequency [-]"
    )
    init_amplitude: float = Field(
        0.3, ge=0, description="initial disturbance amplitude, in units of U_W/2 [-]"
    )
    seed: int = Field(0, ge=0, description="seed of the initial disturbance")

    @model_validator(mode="after")
    def _check(self) -> CouetteParams:
        for name in ("nx", "ny"):
            if getattr(self, name) % 2:
                raise ValueError(f"{name} = {getattr(self, name)} must be even")
        if self.out_z_max > self.H:
            raise ValueError(
                f"out_z_max = {self.out_z_max} m exceeds the wall distance H = {self.H} m"
            )
        if self.record_duration < self.frame_interval:
            raise ValueError(
                f"record_duration = {self.record_duration} s is shorter than "
                f"frame_interval = {self.frame_interval} s"
            )
        if self.spinup_mode == "detect" and self.max_spinup < self.min_spinup:
            raise ValueError(
                f"max_spinup = {self.max_spinup} s is shorter than min_spinup = {self.min_spinup} s"
            )
        return self

    # ---------------------------------------------------------------- derived (not stored)
    @property
    def delta(self) -> float:
        """Half-height [m] (the length unit)."""
        return self.H / 2.0

    @property
    def velocity_unit(self) -> float:
        """U_W / 2 [m/s]."""
        return self.U_W / 2.0

    @property
    def time_unit(self) -> float:
        """delta / (U_W / 2) [s]."""
        return self.delta / self.velocity_unit

    @property
    def nu(self) -> float:
        """Kinematic viscosity [m^2/s]."""
        return self.U_W * self.delta / (2.0 * self.Re)

    @property
    def n_frames(self) -> int:
        """Number of recorded frames."""
        return round(self.record_duration / self.frame_interval)

    @property
    def output_shape(self) -> tuple[int, int, int]:
        """(nz, ny, nx) of one output frame."""
        return (self.out_nz, self.out_ny or self.ny, self.out_nx or self.nx)

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible dict of every field (the cache key)."""
        return self.model_dump(mode="json")


PRESETS: dict[str, CouetteParams] = {
    # Re_tau 66 (measured); a usable 120 s flow loop in about 4 min wall on 2 ranks.
    "quick": CouetteParams(
        Re=1000.0,
        nx=32,
        ny=32,
        nz=32,
        record_duration=120.0,
        min_spinup=100.0,
        max_spinup=800.0,
        steady_window=60.0,
        dt_max=0.125,
    ),
    # Re_tau about 116, marginally resolved DNS; 600 s of flow (3000 frames).
    # Output 32 x 36 x 25 (9.8 m x 4.4 m x 2.5 m, band-limited): the 0-50 m levels of the
    # 3000 frames hold 0.92 GB in the sampler (target <= 1 GB; docs/wind-couette.md).
    # A fixed 200 s spin-up (60 time units): Re_tau settles near 118 from about 200 s, while the
    # steadiness test on 80 s windows had not passed after 300 s (its 5 % tolerance is within
    # the turbulent fluctuation of this box). The CFL safety 0.5 lets the step reach the cap
    # of 0.083 s (0.4 held it at 0.06-0.07 s).
    "default": CouetteParams(
        out_nx=32, out_ny=36, out_nz=25, spinup_mode="fixed", min_spinup=200.0, cfl_safety=0.5
    ),
}


def couette_params(preset: str = "default", **overrides: Any) -> CouetteParams:
    """``PRESETS[preset]`` with some fields replaced, validated.

    Raises
    ------
    ConfigError
        Unknown preset, unknown field or invalid value (the message names it).
    """
    if preset not in PRESETS:
        raise ConfigError(
            f"preset = {preset!r}: unknown Couette preset; valid: {', '.join(PRESETS)}"
        )
    data = {**PRESETS[preset].to_dict(), **overrides}
    try:
        return CouetteParams.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, f"couette preset {preset!r}")) from None


def parse_assignments(items: list[str]) -> dict[str, Any]:
    """``["Re=1500", "out_nz=21"]`` -> ``{"Re": 1500, "out_nz": 21}`` (values parsed as JSON,
    else kept as strings)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{item!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def describe(p: CouetteParams) -> str:
    """The parameters that decide whether a run is stable, for error messages."""
    return (
        f"Re={p.Re:g}, grid {p.nx}x{p.ny}x{p.nz}, box {p.Lx:.1f}x{p.Ly:.1f}x{p.H:g} m, "
        f"sgs_coefficient={p.sgs_coefficient:g}, dt_max={p.dt_max:g} s, cfl_safety={p.cfl_safety:g}"
    )
