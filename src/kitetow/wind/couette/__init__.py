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

    kitetow wind couette --preset quick --np 2            # about 2 min, Re = 1000, 32^3
    kitetow wind couette --preset default --np 2          # Re = 2000, 48^3, 600 s of flow
    mpirun --allow-run-as-root -np 2 python -m kitetow.wind.couette --preset default

or from Python ``generate_couette(PRESETS["quick"])``. The result is cached under
``cached_path("couette", params)`` (a second request is a file lookup); a killed generation
resumes from its last checkpoint (``<out>.work-<hash>/``, written atomically every minute).

Cost on this 2-core machine, idle, 2 ranks (docs/wind-couette.md): ``quick`` 2 min of wall
time; ``default`` 18.5-21.5 min (1.4 wall seconds per simulated second, the stepping with the
batched SBDF2 step of :mod:`kitetow.wind.couette.stepper` 0.9). The 8x8x16 test case takes
2-3 s.

Output
------
netCDF (h5netcdf), float32 ``u, v, w`` [m/s] on ``(time, z, y, x)``, lab frame, z = height above
ground [m]; uniform periodic x and y with attributes ``x_period``, ``y_period`` [m].

Modules (this package re-exports their public names)
----------------------------------------------------
:mod:`~kitetow.wind.couette.params` (:class:`CouetteParams`, presets),
:mod:`~kitetow.wind.couette.solver` (the Dedalus problem and its stepping),
:mod:`~kitetow.wind.couette.resample` (native grid -> output grid),
:mod:`~kitetow.wind.couette.run` (the spin-up/record state machine, checkpoints, resume),
:mod:`~kitetow.wind.couette.output` (the file, through the gridded writer; statistics),
:mod:`~kitetow.wind.couette.progress` (progress bars),
:mod:`~kitetow.wind.couette.stepper` (the SBDF2 step with its linear algebra batched),
:mod:`~kitetow.wind.couette.launch` (``mpirun``, the module entry point, the benchmark on N
ranks).
"""

from kitetow.wind.couette.errors import CouetteBlowupError, CouetteError, CouetteSpinupError
from kitetow.wind.couette.launch import launch_benchmark, launch_mpi
from kitetow.wind.couette.output import couette_statistics
from kitetow.wind.couette.params import (
    KIND,
    PRESETS,
    CouetteParams,
    couette_params,
    parse_assignments,
)
from kitetow.wind.couette.run import generate_couette
from kitetow.wind.couette.solver import INSTALL_HINT, STEPPERS, benchmark_generation, benchmark_line

__all__ = [
    "INSTALL_HINT",
    "KIND",
    "PRESETS",
    "STEPPERS",
    "CouetteBlowupError",
    "CouetteError",
    "CouetteParams",
    "CouetteSpinupError",
    "benchmark_generation",
    "benchmark_line",
    "couette_params",
    "couette_statistics",
    "generate_couette",
    "launch_benchmark",
    "launch_mpi",
    "parse_assignments",
]
