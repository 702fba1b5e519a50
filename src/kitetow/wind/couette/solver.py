"""The Dedalus problem of plane Couette flow: setup, initial condition, stepping, diagnostics.

:class:`Simulation` builds the incompressible Navier-Stokes problem of the generator (the
equations, the nondimensionalisation and the discretisation: :mod:`kitetow.wind.couette`) on
every MPI rank and gives the run its diagnostics, its state as global coefficients and its
velocity on the native grid. Dedalus is imported lazily (:func:`import_dedalus`, the ``cfd``
extra). :func:`benchmark_generation` times the stepping.
"""

from __future__ import annotations

import logging
import math
import os
import time
from importlib import metadata
from types import ModuleType
from typing import Any

import numpy as np

from kitetow.wind.couette.params import PRESETS, CouetteParams
from kitetow.wind.couette.stepper import batched_sbdf2

INSTALL_HINT = (
    "the Couette generator needs Dedalus 3: `pip install kitetow[cfd]` (system packages first: "
    "`bash scripts/install_cfd.sh`), or from a checkout `KITETOW_EXTRAS=dev,cfd bash scripts/setup.sh`"
)
_KAPPA = 0.41  # von Karman constant, Mason-Thomson wall limit of the Smagorinsky length
_A_PLUS = 26.0  # van Driest damping constant [wall units]
LAMINAR_TAU = 1.0  # mean wall shear of laminar Couette flow in code units (dU/dz = 1)
_DEALIAS = 1.5  # 3/2 rule in every direction


def import_dedalus() -> ModuleType:
    """Import ``dedalus.public`` (lazily: it is an optional extra) with a clear install hint.

    Sets the environment variable ``OMP_NUM_THREADS=1`` unless it is set already (Dedalus
    runs one MPI rank per core; threaded FFTs inside each rank would oversubscribe them)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import dedalus.public as d3
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise ImportError(f"cannot import dedalus ({err}); {INSTALL_HINT}") from err
    logging.getLogger("dedalus").setLevel(logging.WARNING)
    logging.getLogger("subsystems").setLevel(logging.WARNING)
    logging.getLogger("solvers").setLevel(logging.WARNING)
    return d3


def dedalus_version() -> str:
    try:
        return metadata.version("dedalus")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "unknown"


def mpi_comm() -> Any:
    """The MPI world communicator (one rank without ``mpirun``)."""
    from mpi4py import MPI

    return MPI.COMM_WORLD


class Simulation:
    """Dedalus problem, solver and diagnostics for one parameter set (all ranks)."""

    def __init__(
        self, p: CouetteParams, d3: ModuleType, monitor_cadence: int = 5, batched: bool = True
    ) -> None:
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
            self.set_sgs_length(LAMINAR_TAU)
        problem = d3.IVP([pr, u, tau_p, tau_u1, tau_u2], namespace=ns)
        problem.add_equation("trace(grad_u) + tau_p = 0")
        problem.add_equation(f"dt(u) - nu*div(grad_u) + grad(p) + lift(tau_u2) = {rhs}")
        problem.add_equation("u(z=-1) = -ex")
        problem.add_equation("u(z=1) = ex")
        problem.add_equation("integ(p) = 0")
        # SBDF2; ``batched``: its per-subproblem linear algebra as single sparse operations
        # (kitetow.wind.couette.stepper), equal to Dedalus's loop to rounding and faster
        self.solver = problem.build_solver(batched_sbdf2(d3) if batched else d3.SBDF2)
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
    def set_sgs_length(self, tau_w: float) -> None:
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


#: The steppers ``benchmark_generation`` times: the generator's batched SBDF2 step
#: (:mod:`kitetow.wind.couette.stepper`) and Dedalus's own per-subproblem loop.
STEPPERS: tuple[str, ...] = ("batched", "dedalus")


def benchmark_line(preset: str, stepper: str, cost: float, nprocs: int) -> str:
    """The one line a benchmark prints (``launch.launch_benchmark`` reads it back)."""
    return f"{preset} ({stepper} stepper): {cost:.3f} wall s per simulated s on {nprocs} rank(s)"


def benchmark_generation(
    preset: str = "default", sim_seconds: float = 20.0, batched: bool = True
) -> float:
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
    batched
        Step with :func:`~kitetow.wind.couette.stepper.batched_sbdf2` (the generator's
        stepper) or, ``False``, with Dedalus's own SBDF2 loop.

    Returns
    -------
    float
        Wall seconds per simulated second [s/s].
    """
    if preset not in PRESETS:
        raise KeyError(f"unknown Couette preset {preset!r}; valid: {', '.join(PRESETS)}")
    p = PRESETS[preset]
    d3 = import_dedalus()
    sim = Simulation(p, d3, batched=batched)
    sim.initialise(np.random.default_rng(p.seed))
    dt = p.dt_max / p.time_unit
    n = max(3, math.ceil(sim_seconds / p.dt_max))
    for _ in range(2):
        sim.solver.step(dt)
    comm = mpi_comm()
    comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(n):
        sim.solver.step(dt)
    comm.Barrier()
    return (time.perf_counter() - t0) / (n * p.dt_max)
