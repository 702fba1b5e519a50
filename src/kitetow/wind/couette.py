"""Turbulent plane Couette flow computed with Dedalus 3: the paper's wind, regenerated.

Physics
-------
Incompressible Navier-Stokes between two parallel walls a height ``H`` apart: the ground
(z = 0) is at rest, the top wall (z = H) slides at ``U_W`` along x, and the box is periodic in
x (streamwise, length ``Lx``) and y (spanwise, length ``Ly``)::

    du/dt + (u . grad) u = - grad p + div[2 (nu + nu_t) S],     div u = 0,
    u(z=0) = 0,   u(z=H) = (U_W, 0, 0),

with S the strain-rate tensor. The flow Reynolds number is ``Re = U_W delta / (2 nu)`` with
``delta = H / 2`` the half-height (the paper: Re = 65610; laminar Couette flow is linearly stable,
turbulence is self-sustained above Re of about 325 in a large enough box). ``nu_t`` is an
optional Smagorinsky subgrid viscosity (``sgs_coefficient`` C_s; 0 = direct numerical simulation):
``nu_t = l^2 sqrt(2 S:S)`` with ``l = min(C_s Delta, kappa d) (1 - exp(-d+/26))``, ``Delta`` the
local grid size, ``d`` the distance from the nearest wall and ``d+`` the same in wall units from
the current mean wall shear (van Driest damping, so the model vanishes in the viscous sublayer).

Nondimensionalisation and frame
-------------------------------
Lengths in units of ``delta`` (walls at z = -1 and +1), velocities in units of ``U_W / 2``, time
in units of ``2 delta / U_W`` (= 50 m / 15 m/s = 3.33 s for the paper's box), so the viscosity is
``1 / Re``. The equations are solved in the frame moving at ``U_W / 2`` with the walls at
velocities -1 and +1: the largest advection speed is halved, so the usable time step doubles.
Output is converted back to the lab frame in SI units::

    u_lab = (U_W / 2) (u + 1),   z_lab = delta (z + 1),   x_lab = delta x + (U_W / 2) t.

Discretisation
--------------
RealFourier bases in x and y, ChebyshevT in z (tau method with first-order lift), 3/2
dealiasing, SBDF2 time stepping (implicit viscosity and pressure, explicit advection and subgrid
stress). The time step is CFL-adaptive but capped at ``dt_max`` and changed only when the CFL
estimate moves by more than 20 %: every change of dt refactorises the implicit matrices.

Spin-up and recording
---------------------
Start from the laminar profile plus a finite disturbance (seeded random noise damped at the
walls plus streamwise rolls), run until the flow is statistically steady (the running means of
the wall shear stress and of the kinetic energy over two consecutive windows of
``steady_window`` agree within ``steady_tol``), then record ``record_duration`` seconds of frames
every ``frame_interval`` seconds, interpolated in time between steps and spectrally onto a
uniform output grid (heights 0 .. ``out_z_max`` above the ground). NaN or runaway velocities
stop the run with :class:`CouetteBlowupError` naming the time and the parameters.

How to run
----------
::

    kitetow wind couette --preset quick --np 2            # about 4 min, Re = 1000, 32^3
    kitetow wind couette --preset default --np 2          # Re = 2000, 48^3, 600 s of flow
    mpirun --allow-run-as-root -np 2 python -m kitetow.wind.couette --preset default

or from Python ``generate_couette(PRESETS["quick"])``. The result is cached under
``cached_path("couette", params)`` (a second request is a file lookup); a killed generation
resumes from its last checkpoint (``<out>.work-<hash>/``, written atomically every minute).

Cost on this 2-core machine (docs/wind-couette.md): ``quick`` 3.6 CPU-minutes per rank on
2 ranks (about 4 min wall when idle; 14 min measured under a load average of 6); ``default``
0.12 s a step on 2 ranks, 1.45-2.1 wall seconds per simulated second, about 30 min in all
(estimated from the step cost). The 8x8x16 test case takes 2-3 s.

Output
------
netCDF (h5netcdf), float32 ``u, v, w`` [m/s] on ``(time, z, y, x)``, lab frame, z = height above
ground [m]; uniform periodic x and y with attributes ``x_period``, ``y_period`` [m].
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import os
import shutil
import sys
import time
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from kitetow.config.base import ConfigError, StrictModel, format_validation_error
from kitetow.wind.cache import cached_path, param_digest

__all__ = [
    "PRESETS",
    "CouetteBlowupError",
    "CouetteError",
    "CouetteParams",
    "CouetteSpinupError",
    "benchmark_generation",
    "couette_params",
    "couette_statistics",
    "generate_couette",
    "launch_mpi",
    "parse_assignments",
]

KIND = "couette"
INSTALL_HINT = (
    "the Couette generator needs Dedalus 3: `pip install kitetow[cfd]` (system packages first: "
    "`bash scripts/install_cfd.sh`), or from a checkout `KITETOW_EXTRAS=dev,cfd bash scripts/setup.sh`"
)
_KAPPA = 0.41  # von Karman constant, Mason-Thomson wall limit of the Smagorinsky length
_A_PLUS = 26.0  # van Driest damping constant [wall units]
_LAMINAR_TAU = 1.0  # mean wall shear of laminar Couette flow in code units (dU/dz = 1)
_DEALIAS = 1.5  # 3/2 rule in every direction
_BLOWUP_SPEED = 5.0  # |u| above 5 (U_W/2) = 2.5 U_W means the run has blown up


class CouetteError(RuntimeError):
    """The Couette generation failed (the message names the time and the parameters)."""


class CouetteBlowupError(CouetteError):
    """The solution became NaN/infinite or ran away."""


class CouetteSpinupError(CouetteError):
    """The flow relaminarised or did not become statistically steady within ``max_spinup``."""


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
        True, description="fail if the flow relaminarises during the spin-up"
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
    # Re_tau about 116, marginally resolved DNS; 600 s of flow (3000 frames) in about 30 min.
    # Output 32 x 36 x 25 (9.8 m x 4.4 m x 2.5 m, band-limited): the 0-50 m levels of the
    # 3000 frames hold 0.92 GB in the sampler (target <= 1 GB; docs/wind-couette.md).
    "default": CouetteParams(out_nx=32, out_ny=36, out_nz=25),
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


# ==================================================================== dedalus / MPI helpers
def _import_dedalus() -> ModuleType:
    """Import ``dedalus.public`` (lazily: it is an optional extra) with a clear install hint."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import dedalus.public as d3
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(f"cannot import dedalus ({err}); {INSTALL_HINT}") from err
    logging.getLogger("dedalus").setLevel(logging.WARNING)
    logging.getLogger("subsystems").setLevel(logging.WARNING)
    logging.getLogger("solvers").setLevel(logging.WARNING)
    return d3


def _dedalus_version() -> str:
    try:
        return metadata.version("dedalus")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "unknown"


def _kitetow_version() -> str:
    try:
        return metadata.version("kitetow")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "unknown"


def _comm() -> Any:
    from mpi4py import MPI

    return MPI.COMM_WORLD


def _atomic_write_bytes(path: Path, writer: Any) -> None:
    """Call ``writer(fileobj)`` on a temp file beside ``path``, fsync, then rename onto ``path``."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        writer(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _describe(p: CouetteParams) -> str:
    return (
        f"Re={p.Re:g}, grid {p.nx}x{p.ny}x{p.nz}, box {p.Lx:.1f}x{p.Ly:.1f}x{p.H:g} m, "
        f"sgs_coefficient={p.sgs_coefficient:g}, dt_max={p.dt_max:g} s, cfl_safety={p.cfl_safety:g}"
    )


# ==================================================================== output-grid resampling
def _lagrange_matrix(nodes: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Barycentric interpolation matrix from values at ``nodes`` to ``targets``.

    Exact for the polynomial through the nodes, i.e. the Chebyshev series on its own grid.
    """
    n = nodes.size
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    # log-sum to keep the weights in range for large n
    w = 1.0 / np.prod(diff * (2.0 / (nodes.max() - nodes.min())), axis=1)
    m = np.empty((targets.size, n))
    for i, t in enumerate(targets):
        d = t - nodes
        hit = np.flatnonzero(np.abs(d) < 1e-14)
        if hit.size:
            m[i] = 0.0
            m[i, hit[0]] = 1.0
        else:
            q = w / d
            m[i] = q / q.sum()
    return m


def _fourier_resample(
    a: np.ndarray, axis: int, n_out: int, shift: float, period: float
) -> np.ndarray:
    """Values of the band-limited periodic series sampled by ``a`` along ``axis`` at the points
    ``i * period / n_out + shift`` (i = 0 .. n_out-1); the Nyquist mode is dropped."""
    n = a.shape[axis]
    c = np.fft.rfft(a, axis=axis)
    kmax = min(n, n_out) // 2  # modes 0..kmax-1 are kept (no Nyquist)
    c = np.take(c, np.arange(kmax), axis=axis)
    if shift != 0.0:
        k = np.arange(kmax)
        phase = np.exp(2j * np.pi * k * shift / period)
        shape = [1] * a.ndim
        shape[axis] = kmax
        c = c * phase.reshape(shape)
    return np.fft.irfft(c, n=n_out, axis=axis) * (n_out / n)


class _Resampler:
    """Global Dedalus grid data (scale 1, code units, moving frame) -> one SI lab-frame frame."""

    def __init__(self, p: CouetteParams, z_native: np.ndarray) -> None:
        self.p = p
        nzo, nyo, nxo = p.output_shape
        self.z_out = np.linspace(0.0, p.out_z_max, nzo)  # [m] above ground
        self.y_out = np.arange(nyo) * (p.Ly / nyo)
        self.x_out = np.arange(nxo) * (p.Lx / nxo)
        self.z_native = z_native
        self.mz = _lagrange_matrix(z_native, self.z_out / p.delta - 1.0)

    def __call__(self, g: np.ndarray, tau: float) -> np.ndarray:
        """``g``: (3, nx, ny, nz) code units; ``tau``: physical time since the record start [s].
        Returns float32 (3, nzo, nyo, nxo) lab-frame velocity [m/s]."""
        p = self.p
        _, nyo, nxo = p.output_shape
        a = np.einsum("kz,cxyz->ckyx", self.mz, g, optimize=True)
        # lab point X sits at moving-frame coordinate X - (U_W/2) tau
        shift = -(p.velocity_unit * tau) % p.Lx
        a = _fourier_resample(a, axis=3, n_out=nxo, shift=shift, period=p.Lx)
        a = _fourier_resample(a, axis=2, n_out=nyo, shift=0.0, period=p.Ly)
        a *= p.velocity_unit
        a[0] += p.velocity_unit
        return a.astype(np.float32)


# ==================================================================== the simulation
class _Simulation:
    """Dedalus problem, solver and diagnostics for one parameter set (all ranks)."""

    def __init__(self, p: CouetteParams, d3: ModuleType, monitor_cadence: int = 5) -> None:
        self.p = p
        self.d3 = d3
        self.monitor_cadence = monitor_cadence
        coords = d3.CartesianCoordinates("x", "y", "z")
        dist = d3.Distributor(coords, dtype=np.float64)
        self.coords, self.dist = coords, dist
        self.Lx, self.Ly = p.Lx / p.delta, p.Ly / p.delta
        xb = d3.RealFourier(coords["x"], size=p.nx, bounds=(0, self.Lx), dealias=_DEALIAS)
        yb = d3.RealFourier(coords["y"], size=p.ny, bounds=(0, self.Ly), dealias=_DEALIAS)
        zb = d3.ChebyshevT(coords["z"], size=p.nz, bounds=(-1, 1), dealias=_DEALIAS)
        self.bases = (xb, yb, zb)
        self.zb = zb
        bases = self.bases
        pr = dist.Field(name="p", bases=bases)
        u = dist.VectorField(coords, name="u", bases=bases)
        tau_p = dist.Field(name="tau_p")
        tau_u1 = dist.VectorField(coords, name="tau_u1", bases=(xb, yb))
        tau_u2 = dist.VectorField(coords, name="tau_u2", bases=(xb, yb))
        ex, _ey, ez = coords.unit_vector_fields(dist)
        lift_basis = zb.derivative_basis(1)

        def lift(a: Any) -> Any:
            return d3.Lift(a, lift_basis, -1)

        grad_u = d3.grad(u) + ez * lift(tau_u1)
        ns: dict[str, Any] = {
            "u": u,
            "p": pr,
            "tau_p": tau_p,
            "tau_u1": tau_u1,
            "tau_u2": tau_u2,
            "lift": lift,
            "grad_u": grad_u,
            "ex": ex,
            "nu": 1.0 / p.Re,
        }
        rhs = "- u@grad(u)"
        self.ell2 = None
        if p.sgs_coefficient > 0:
            # Smagorinsky: div(2 nu_t S), nu_t = l(z)^2 |S|, |S| = sqrt(2 S:S); explicit (RHS).
            ell2 = dist.Field(name="ell2", bases=zb)
            strain = (d3.grad(u) + d3.transpose(d3.grad(u))) / 2
            nu_t = ell2 * np.sqrt(2 * d3.trace(strain @ strain))
            ns["sgs"] = d3.div(2 * nu_t * strain)
            rhs += " + sgs"
            self.ell2 = ell2
            self._set_sgs_length(_LAMINAR_TAU)
        problem = d3.IVP([pr, u, tau_p, tau_u1, tau_u2], namespace=ns)
        problem.add_equation("trace(grad_u) + tau_p = 0")
        problem.add_equation(f"dt(u) - nu*div(grad_u) + grad(p) + lift(tau_u2) = {rhs}")
        problem.add_equation("u(z=-1) = -ex")
        problem.add_equation("u(z=1) = ex")
        problem.add_equation("integ(p) = 0")
        self.solver = problem.build_solver(d3.SBDF2)
        self.u, self.pr = u, pr
        dt0 = p.dt_max / p.time_unit
        self.cfl = d3.CFL(
            self.solver,
            initial_dt=0.2 * dt0,  # the first CFL estimate comes after `monitor_cadence` steps
            cadence=monitor_cadence,
            safety=p.cfl_safety,
            threshold=0.2,
            max_change=1.5,
            min_change=0.5,
            max_dt=dt0,
        )
        self.cfl.add_velocity(u)
        flow = d3.GlobalFlowProperty(self.solver, cadence=monitor_cadence)
        ux = u @ ex
        dz = d3.Differentiate(ux, coords["z"])
        flow.add_property(dz(z=-1), name="tau_lo")
        flow.add_property(dz(z=1), name="tau_hi")
        flow.add_property(u @ u / 2, name="ke")
        flow.add_property(np.sqrt(u @ u), name="speed")
        self.flow = flow
        # a scratch copy of u for output at scale 1 (the state itself is never rescaled)
        self.u_out = dist.VectorField(coords, name="u_out", bases=bases)
        self.z_native = np.ravel(zb.global_grid(dist, scale=1))

    # ------------------------------------------------------------ SGS length
    def _set_sgs_length(self, tau_w: float) -> None:
        """Smagorinsky length squared l(z)^2 (code units), van Driest damped with the current
        mean wall shear ``tau_w`` (code units; Re_tau = sqrt(Re tau_w))."""
        if self.ell2 is None:
            return
        p = self.p
        z = self.dist.local_grid(self.zb, scale=_DEALIAS)
        d = np.maximum(1.0 - np.abs(z), 0.0)
        dx, dy = self.Lx / p.nx, self.Ly / p.ny
        dz = np.maximum((math.pi / p.nz) * np.sqrt(np.maximum(1.0 - z**2, 0.0)), 1e-12)
        delta_g = (dx * dy * dz) ** (1.0 / 3.0)
        re_tau = math.sqrt(max(p.Re * tau_w, 0.0))
        ell = np.minimum(p.sgs_coefficient * delta_g, _KAPPA * d) * (
            1.0 - np.exp(-d * re_tau / _A_PLUS)
        )
        self.ell2.change_scales(_DEALIAS)
        self.ell2["g"] = ell**2

    # ------------------------------------------------------------ initial condition
    def initialise(self, rng: np.random.Generator) -> None:
        """Laminar profile (moving frame: u = z) + damped noise + streamwise rolls."""
        p = self.p
        gx = np.ravel(self.bases[0].global_grid(self.dist, scale=1))
        gy = np.ravel(self.bases[1].global_grid(self.dist, scale=1))
        gz = self.z_native
        x, y, z = np.meshgrid(gx, gy, gz, indexing="ij")
        damp = 1.0 - z**2
        a = p.init_amplitude
        g = np.zeros((3, *x.shape))
        g[0] = z
        # rolls: psi = b (1-z^2)^2 sin(ky y) (1 + 0.3 cos(kx x)); v = dpsi/dz, w = -dpsi/dy,
        # scaled so that the roll velocities peak at a/3 (strong rolls make a violent first
        # burst that forces a tiny CFL time step for tens of time units)
        ky = 2 * math.pi / self.Ly
        kx = 2 * math.pi / self.Lx
        b = (a / 3.0) / max(ky, 1.54)  # 1.54 = max |d/dz (1-z^2)^2|
        mod = 1.0 + 0.3 * np.cos(kx * x)
        g[1] += b * (-4 * z * (1 - z**2)) * np.sin(ky * y) * mod
        g[2] += -b * (1 - z**2) ** 2 * ky * np.cos(ky * y) * mod
        # streaks
        g[0] += 0.5 * a * damp * np.cos(ky * y) * np.sin(kx * x)
        # noise (global draw, so the start does not depend on the number of ranks)
        g += a * damp * rng.standard_normal(g.shape)
        self.u.load_from_global_grid_data(g)
        self.u.low_pass_filter(scales=0.5)  # keep the noise off the grid scale

    # ------------------------------------------------------------ diagnostics
    def monitor_fresh(self) -> bool:
        """True right after a step whose start state the flow properties were evaluated on."""
        return (self.solver.iteration - 1) % self.monitor_cadence == 0

    def diagnostics(self) -> tuple[float, float, float]:
        """(mean wall shear, volume-mean kinetic energy, max speed) in code units (collective)."""
        f = self.flow
        tau = 0.5 * (f.grid_average("tau_lo") + f.grid_average("tau_hi"))
        ke = f.volume_integral("ke") / (self.Lx * self.Ly * 2.0)
        speed = f.max("speed")
        return float(tau), float(ke), float(speed)

    # ------------------------------------------------------------ state I/O
    def global_coeffs(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Global coefficient arrays of u and p on rank 0 (None elsewhere); collective."""
        return self.u.gather_data(layout="c"), self.pr.gather_data(layout="c")

    def load_coeffs(self, u_c: np.ndarray, p_c: np.ndarray) -> None:
        self.u.load_from_global_coeff_data(u_c)
        self.pr.load_from_global_coeff_data(p_c)

    def grid_scale1(self, coeffs: np.ndarray) -> np.ndarray:
        """Local grid data at scale 1 of the local coefficient array ``coeffs`` of u."""
        self.u_out["c"] = coeffs
        self.u_out.change_scales(1)
        return np.array(self.u_out["g"])

    def gather_grid(self, local_g: np.ndarray) -> np.ndarray | None:
        """Global (3, nx, ny, nz) grid data at scale 1 on rank 0; collective."""
        self.u_out.change_scales(1)
        self.u_out["g"] = local_g
        return self.u_out.gather_data(layout="g")


# ==================================================================== steadiness
def _window_means(hist: np.ndarray, t: float, w: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Means of columns 1.. of ``hist`` (t, ...) over (t-2w, t-w] and (t-w, t]."""
    if hist.shape[0] < 4 or t - hist[0, 0] < 2 * w:
        return None
    tt = hist[:, 0]
    a = hist[(tt > t - 2 * w) & (tt <= t - w), 1:]
    b = hist[tt > t - w, 1:]
    if a.shape[0] < 2 or b.shape[0] < 2:
        return None
    return a.mean(axis=0), b.mean(axis=0)


def _is_steady(hist: np.ndarray, t: float, w: float, tol: float) -> tuple[bool, str]:
    """Steadiness test on the wall shear and kinetic energy history (code units)."""
    m = _window_means(hist, t, w)
    if m is None:
        return False, "not enough history"
    a, b = m
    rel = np.abs(b - a) / np.maximum(np.abs(b), 1e-12)
    msg = (
        f"wall shear {a[0]:.3f} -> {b[0]:.3f} (laminar 1), kinetic energy {a[1]:.4f} -> {b[1]:.4f}"
    )
    return bool(np.all(rel < tol)), msg


# ==================================================================== progress
class _Progress:
    """rich progress bars (rank 0 only) for the spin-up and the record, in simulated seconds."""

    def __init__(self, enabled: bool, p: CouetteParams) -> None:
        self.enabled = enabled
        self.p = p
        self._prog: Any = None
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._prog = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:7.1f}/{task.total:.0f} s sim"),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            transient=False,
        )
        self._prog.start()
        total = p.min_spinup if p.spinup_mode == "fixed" else p.max_spinup
        self.spin = self._prog.add_task("spin-up", total=total, info="")
        self.rec = self._prog.add_task("record ", total=p.record_duration, info="", start=False)

    def spinup(self, t_s: float, info: str) -> None:
        if self._prog is not None:
            self._prog.update(self.spin, completed=t_s, info=info)

    def record(self, t_s: float, info: str) -> None:
        if self._prog is not None:
            self._prog.start_task(self.rec)
            self._prog.update(self.spin, total=self._prog.tasks[self.spin].completed)
            self._prog.update(self.rec, completed=t_s, info=info)

    def stop(self) -> None:
        if self._prog is not None:
            self._prog.stop()


# ==================================================================== checkpoints and frames
def _work_dir(out: Path, digest: str) -> Path:
    return out.with_name(f".{out.name}.work-{digest}")


def _save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    def writer(fh: Any) -> None:
        savez: Any = np.savez
        savez(fh, **{k: np.asarray(v) for k, v in state.items()})

    _atomic_write_bytes(path, writer)


def _load_checkpoint(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


# ==================================================================== generation
def _existing_ok(path: Path, digest: str) -> bool:
    """``path`` is a finished field for these parameters (checked by its ``param_hash``)."""
    if not path.exists():
        return False
    try:
        import h5netcdf

        with h5netcdf.File(path, "r") as f:
            h = f.attrs.get("param_hash")
        h = h.decode() if isinstance(h, bytes) else h
        return str(h) == digest
    except (OSError, KeyError):
        return False


def generate_couette(
    params: CouetteParams,
    out: Path | None = None,
    *,
    progress: bool = True,
    resume: bool = True,
    checkpoint_every: float = 60.0,
) -> Path:
    """Generate (or fetch from the cache) a turbulent plane Couette wind field.

    Parameters
    ----------
    params
        The physical and numerical parameters (SI units), e.g. ``PRESETS["quick"]``.
    out
        Output netCDF file; default ``cached_path("couette", params.to_dict())``. If it already
        holds a field with the same ``param_hash`` it is returned at once.
    progress
        Show a rich progress bar (simulated time and ETA) on rank 0.
    resume
        Continue from the last checkpoint of an interrupted generation with equal parameters
        (``False``: start again and overwrite it).
    checkpoint_every
        Wall-clock interval between checkpoints [s].

    Returns
    -------
    Path
        The netCDF file (on every MPI rank; only rank 0 writes it).

    Raises
    ------
    CouetteBlowupError
        NaN or runaway velocity (names the simulated time and the parameters).
    CouetteSpinupError
        The flow relaminarised or did not become steady within ``params.max_spinup``.
    ImportError
        Dedalus is not installed (with the install command).

    Notes
    -----
    Run under ``mpirun -n N`` to use N cores (or :func:`launch_mpi`); on one process it runs
    serially. Cost: see the module docstring and docs/wind-couette.md.
    """
    pdict = params.to_dict()
    digest = param_digest(pdict)
    out = Path(out) if out is not None else cached_path(KIND, pdict)
    if _existing_ok(out, digest):
        return out
    d3 = _import_dedalus()
    comm = _comm()
    rank = comm.rank
    work = _work_dir(out, digest)
    if rank == 0:
        out.parent.mkdir(parents=True, exist_ok=True)
        if not resume and work.exists():
            shutil.rmtree(work)
        work.mkdir(parents=True, exist_ok=True)
        (work / "params.json").write_text(json.dumps(pdict, indent=1, sort_keys=True))
    comm.Barrier()
    _run(params, d3, comm, out, work, digest, progress and rank == 0, checkpoint_every)
    comm.Barrier()
    return out


def _run(
    p: CouetteParams,
    d3: ModuleType,
    comm: Any,
    out: Path,
    work: Path,
    digest: str,
    show: bool,
    checkpoint_every: float,
) -> None:
    rank = comm.rank
    wall0 = time.perf_counter()
    sim = _Simulation(p, d3)
    solver = sim.solver
    tu = p.time_unit
    frame_nd = p.frame_interval / tu
    n_frames = p.n_frames
    frame_bytes = 4 * 3 * int(np.prod(p.output_shape))
    ckpt_path = work / "checkpoint.npz"
    frames_path = work / "frames.f32"
    resampler = _Resampler(p, sim.z_native) if rank == 0 else None

    # ---- state: fresh or from the checkpoint
    ck = _load_checkpoint(ckpt_path)
    phase = "spinup"
    t_rec0 = math.nan
    n_done = 0
    hist = np.zeros((0, 3))  # (t, tau_w, ke) in code units
    stats = np.zeros((6, p.nz))  # sums over frames of <u>, <u^2>, <v^2>, <w^2>, <uw>, count
    tau_rec = np.zeros(2)  # sum of wall shear during the record, count
    wall_prev = 0.0
    if ck is not None:
        sim.load_coeffs(ck["u_c"], ck["p_c"])
        solver.sim_time = solver.initial_sim_time = float(ck["sim_time"])
        solver.iteration = solver.initial_iteration = int(ck["iteration"])
        sim.cfl.stored_dt = float(ck["dt"])
        phase = str(ck["phase"])
        t_rec0 = float(ck["t_rec0"])
        n_done = int(ck["n_done"])
        hist = np.asarray(ck["hist"])
        stats = np.asarray(ck["stats"])
        tau_rec = np.asarray(ck["tau_rec"])
        wall_prev = float(ck["wall"])
        if rank == 0 and frames_path.exists():
            with open(frames_path, "r+b") as fh:
                fh.truncate(n_done * frame_bytes)
    else:
        sim.initialise(np.random.default_rng(p.seed))
        if rank == 0 and frames_path.exists():
            frames_path.unlink()
    comm.Barrier()
    frames_fh = open(frames_path, "ab") if rank == 0 else None  # noqa: SIM115

    def checkpoint() -> None:
        u_c, p_c = sim.global_coeffs()
        if rank == 0:
            assert frames_fh is not None
            frames_fh.flush()
            os.fsync(frames_fh.fileno())
            _save_checkpoint(
                ckpt_path,
                {
                    "u_c": u_c,
                    "p_c": p_c,
                    "sim_time": solver.sim_time,
                    "iteration": solver.iteration,
                    "dt": sim.cfl.stored_dt,
                    "phase": phase,
                    "t_rec0": t_rec0,
                    "n_done": n_done,
                    "hist": hist,
                    "stats": stats,
                    "tau_rec": tau_rec,
                    "wall": wall_prev + time.perf_counter() - wall0,
                },
            )
        comm.Barrier()

    def emit(local_g: np.ndarray, tau_s: float) -> None:
        g = sim.gather_grid(local_g)
        if rank == 0:
            assert g is not None
            assert resampler is not None
            assert frames_fh is not None
            frames_fh.write(resampler(g, tau_s).tobytes())
            # native-grid horizontal statistics (code units, moving frame)
            um = g[0].mean(axis=(0, 1))
            stats[0] += um
            stats[1] += (g[0] ** 2).mean(axis=(0, 1))
            stats[2] += (g[1] ** 2).mean(axis=(0, 1))
            stats[3] += (g[2] ** 2).mean(axis=(0, 1))
            stats[4] += (g[0] * g[2]).mean(axis=(0, 1))
            stats[5] += 1.0

    prog = _Progress(show, p)
    last_ckpt = time.perf_counter()
    try:
        while n_done < n_frames:
            dt = sim.cfl.compute_timestep()
            t_prev = solver.sim_time
            prev_c = np.array(sim.u["c"]) if phase == "record" else None
            solver.step(dt)
            t = solver.sim_time
            if sim.monitor_fresh():
                tau_w, ke, speed = sim.diagnostics()
                if not (math.isfinite(ke) and math.isfinite(tau_w) and speed < _BLOWUP_SPEED):
                    raise CouetteBlowupError(
                        f"Couette flow blew up at t = {t_prev * tu:.2f} s (time unit {t_prev:.3f}, "
                        f"iteration {solver.iteration}, dt = {dt * tu:.4g} s): max |u| = "
                        f"{speed * p.velocity_unit:.3g} m/s, kinetic energy {ke:.3g}; {_describe(p)}. "
                        "Lower dt_max or cfl_safety, raise the resolution or sgs_coefficient."
                    )
                hist = np.vstack([hist, [t_prev, tau_w, ke]])
                if sim.ell2 is not None:
                    sim._set_sgs_length(tau_w)
                if phase == "record":
                    tau_rec += (tau_w, 1.0)
                else:
                    t_s = t * tu
                    re_tau = math.sqrt(max(p.Re * tau_w, 0.0))
                    prog.spinup(t_s, f"Re_tau {re_tau:5.1f} dt {dt * tu:.3f} s")
                    go = False
                    if p.spinup_mode == "fixed":
                        go = t_s >= p.min_spinup
                    elif t_s >= p.min_spinup:
                        w = p.steady_window / tu
                        steady, msg = _is_steady(hist, t, w, p.steady_tol)
                        recent = hist[hist[:, 0] > t - w, 1]
                        if (
                            p.require_turbulence
                            and recent.size
                            and recent.mean() < 1.2 * _LAMINAR_TAU
                        ):
                            raise CouetteSpinupError(
                                f"the flow relaminarised by t = {t_s:.0f} s ({msg}); {_describe(p)}. "
                                "Raise Re, the box size or init_amplitude."
                            )
                        if steady:
                            go = True
                        elif t_s >= p.max_spinup:
                            raise CouetteSpinupError(
                                f"no statistically steady state after max_spinup = {p.max_spinup:g} s "
                                f"({msg}, tolerance {p.steady_tol:g}); {_describe(p)}. "
                                "Raise max_spinup or steady_tol."
                            )
                    if go:
                        phase = "record"
                        t_rec0 = t
                        emit(sim.grid_scale1(np.array(sim.u["c"])), 0.0)
                        n_done = 1
                        checkpoint()
                        last_ckpt = time.perf_counter()
                        continue
            if phase == "record" and prev_c is not None:
                g_prev = g_now = None
                while n_done < n_frames and t_rec0 + n_done * frame_nd <= t + 1e-12:
                    tf = t_rec0 + n_done * frame_nd
                    if g_prev is None:
                        g_prev = sim.grid_scale1(prev_c)
                        g_now = sim.grid_scale1(np.array(sim.u["c"]))
                    assert g_now is not None
                    wgt = (tf - t_prev) / (t - t_prev)
                    emit((1.0 - wgt) * g_prev + wgt * g_now, n_done * p.frame_interval)
                    n_done += 1
                if g_prev is not None:
                    prog.record(
                        n_done * p.frame_interval, f"frame {n_done}/{n_frames} dt {dt * tu:.3f} s"
                    )
            # collective decision (wall clocks differ between ranks)
            due = time.perf_counter() - last_ckpt > checkpoint_every
            if comm.size > 1:
                due = bool(comm.bcast(due, root=0))
            if due:
                checkpoint()
                last_ckpt = time.perf_counter()
    finally:
        prog.stop()
        if frames_fh is not None:
            frames_fh.flush()
            frames_fh.close()
    wall_total = wall_prev + time.perf_counter() - wall0
    if rank == 0:
        assert resampler is not None
        _write_output(
            p,
            out,
            digest,
            frames_path,
            resampler,
            t_rec0 * tu,
            hist,
            stats,
            tau_rec,
            wall_total,
            comm.size,
        )
        shutil.rmtree(work, ignore_errors=True)


def _write_output(
    p: CouetteParams,
    out: Path,
    digest: str,
    frames_path: Path,
    rs: _Resampler,
    spinup_s: float,
    hist: np.ndarray,
    stats: np.ndarray,
    tau_rec: np.ndarray,
    wall_total: float,
    nprocs: int,
) -> None:
    import xarray as xr

    n = p.n_frames
    nzo, nyo, nxo = p.output_shape
    data = np.memmap(frames_path, dtype=np.float32, mode="r", shape=(n, 3, nzo, nyo, nxo))
    if tau_rec[1] > 0:
        tau_w = float(tau_rec[0] / tau_rec[1])
    else:  # record shorter than one monitor interval: the last spin-up value
        tau_w = float(hist[-1, 1]) if hist.shape[0] else math.nan
    re_tau = math.sqrt(max(p.Re * tau_w, 0.0))
    cnt = max(float(stats[5][0]), 1.0)
    um = stats[0] / cnt
    vu = p.velocity_unit
    statistics = {
        "z_m": (p.delta * (rs.z_native + 1.0)).tolist(),
        "U_mps": ((um + 1.0) * vu).tolist(),
        "urms_mps": (np.sqrt(np.maximum(stats[1] / cnt - um**2, 0.0)) * vu).tolist(),
        "vrms_mps": (np.sqrt(np.maximum(stats[2] / cnt, 0.0)) * vu).tolist(),
        "wrms_mps": (np.sqrt(np.maximum(stats[3] / cnt, 0.0)) * vu).tolist(),
        "uw_m2ps2": ((stats[4] / cnt) * vu**2).tolist(),
        "frames": int(cnt),
    }
    attrs: dict[str, Any] = {
        "kind": KIND,
        "solver": f"dedalus {_dedalus_version()}",
        "Re": float(p.Re),
        "resolution": f"{p.nx}x{p.ny}x{p.nz}",
        "params": json.dumps(p.to_dict(), sort_keys=True),
        "param_hash": digest,
        "kitetow_version": _kitetow_version(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "x_period": float(p.Lx),
        "y_period": float(p.Ly),
        "frame": "lab (ground at rest, top wall at U_W along +x)",
        "time_unit_s": float(p.time_unit),
        "spinup_s": float(spinup_s),
        "re_tau": float(re_tau),
        "u_tau": float(math.sqrt(max(tau_w * vu / p.delta * p.nu, 0.0))),
        "generation_wall_s": float(wall_total),
        "nprocs": int(nprocs),
        "statistics": json.dumps(statistics),
        "history": json.dumps(
            {
                "t_s": (hist[:, 0] * p.time_unit).round(3).tolist(),
                "tau_w": hist[:, 1].round(5).tolist(),
                "ke": hist[:, 2].round(6).tolist(),
            }
        ),
    }
    ds = xr.Dataset(
        {
            name: (
                ("time", "z", "y", "x"),
                data[:, i],
                {"units": "m s-1", "long_name": long},
            )
            for i, (name, long) in enumerate(
                (
                    ("u", "streamwise velocity"),
                    ("v", "spanwise velocity"),
                    ("w", "vertical velocity"),
                )
            )
        },
        coords={
            "time": ("time", np.arange(n) * p.frame_interval, {"units": "s"}),
            "z": ("z", rs.z_out, {"units": "m", "long_name": "height above ground"}),
            "y": ("y", rs.y_out, {"units": "m", "long_name": "spanwise (periodic)"}),
            "x": ("x", rs.x_out, {"units": "m", "long_name": "streamwise (periodic)"}),
        },
        attrs=attrs,
    )
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    ds.to_netcdf(tmp, engine="h5netcdf")
    ds.close()
    del data
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, out)


# ==================================================================== benchmarking
def benchmark_generation(preset: str = "default", sim_seconds: float = 20.0) -> float:
    """Wall seconds per simulated physical second of stepping the solver of ``preset``.

    Builds the solver (not timed), steps ``sim_seconds`` of flow from the initial disturbance at
    the capped time step ``dt_max`` (the binding limit in the turbulent runs) and times the
    steps after the first two (which factorise the matrices). Runs on the calling processes (use
    ``mpirun -n N`` for N ranks).

    Parameters
    ----------
    preset
        A key of :data:`PRESETS`.
    sim_seconds
        Simulated time to step [s].

    Returns
    -------
    float
        Wall seconds per simulated second [s/s].
    """
    if preset not in PRESETS:
        raise KeyError(f"unknown Couette preset {preset!r}; valid: {', '.join(PRESETS)}")
    p = PRESETS[preset]
    d3 = _import_dedalus()
    sim = _Simulation(p, d3)
    sim.initialise(np.random.default_rng(p.seed))
    dt = p.dt_max / p.time_unit
    n = max(3, math.ceil(sim_seconds / p.dt_max))
    for _ in range(2):
        sim.solver.step(dt)
    comm = _comm()
    comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(n):
        sim.solver.step(dt)
    comm.Barrier()
    return (time.perf_counter() - t0) / (n * p.dt_max)


# ==================================================================== parallel launch
def launch_mpi(
    params: CouetteParams,
    nprocs: int,
    out: Path | None = None,
    *,
    progress: bool = True,
    resume: bool = True,
) -> Path:
    """Run :func:`generate_couette` on ``nprocs`` MPI ranks (``mpirun``) and wait for it.

    The parameters go through a JSON file; the result is the same file as a serial run would
    write. Adds ``--allow-run-as-root`` when running as root (Open MPI refuses otherwise).
    """
    import subprocess
    import tempfile

    pdict = params.to_dict()
    target = Path(out) if out is not None else cached_path(KIND, pdict)
    if _existing_ok(target, param_digest(pdict)):
        return target
    mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
    if mpirun is None:
        raise CouetteError(f"nprocs = {nprocs}: mpirun not found; {INSTALL_HINT}")
    with tempfile.TemporaryDirectory() as td:
        pfile = Path(td) / "params.json"
        pfile.write_text(json.dumps(pdict))
        cmd = [mpirun]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            cmd.append("--allow-run-as-root")
        cmd += [
            "-np",
            str(nprocs),
            sys.executable,
            "-m",
            "kitetow.wind.couette",
            "--params",
            str(pfile),
        ]
        cmd += ["--out", str(target)]
        if not progress:
            cmd.append("--no-progress")
        if not resume:
            cmd.append("--no-resume")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        res = subprocess.run(cmd, env=env, check=False)
    if res.returncode != 0 or not target.exists():
        raise CouetteError(
            f"mpirun -np {nprocs} generation failed (exit {res.returncode}); {_describe(params)}"
        )
    return target


# ==================================================================== statistics
def couette_statistics(
    path: Path, heights: tuple[float, ...] = (10.0, 25.0, 50.0)
) -> dict[str, Any]:
    """Flow statistics of a generated file, for docs and checks.

    Returns the mean streamwise velocity, rms of u, v, w, Reynolds shear stress -<u'w'> and
    streamwise turbulence intensity at ``heights`` [m] (nearest output height; averages over x,
    y and time), plus ``Re_tau`` and the native-grid profiles stored by the generator.
    """
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        z = ds["z"].values
        u = ds["u"].values.astype(np.float64)
        v = ds["v"].values.astype(np.float64)
        w = ds["w"].values.astype(np.float64)
        attrs = dict(ds.attrs)
    um = u.mean(axis=(0, 2, 3))
    up = u - um[None, :, None, None]
    wm = w.mean(axis=(0, 2, 3))
    prof = {
        "z_m": z.tolist(),
        "U": um.tolist(),
        "urms": up.std(axis=(0, 2, 3)).tolist(),
        "vrms": v.std(axis=(0, 2, 3)).tolist(),
        "wrms": w.std(axis=(0, 2, 3)).tolist(),
        "uw": (up * (w - wm[None, :, None, None])).mean(axis=(0, 2, 3)).tolist(),
    }
    at: dict[str, dict[str, float]] = {}
    for h in heights:
        i = int(np.argmin(np.abs(z - h)))
        at[f"{z[i]:g}"] = {
            "U": float(prof["U"][i]),
            "urms": float(prof["urms"][i]),
            "vrms": float(prof["vrms"][i]),
            "wrms": float(prof["wrms"][i]),
            "minus_uw": float(-prof["uw"][i]),
            "intensity_u": float(prof["urms"][i] / prof["U"][i]) if prof["U"][i] else math.nan,
        }
    return {
        "Re": attrs.get("Re"),
        "Re_tau": attrs.get("re_tau"),
        "frames": int(u.shape[0]),
        "at": at,
        "profile": prof,
        "native": json.loads(attrs["statistics"]) if "statistics" in attrs else None,
    }


# ==================================================================== module entry (mpirun)
def _main(argv: list[str] | None = None) -> int:
    """``python -m kitetow.wind.couette [--preset NAME | --params FILE] [--out F] ...``."""
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m kitetow.wind.couette", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("--params", type=Path, help="JSON file of CouetteParams (overrides --preset)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-resume", action="store_true")
    ap.add_argument("--benchmark", type=float, default=None, metavar="SIM_SECONDS")
    a = ap.parse_args(argv)
    if a.benchmark is not None:
        cost = benchmark_generation(a.preset, a.benchmark)
        if _comm().rank == 0:
            print(f"{a.preset}: {cost:.3f} wall s per simulated s on {_comm().size} rank(s)")
        return 0
    if a.params is not None:
        params = CouetteParams.model_validate(json.loads(a.params.read_text()))
    else:
        params = PRESETS[a.preset]
    path = generate_couette(params, a.out, progress=not a.no_progress, resume=not a.no_resume)
    if _comm().rank == 0:
        print(path)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
