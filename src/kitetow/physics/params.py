"""Pack the validated configuration into the physics bundle the compiled kernels take."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from kitetow.config import Config
from kitetow.physics.layout import (
    N_PARAM,
    P_AREA,
    P_DT,
    P_G,
    P_HALF_RHO_A,
    P_INV_M_KITE,
    P_INV_M_VEH,
    P_INV_R,
    P_M_KITE,
    P_M_VEH,
    P_MU,
    P_N_MAX,
    P_N_SUB,
    P_R,
    P_RAIL,
    P_RHO,
    P_STOP_REV,
    P_V_REST,
    P_Z_CRASH,
)


class PhysicsBundle(NamedTuple):
    """Everything a physics kernel needs besides the state and the wind, as one value.

    A NamedTuple of float64 arrays: the compiled kernels take it as one argument (numba types
    it as a named tuple of arrays; it may go into a parallel loop, being flat) and read its
    fields by name.

    Attributes:
        p: parameter vector (``P_*`` indices of :mod:`kitetow.physics.layout`), SI units.
        cl: lift coefficient per attack-angle index [-].
        cd: drag coefficient per attack-angle index [-].
        alpha: attack-angle grid [rad].
        psi: bank-angle grid [rad].
    """

    p: NDArray[np.float64]
    cl: NDArray[np.float64]
    cd: NDArray[np.float64]
    alpha: NDArray[np.float64]
    psi: NDArray[np.float64]

    @property
    def n_alpha(self) -> int:
        """Number of attack angles."""
        return int(self.cl.shape[0])

    @property
    def n_psi(self) -> int:
        """Number of bank angles."""
        return int(self.psi.shape[0])


#: The former name of :class:`PhysicsBundle`.
PhysicsArrays = PhysicsBundle


def steps_per(interval: float, dt: float, what: str) -> int:
    """Number of steps of length ``dt`` in ``interval``; it must be a whole number."""
    n = interval / dt
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise ValueError(f"{what} ({interval} s) is not a whole number of physics steps dt={dt} s")
    return round(n)


def pack(config: Config, duration: float | None = None) -> PhysicsBundle:
    """Build the kernel arrays from ``config``; ``duration`` [s] overrides the episode length."""
    dt = config.integrator.dt
    t_ep = config.episode.duration if duration is None else duration
    p = np.zeros(N_PARAM)
    p[P_M_KITE] = config.kite.mass
    p[P_M_VEH] = config.vehicle.mass
    p[P_AREA] = config.kite.area
    p[P_R] = config.tether.length
    p[P_MU] = config.vehicle.friction_coefficient
    p[P_RHO] = config.atmosphere.air_density
    p[P_G] = config.atmosphere.gravity
    p[P_DT] = dt
    p[P_Z_CRASH] = config.episode.crash_height
    p[P_V_REST] = config.vehicle.rest_speed
    p[P_RAIL] = 1.0 if config.vehicle.motion == "rail" else 0.0
    p[P_STOP_REV] = 1.0 if config.vehicle.stop_on_reversal else 0.0
    p[P_N_SUB] = steps_per(config.control.decision_interval, dt, "control.decision_interval")
    p[P_N_MAX] = math.floor(t_ep / dt + 1e-9)
    p[P_INV_M_KITE] = 1.0 / p[P_M_KITE]
    p[P_INV_M_VEH] = 1.0 / p[P_M_VEH]
    p[P_INV_R] = 1.0 / p[P_R]
    p[P_HALF_RHO_A] = 0.5 * p[P_RHO] * p[P_AREA]
    return PhysicsBundle(
        p=p,
        cl=np.asarray(config.aero.cl, dtype=np.float64),
        cd=np.asarray(config.aero.cd, dtype=np.float64),
        alpha=np.asarray(config.aero.alpha_rad, dtype=np.float64),
        psi=np.asarray(config.control.psi_rad, dtype=np.float64),
    )
