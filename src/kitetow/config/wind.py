"""Wind configuration: one model per wind kind, chosen by the ``kind`` key.

All velocities are in m/s in the world frame (x streamwise, y spanwise, z up), heights in m.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from pydantic import Field, model_validator
from pydantic_core import PydanticCustomError

from kitetow.config.base import KEY_ERROR, StrictModel
from kitetow.config.physics import TetherConfig

#: ``z_max = "tether"``: the highest held height is the tether length of the configuration.
Z_MAX_TETHER: Literal["tether"] = "tether"
#: A held-height limit: metres (> 0), ``"tether"``, or None (every level).
ZMax = Annotated[float, Field(gt=0)] | Literal["tether"] | None


def z_max_m(z_max: ZMax, tether_length: float | None = None) -> float | None:
    """The highest held height [m] for a ``z_max`` setting.

    ``"tether"`` is ``tether_length``; a section validated on its own (outside a
    :class:`~kitetow.config.Config`, which resolves it from its ``tether`` section) uses the
    default tether length.
    """
    if z_max == Z_MAX_TETHER:
        if tether_length is None:
            tether_length = float(TetherConfig.model_fields["length"].default)
        return float(tether_length)
    return None if z_max is None else float(z_max)


_W = TypeVar("_W", bound=StrictModel)


def resolve_z_max(wind: _W, tether_length: float) -> _W:
    """``wind`` with ``z_max = "tether"`` replaced by ``tether_length`` [m] (other winds as given).

    Raises a key error (``wind.z_max``, shown by :class:`~kitetow.config.ConfigError`) when
    ``z_max`` is below the tether length: the kite flies up to the tether length, and the
    levels above ``z_max`` are not held.
    """
    z_max = getattr(wind, "z_max", None)
    if z_max == Z_MAX_TETHER:
        return wind.model_copy(update={"z_max": float(tether_length)})
    if z_max is not None and float(z_max) < tether_length:
        raise PydanticCustomError(
            KEY_ERROR,
            "below the tether length (tether.length = {tether} m): the kite flies up to "
            '{tether} m and only the levels up to z_max are held; use z_max = "tether" '
            "(the default) or a height of at least {tether} m",
            {"key": "wind.z_max", "value": z_max, "tether": tether_length},
        )
    return wind


class ConstantWindConfig(StrictModel):
    """Uniform, steady wind (the spec's ``const``; 12 m/s along x is the smoke-test wind)."""

    kind: Literal["constant"] = "constant"
    velocity: tuple[float, float, float] = Field(
        (12.0, 0.0, 0.0), description="wind vector (u_x, u_y, u_z) [m/s]"
    )


class LinearWindConfig(StrictModel):
    """Linear shear u_x = v_ground + shear * z (the spec's ``lin``)."""

    kind: Literal["linear"] = "linear"
    v_ground: float = Field(8.0, description="streamwise wind at z = 0 [m/s]")
    shear: float = Field(0.14, description="vertical gradient du_x/dz [1/s]")


class LogWindConfig(StrictModel):
    """Logarithmic profile u_x = v_ref ln(z / z0) for z > z0, else 0 (the spec's ``log``)."""

    kind: Literal["log"] = "log"
    v_ref: float = Field(2.4, description="friction-velocity scale u*/kappa [m/s]")
    z0: float = Field(0.1, gt=0, description="roughness length [m]")


class LogNoiseWindConfig(StrictModel):
    """Log profile plus independent Gaussian noise on each component at every physics step."""

    kind: Literal["lognoise"] = "lognoise"
    v_ref: float = Field(2.4, description="friction-velocity scale u*/kappa [m/s]")
    z0: float = Field(0.1, gt=0, description="roughness length [m]")
    sigma: tuple[float, float, float] = Field(
        (1.5, 0.1, 0.1), description="noise standard deviation per component [m/s]"
    )


class GriddedWindConfig(StrictModel):
    """Frames of a gridded flow (netCDF) sampled at the kite, periodic in x and y.

    See ``docs/wind.md`` for the file format and the sampling rules.
    """

    kind: Literal["gridded"] = "gridded"
    path: Path = Field(..., description="netCDF file with u, v, w on (time, z, y, x) [m/s]")
    time_interpolation: Literal["hold", "linear"] = Field(
        "hold",
        description="between frames: 'hold' = zero-order hold (paper), 'linear' = linear in time",
    )
    amplification: float = Field(1.0, gt=0, description="factor on every velocity component [-]")
    random_time_offset: bool = Field(
        False,
        description="start each episode at a flow time drawn in [0, series length) [s] (seeded)",
    )
    z_offset: float = Field(
        0.0,
        description="height of the ground in the file's z coordinate [m] (z_file = z + z_offset)",
    )
    z_max: ZMax = Field(
        Z_MAX_TETHER,
        description=(
            "highest height above ground the kite can reach [m]; only levels up to the first one "
            "at or above it are held in memory; 'tether' = the tether length (resolved when the "
            "configuration is loaded, so a dumped file shows the number); at least the tether "
            "length; null keeps every level"
        ),
    )

    @property
    def z_max_m(self) -> float | None:
        """``z_max`` as the loader uses it [m] (see :func:`z_max_m`)."""
        return z_max_m(self.z_max)

    frozen_mean: bool = Field(
        False,
        description=(
            "replace the flow by its mean profile: at each level the average over x, y and "
            "time, the same at every point and time (the flow's shear without its turbulence)"
        ),
    )

    below_first_level: Literal["wall", "clamp"] = Field(
        "wall",
        description=(
            "below the lowest level: 'wall' = linear to zero at the ground (no slip), "
            "'clamp' = the values of the lowest level [-]"
        ),
    )


class CouetteProfile(StrictModel):
    """S-shaped plane-Couette mean profile from two mirrored wall laws.

    u(z) = U_W/2 [1 + (g(z) - g(H - z)) / g(H)],  g(z) = ln(1 + z / z0),

    so u = 0 at the ground, U_W at the top wall (z = H) and U_W/2 at mid-channel.
    The defaults give about 10 m/s at 2 m, 13 m/s at 20 m and 15 m/s at 50 m (spec 2.4).
    """

    shape: Literal["couette"] = "couette"
    wall_speed: float = Field(30.0, gt=0, description="speed of the top wall U_W [m/s]")
    channel_height: float = Field(100.0, gt=0, description="wall-to-wall height H [m]")
    roughness_length: float = Field(
        0.001, gt=0, description="length z0 of the wall law ln(1 + z/z0) [m]"
    )


class LogProfile(StrictModel):
    """Wall law through a reference point: u(z) = u_ref ln(1 + z/z0) / ln(1 + z_ref/z0)."""

    shape: Literal["log"] = "log"
    u_ref: float = Field(15.5, description="mean wind at z_ref [m/s]")
    z_ref: float = Field(50.0, gt=0, description="reference height [m]")
    roughness_length: float = Field(0.01, gt=0, description="roughness length z0 [m]")


class TableProfile(StrictModel):
    """Tabulated mean profile, linear between the points and constant beyond them."""

    shape: Literal["table"] = "table"
    z: tuple[float, ...] = Field(..., min_length=2, description="heights, increasing [m]")
    u: tuple[float, ...] = Field(..., min_length=2, description="mean streamwise wind at z [m/s]")

    @model_validator(mode="after")
    def _check(self) -> TableProfile:
        if len(self.z) != len(self.u):
            raise ValueError(f"z has {len(self.z)} points but u has {len(self.u)}")
        if any(b <= a for a, b in zip(self.z, self.z[1:], strict=False)):
            raise ValueError(f"z must be strictly increasing, got {list(self.z)}")
        return self


MeanProfile = Annotated[CouetteProfile | LogProfile | TableProfile, Field(discriminator="shape")]


class RmsProfile(StrictModel):
    """Tabulated rms profiles of the three components (e.g. measured on a computed flow)."""

    z: tuple[float, ...] = Field(..., min_length=2, description="heights, increasing [m]")
    u: tuple[float, ...] = Field(..., min_length=2, description="rms of u' at z [m/s]")
    v: tuple[float, ...] = Field(..., min_length=2, description="rms of v' at z [m/s]")
    w: tuple[float, ...] = Field(..., min_length=2, description="rms of w' at z [m/s]")

    @model_validator(mode="after")
    def _check(self) -> RmsProfile:
        n = len(self.z)
        for name in ("u", "v", "w"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"z has {n} points but {name} has {len(getattr(self, name))}")
            if min(getattr(self, name)) < 0:
                raise ValueError(f"{name}: rms must be >= 0 m/s")
        if any(b <= a for a, b in zip(self.z, self.z[1:], strict=False)):
            raise ValueError(f"z must be strictly increasing, got {list(self.z)}")
        return self


class SyntheticParams(StrictModel):
    """Everything that determines a synthetic turbulent field (its cache key).

    A Mann-model box (``hipersim``) of fluctuations, periodic in x and y, is scaled to the
    target rms, damped to zero at the ground, added to the mean profile and advected as frozen
    turbulence at ``convection_speed`` (Taylor): frame k is the box shifted by k
    ``shift_cells`` cells along x, so the series is exactly periodic in time. See
    ``docs/wind.md``.
    """

    seed: int = Field(0, ge=0, description="seed of the Mann-model random numbers [-]")
    length_x: float = Field(314.159, gt=0, description="streamwise period of the box [m]")
    length_y: float = Field(157.080, gt=0, description="spanwise period of the box [m]")
    height: float = Field(60.0, gt=0, description="top of the box; levels from 0 to height [m]")
    nx: int = Field(96, ge=4, description="grid points along x [-]")
    ny: int = Field(48, ge=4, description="grid points along y [-]")
    nz: int = Field(31, ge=3, description="levels from z = 0 to height, uniform [-]")
    mean: MeanProfile = Field(CouetteProfile(), description="mean streamwise profile")
    intensity: float = Field(
        0.07, ge=0, description="streamwise turbulence intensity rms(u')/U at z_ref [-]"
    )
    z_ref: float = Field(
        50.0, gt=0, description="reference height of intensity and convection speed [m]"
    )
    rms_ratio: tuple[float, float] = Field(
        (0.75, 0.55), description="rms(v')/rms(u') and rms(w')/rms(u') [-]"
    )
    rms: tuple[float, float, float] | None = Field(
        None, description="explicit rms of (u', v', w') [m/s]; overrides intensity and rms_ratio"
    )
    rms_profile: RmsProfile | None = Field(
        None, description="rms profiles vs height; overrides rms, intensity and rms_ratio"
    )
    wall_damping_height: float = Field(
        2.0, ge=0, description="fluctuations are multiplied by tanh(z / this); 0: no damping [m]"
    )
    mann_length: float = Field(20.0, gt=0, description="Mann-model length scale L [m]")
    mann_gamma: float = Field(3.9, ge=0, description="Mann-model anisotropy Gamma [-]")
    convection_speed: float | None = Field(
        None, gt=0, description="frozen-turbulence advection speed [m/s]; null: mean u at z_ref"
    )
    shift_cells: int = Field(
        1, ge=1, description="cells the box moves along x per frame; must divide nx [-]"
    )

    @model_validator(mode="after")
    def _check(self) -> SyntheticParams:
        if self.nx % self.shift_cells:
            raise ValueError(f"shift_cells = {self.shift_cells} does not divide nx = {self.nx}")
        if min(self.rms_ratio) < 0:
            raise ValueError(f"rms_ratio must be >= 0, got {list(self.rms_ratio)}")
        if self.rms is not None and min(self.rms) < 0:
            raise ValueError(f"rms must be >= 0 m/s, got {list(self.rms)}")
        return self

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> SyntheticParams:
        """Parameters of a named preset (:data:`SYNTHETIC_PRESETS`), with some keys replaced."""
        try:
            base = SYNTHETIC_PRESETS[name]
        except KeyError:
            raise ValueError(
                f"unknown synthetic preset {name!r}; valid: {', '.join(sorted(SYNTHETIC_PRESETS))}"
            ) from None
        return cls.model_validate({**base, **overrides})


#: Named parameter sets for :class:`SyntheticParams` (only the keys that differ from defaults).
SYNTHETIC_PRESETS: dict[str, dict[str, Any]] = {
    # 2 pi x pi half-heights (the box that sustains Couette turbulence), dx = 3.3 m,
    # about 0.22 s per frame at 15 m/s: 96 frames, 164 MB.
    "default": {},
    # A quick, coarse field for tests and smoke runs (a few MB).
    "small": {"length_x": 100.0, "length_y": 50.0, "nx": 32, "ny": 16, "nz": 16},
    # The paper's 100.5 m cube in x and y (dx = 1.8 m as the DNS grid), 56 frames, 65 MB.
    "paper-cube": {"length_x": 100.531, "length_y": 100.531, "nx": 56, "ny": 56},
    # Finer: dx = 2.45 m, dz = 1.5 m, 128 frames, 520 MB.
    "fine": {"nx": 128, "ny": 64, "nz": 41},
}


class SyntheticWindConfig(StrictModel):
    """Synthetic Mann-model turbulence, generated on first use and cached by parameter hash."""

    kind: Literal["synthetic"] = "synthetic"
    params: SyntheticParams = Field(SyntheticParams(), description="field parameters (cache key)")
    time_interpolation: Literal["hold", "linear"] = Field(
        "hold",
        description="between frames: 'hold' = zero-order hold, 'linear' = linear in time",
    )
    amplification: float = Field(1.0, gt=0, description="factor on every velocity component [-]")
    random_time_offset: bool = Field(
        False,
        description="start each episode at a flow time drawn in [0, series length) [s] (seeded)",
    )
    frozen_mean: bool = Field(
        False,
        description=(
            "replace the flow by its mean profile: at each level the average over x, y and "
            "time, the same at every point and time (the flow's shear without its turbulence)"
        ),
    )
    z_max: ZMax = Field(
        Z_MAX_TETHER,
        description=(
            "highest height the kite can reach [m]; levels above the next one are dropped; "
            "'tether' = the tether length (resolved on load); at least the tether length"
        ),
    )

    @property
    def z_max_m(self) -> float | None:
        """``z_max`` as the loader uses it [m] (see :func:`z_max_m`)."""
        return z_max_m(self.z_max)


WindConfig = Annotated[
    ConstantWindConfig
    | LinearWindConfig
    | LogWindConfig
    | LogNoiseWindConfig
    | GriddedWindConfig
    | SyntheticWindConfig,
    Field(discriminator="kind"),
]
