"""Configuration of the kite, tether, vehicle, aerodynamics, atmosphere and integrator.

Defaults are the spec's recommended faithful set (run ``norail_final2`` of the paper).
Every field documents its unit in brackets. Angles are in degrees only in fields named
``*_deg``; they are converted once, by the properties ending in ``_rad``.
"""

from __future__ import annotations

import itertools
import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from kitetow.config.base import StrictModel
from kitetow.constants import AIR_DENSITY, DEG, GRAVITY

#: Spec section 1.4 (Fagiano et al. 2010 via Orzan's constants1.h): the 8-point table of the paper runs.
PAPER_ALPHA_DEG = (6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0)
PAPER_CL = (0.65, 0.75, 0.82, 0.90, 1.00, 1.08, 1.10, 1.05)
PAPER_CD = (0.05, 0.07, 0.09, 0.10, 0.13, 0.18, 0.18, 0.21)


class KiteConfig(StrictModel):
    """The kite, a point mass."""

    mass: float = Field(1.0, gt=0, description="kite mass m [kg]")
    area: float = Field(5.0, gt=0, description="kite reference area A [m^2]")


class TetherConfig(StrictModel):
    """The tether: inextensible, massless, straight (a rigid constraint |x_k - x_v| = R)."""

    length: float = Field(50.0, gt=0, description="tether length R [m]")


class VehicleConfig(StrictModel):
    """The towed vehicle on the ground plane z = 0."""

    mass: float = Field(40.0, gt=0, description="vehicle mass M [kg]")
    friction_coefficient: float = Field(
        0.4, ge=0, description="Coulomb friction coefficient mu [-], static = kinetic (paper)"
    )
    motion: Literal["free", "rail"] = Field(
        "free", description="'free': moves in x and y (paper); 'rail': x only"
    )
    rest_speed: float = Field(
        1e-7, gt=0, description="speed below which the vehicle counts as at rest [m/s]"
    )
    stop_on_reversal: bool = Field(
        True,
        description=(
            "with friction (mu > 0), stop the vehicle when its velocity passes through zero within "
            "a step, so that static friction decides next (physically sound); false reproduces the "
            "original code, where kinetic friction flips sign and the velocity chatters"
        ),
    )


class AeroConfig(StrictModel):
    """Lift and drag coefficient table; the attack angle is only an index into it."""

    alpha_deg: tuple[float, ...] = Field(PAPER_ALPHA_DEG, description="attack angle grid [deg]")
    cl: tuple[float, ...] = Field(PAPER_CL, description="lift coefficient C_L at each alpha [-]")
    cd: tuple[float, ...] = Field(PAPER_CD, description="drag coefficient C_D at each alpha [-]")

    @field_validator("alpha_deg")
    @classmethod
    def _increasing(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) < 1:
            raise ValueError("the alpha table needs at least one entry")
        if any(b <= a for a, b in itertools.pairwise(v)):
            raise ValueError(f"alpha_deg must be strictly increasing, got {list(v)}")
        return v

    @field_validator("cd")
    @classmethod
    def _cd_nonnegative(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(c < 0 for c in v):
            raise ValueError(f"drag coefficients must be >= 0, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _same_length(self) -> AeroConfig:
        n = len(self.alpha_deg)
        if len(self.cl) != n or len(self.cd) != n:
            raise ValueError(
                f"alpha_deg, cl and cd must have the same length, got {n}, {len(self.cl)}, {len(self.cd)}"
            )
        return self

    @property
    def alpha_rad(self) -> tuple[float, ...]:
        """The attack angle grid [rad]."""
        return tuple(a * DEG for a in self.alpha_deg)


class AtmosphereConfig(StrictModel):
    """Gravity and air."""

    gravity: float = Field(GRAVITY, ge=0, description="gravitational acceleration g [m/s^2]")
    air_density: float = Field(AIR_DENSITY, ge=0, description="air density rho [kg/m^3]")


class IntegratorConfig(StrictModel):
    """Time integration of the equations of motion."""

    scheme: str = Field(
        "semi_implicit_euler",
        description="registered integrator name (kitetow.physics.integrators.INTEGRATORS)",
    )
    dt: float = Field(1e-3, gt=0, le=0.05, description="physics time step h [s]")

    @field_validator("scheme")
    @classmethod
    def _known(cls, v: str) -> str:
        from kitetow.config._registry import INTEGRATOR_NAMES

        if v not in INTEGRATOR_NAMES:
            raise ValueError(f"unknown integrator {v!r}; valid: {', '.join(INTEGRATOR_NAMES)}")
        return v


class InitialConfig(StrictModel):
    """Initial state of an episode: system at rest, tether at (theta0, phi0)."""

    theta0_deg: float = Field(
        60.0, ge=0, lt=90, description="tether polar angle from the vertical at t=0 [deg] (pi/3)"
    )
    phi0_deg: float = Field(0.0, ge=-180, le=180, description="tether azimuth from +x at t=0 [deg]")
    vehicle_x_range: tuple[float, float] = Field(
        (0.0, 100.0), description="vehicle start x drawn uniformly in [lo, hi) [m]"
    )
    vehicle_y_range: tuple[float, float] = Field(
        (-20.0, 20.0), description="vehicle start y drawn uniformly in [lo, hi) [m]"
    )
    alpha0_deg: float | Literal["random"] = Field(
        20.0, description="initial attack angle [deg] (a grid value) or 'random'"
    )
    psi0_deg: float | Literal["random"] = Field(
        0.0, description="initial bank angle [deg] (a grid value) or 'random'"
    )

    @field_validator("vehicle_x_range", "vehicle_y_range")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[1] < v[0]:
            raise ValueError(f"range must be (lo, hi) with lo <= hi, got {list(v)}")
        return v

    @property
    def theta0_rad(self) -> float:
        """Initial polar angle [rad]."""
        return self.theta0_deg * DEG

    @property
    def phi0_rad(self) -> float:
        """Initial azimuth [rad]."""
        return self.phi0_deg * DEG


class ControlConfig(StrictModel):
    """Decision timing and the bank-angle grid (the attack-angle grid is the aero table)."""

    decision_interval: float = Field(0.25, gt=0, description="time between decisions [s]")
    psi_min_deg: float = Field(-15.0, ge=-90, le=90, description="lowest bank angle [deg]")
    psi_max_deg: float = Field(15.0, ge=-90, le=90, description="highest bank angle [deg]")
    psi_step_deg: float = Field(3.0, gt=0, description="bank angle step Delta psi [deg]")

    @model_validator(mode="after")
    def _grid(self) -> ControlConfig:
        n = (self.psi_max_deg - self.psi_min_deg) / self.psi_step_deg
        if n < 0 or abs(n - round(n)) > 1e-9:
            raise ValueError(
                "psi_max_deg - psi_min_deg must be a non-negative multiple of psi_step_deg, got "
                f"{self.psi_min_deg}..{self.psi_max_deg} step {self.psi_step_deg}"
            )
        return self

    @property
    def psi_deg(self) -> tuple[float, ...]:
        """The bank angle grid [deg]."""
        n = round((self.psi_max_deg - self.psi_min_deg) / self.psi_step_deg)
        return tuple(self.psi_min_deg + i * self.psi_step_deg for i in range(n + 1))

    @property
    def psi_rad(self) -> tuple[float, ...]:
        """The bank angle grid [rad]."""
        return tuple(p * DEG for p in self.psi_deg)


class EpisodeConfig(StrictModel):
    """Episode length and termination."""

    duration: float = Field(350.0, gt=0, description="training episode length T [s]")
    crash_height: float = Field(
        1.0, description="the episode ends (crash) when the kite height z_k <= this [m]"
    )

    def n_decisions(self, decision_interval: float) -> int:
        """Decisions in a full episode: T/dt_dec + 1 (the last integrates one physics step)."""
        return math.floor(self.duration / decision_interval + 1e-9) + 1
