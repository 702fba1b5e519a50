"""A pumping (yo-yo) ground station: the kite on a tether of variable length L(t), compiled.

The ground station sits at the origin; the kite is the towing model's point mass with the same
aerodynamics (:func:`kitetow.physics.dynamics.aerodynamic_force`), bank angle, gravity and wind
samplers. The tether is straight and inextensible with |x_k| = L(t); the winch is a
speed-controlled drive whose reel speed v_r = L' follows the commanded speed v_c with a
first-order lag,

    L'' = (v_c - v_r) / tau,   |v_c| <= v_r_max,   L_min <= L <= L_max,

and stops (v_r = 0) when the tether reaches a length limit while moving towards it. The
tension follows from the second derivative of |x_k|^2 = L^2, x_k . a_k + |v_k|^2 = L L'' + L'^2,
with m a_k = F_aer + m g - T e_r:

    T = m (F_aer . x_k / m + |v_k|^2 - g z_k - L L'' - v_r^2) / L.

The reel power is P = T v_r (positive when reeling out: the ground station generates). The
derivation, the choice of the winch model and its validation are in ``docs/physics.md``
("Pumping ground station").

The kinematic state inside a decision is a 9-tuple
``y = (kx, ky, kz, kvx, kvy, kvz, L, v_r, W)`` with W the reel work int T v_r dt [J] (carried
as a state so that RK4 integrates it to fourth order). Parameters are a :class:`PumpParams`
named tuple of floats; the state of one episode is a float64 array with the ``Q_*`` indices
below, and a decision reports into an array with the ``PO_*`` indices.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee, njit_inline
from kitetow.config import Config
from kitetow.config.pump import PumpConfig
from kitetow.physics.decision import apply_action, continuous_controls
from kitetow.physics.dynamics import aerodynamic_force
from kitetow.physics.layout import (
    CRASHED,
    NONFINITE,
    RUNNING,
    S_IALPHA,
    S_IPSI,
    S_WIND_T0,
    TIME_LIMIT,
)
from kitetow.physics.params import steps_per

# ----------------------------------------------------------------------------- state
Q_KX, Q_KY, Q_KZ = 0, 1, 2  # kite position, ground station at the origin [m]
Q_KVX, Q_KVY, Q_KVZ = 3, 4, 5  # kite velocity [m/s]
Q_L = 6  # tether length L [m]
Q_VR = 7  # reel speed v_r = L', positive reeling out [m/s]
Q_WORK = 8  # reel work of the episode, int T v_r dt (generated energy) [J]
Q_T = 9  # time since the start of the episode [s]
Q_TENSION = 10  # tether tension of the last step [N]
Q_SINBETA = 11  # sin(beta) of the last step [-]
Q_VC = 12  # commanded reel speed of the current decision [m/s]
Q_IALPHA = S_IALPHA  # index into the attack-angle table (as the towing state: apply_action)
Q_IPSI = S_IPSI  # index into the bank-angle table [-]
Q_WIND_T0 = S_WIND_T0  # flow-time offset of this episode [s]
Q_STEP = 16  # physics steps done in this episode [-]
Q_AKX, Q_AKY, Q_AKZ = 17, 18, 19  # kite acceleration of the last step [m/s^2]
Q_LACC = 20  # reel acceleration L'' of the last step [m/s^2]
Q_ALPHA = 21  # attack angle applied in the current decision [rad] (set by the environments)
Q_PSI = 22  # bank angle applied in the current decision [rad] (set by the environments)
N_PUMP_STATE = 23
assert (Q_IALPHA, Q_IPSI, Q_WIND_T0) == (13, 14, 15)

PUMP_STATE_NAMES: tuple[str, ...] = (
    "kite_x", "kite_y", "kite_z", "kite_vx", "kite_vy", "kite_vz", "tether_length",
    "reel_speed", "reel_work", "time", "tension", "sin_beta", "reel_command", "i_alpha",
    "i_psi", "wind_time_offset", "step", "kite_ax", "kite_ay", "kite_az", "reel_acceleration",
    "alpha", "psi",
)  # fmt: skip

# ----------------------------------------------------------------------------- decision output
PO_N_STEPS = 0  # physics steps integrated in this decision [-]
PO_ENERGY = 1  # reel energy of the decision, int T v_r dt [J]
PO_T_MAX = 2  # peak tension of the decision [N]
PO_KZ = 3  # kite height at the end [m]
PO_T = 4  # episode time at the end [s]
PO_BETA = 5  # relative-wind angle of the last step [rad]
N_PUMP_OUT = 6

#: Reel actions of :func:`pump_decision`: action = 9 reel + steer, reel in {0, 1, 2}.
REEL_IN, REEL_HOLD, REEL_OUT = 0, 1, 2
#: Actions of :func:`pump_decision`: 9 steering moves (as towing) x 3 reel commands.
N_PUMP_ACTIONS = 27


class PumpParams(NamedTuple):
    """Parameters of the pumping kernels (SI units), built by :func:`pack_pump`."""

    m_kite: float  # kite mass m [kg]
    inv_m_kite: float  # 1/m [1/kg]
    half_rho_a: float  # rho A / 2 [kg/m]
    g: float  # gravity [m/s^2]
    dt: float  # physics step h [s]
    z_crash: float  # crash height [m]
    inv_tau: float  # 1/tau, inverse time constant of the reel speed [1/s]
    v_max: float  # bound of the reel speed and its command [m/s]
    l_min: float  # shortest tether [m]
    l_max: float  # longest tether [m]
    v_out: float  # commanded speed of the reel-out action [m/s]
    v_in: float  # commanded speed of the reel-in action (> 0, reeling in) [m/s]
    n_sub: float  # physics steps per decision [-]
    n_max: float  # the episode ends after step n_max + 1 [-]


# ----------------------------------------------------------------------------- equations
@njit_inline
def reel_command(pp: Any, length: float, vc: float) -> float:
    """The commanded reel speed the winch follows: ``vc`` clipped to +-v_max, and never
    towards a length limit the tether has reached (the reel stays stopped there)."""
    v = min(max(vc, -pp.v_max), pp.v_max)
    if length >= pp.l_max:
        v = min(v, 0.0)
    if length <= pp.l_min:
        v = max(v, 0.0)
    return v


@njit_inline
def pump_accelerations(
    pp: Any,
    kx: float,
    ky: float,
    kz: float,
    kvx: float,
    kvy: float,
    kvz: float,
    length: float,
    vr: float,
    lacc: float,
    ux: float,
    uy: float,
    uz: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
) -> tuple[float, float, float, float, float]:
    """Kite acceleration, tension and sin(beta) for tether length L, reel speed and L''.

    Returns ``(akx, aky, akz, tension, sin_beta)`` [m/s^2, N, -]. The tension is the
    Lagrange multiplier of |x_k|^2 = L^2 at the acceleration level (module docstring); with
    v_r = L'' = 0 it is the towing model's held-vehicle tension, operation for operation.
    """
    inv_m = pp.inv_m_kite
    g = pp.g
    inv_l = 1.0 / length
    erx = kx * inv_l
    ery = ky * inv_l
    erz = kz * inv_l
    fx, fy, fz, sinbeta = aerodynamic_force(
        pp.half_rho_a, erx, ery, erz, kvx - ux, kvy - uy, kvz - uz, cl, cd, cpsi, spsi
    )
    acal = (fx * kx + fy * ky + fz * kz) * inv_m + kvx * kvx + kvy * kvy + kvz * kvz
    tension = (acal - g * kz - length * lacc - vr * vr) * inv_l * pp.m_kite
    akx = (fx - tension * erx) * inv_m
    aky = (fy - tension * ery) * inv_m
    akz = (fz - tension * erz) * inv_m - g
    return akx, aky, akz, tension, sinbeta


@njit_inline
def pump_project(pp: Any, y: Any) -> Any:
    """Return ``y`` with |x_k| = L and the radial kite velocity equal to v_r.

    The kite is moved radially and its radial velocity is set to the reel speed (the ground
    station takes the impulse). 1/|x_k| is one Newton step for the inverse square root from
    1/L while delta = |x_k|^2/L^2 - 1 < 1e-4 (error 3/8 delta^2; delta ~ (h v_t / L)^2, so
    below 2e-9 relative even for a kite at 290 m/s on 35 m), a full square root otherwise:
    the towing kernel's projection (:func:`kitetow.physics.integrators.project`) with a held
    vehicle, operation for operation.
    """
    kx, ky, kz, kvx, kvy, kvz, length, vr, work = y
    g0 = 1.0 / length
    l2 = kx * kx + ky * ky + kz * kz
    delta = l2 * g0 * g0 - 1.0
    il = g0 * (1.0 - 0.5 * delta)
    if abs(delta) > 1e-4:
        il = 1.0 / np.sqrt(l2)
    erx = kx * il
    ery = ky * il
    erz = kz * il
    w = kvx * erx + kvy * ery + kvz * erz - vr
    return (
        length * erx, length * ery, length * erz,
        kvx - w * erx, kvy - w * ery, kvz - w * erz, length, vr, work,
    )  # fmt: skip


@njit_inline
def _stop_at_limits(pp: Any, length: float, vr: float) -> tuple[float, float]:
    """(L, v_r) with L clamped to [L_min, L_max]; the reel stops where it was clamped."""
    vr = min(max(vr, -pp.v_max), pp.v_max)
    if length > pp.l_max:
        return pp.l_max, 0.0
    if length < pp.l_min:
        return pp.l_min, 0.0
    return length, vr


@njit_inline
def pump_euler(
    pp: Any,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    vc: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """One semi-implicit Euler step (the towing scheme: velocities first, positions with the
    new ones; the reel likewise), then :func:`pump_project`.

    Returns ``(y_new, aux)`` with ``aux = (akx, aky, akz, tension, sin_beta, L'')`` at the
    start of the step. The reel work of the step is T (L_new - L).
    """
    kx, ky, kz, kvx, kvy, kvz, length, vr, work = y
    h = pp.dt
    ux, uy, uz = wind(wdata, wrng, t, kx, ky, kz)
    lacc = (reel_command(pp, length, vc) - vr) * pp.inv_tau
    akx, aky, akz, tension, sinbeta = pump_accelerations(
        pp, kx, ky, kz, kvx, kvy, kvz, length, vr, lacc, ux, uy, uz, cl, cd, cpsi, spsi
    )
    vr1 = vr + h * lacc
    l1, vr1 = _stop_at_limits(pp, length + h * vr1, vr1)
    kvx += h * akx
    kvy += h * aky
    kvz += h * akz
    y1 = (
        kx + h * kvx, ky + h * kvy, kz + h * kvz, kvx, kvy, kvz, l1, vr1,
        work + tension * (l1 - length),
    )  # fmt: skip
    return pump_project(pp, y1), (akx, aky, akz, tension, sinbeta, lacc)


@njit_inline
def _pump_deriv(
    pp: Any,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    vc: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """dy/dt of the 9-tuple and the step diagnostics."""
    ux, uy, uz = wind(wdata, wrng, t, y[0], y[1], y[2])
    lacc = (reel_command(pp, y[6], vc) - y[7]) * pp.inv_tau
    a = pump_accelerations(
        pp, y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], lacc, ux, uy, uz, cl, cd, cpsi, spsi
    )
    dy = (y[3], y[4], y[5], a[0], a[1], a[2], y[7], lacc, a[3] * y[7])
    return dy, (a[0], a[1], a[2], a[3], a[4], lacc)


@njit_inline
def _axpy9(y: Any, a: float, k: Any) -> Any:
    """y + a k for 9-tuples."""
    return (
        y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4],
        y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8],
    )  # fmt: skip


@njit_inline
def pump_rk4(
    pp: Any,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    vc: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """One classical RK4 step of the index-reduced equations (reel work included), then the
    length limits and :func:`pump_project`. At a length limit the scheme is first order."""
    h = pp.dt
    k1, aux = _pump_deriv(pp, y, t, cl, cd, cpsi, spsi, vc, wind, wdata, wrng)
    k2, _ = _pump_deriv(
        pp, _axpy9(y, 0.5 * h, k1), t + 0.5 * h, cl, cd, cpsi, spsi, vc, wind, wdata, wrng
    )
    k3, _ = _pump_deriv(
        pp, _axpy9(y, 0.5 * h, k2), t + 0.5 * h, cl, cd, cpsi, spsi, vc, wind, wdata, wrng
    )
    k4, _ = _pump_deriv(pp, _axpy9(y, h, k3), t + h, cl, cd, cpsi, spsi, vc, wind, wdata, wrng)
    w = h / 6.0
    y1 = (
        y[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        y[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        y[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        y[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        y[4] + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        y[5] + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        y[6] + w * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        y[7] + w * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
        y[8] + w * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
    )
    l1, vr1 = _stop_at_limits(pp, y1[6], y1[7])
    y1 = (y1[0], y1[1], y1[2], y1[3], y1[4], y1[5], l1, vr1, y1[8])
    return pump_project(pp, y1), aux


#: Pumping integrators by the configuration's scheme name (``integrator.scheme``).
PUMP_INTEGRATORS: dict[str, Callable[..., Any]] = {
    "semi_implicit_euler": pump_euler,
    "rk4": pump_rk4,
}


def get_pump_integrator(name: str) -> Callable[..., Any]:
    """The compiled pumping step registered as ``name``."""
    try:
        return PUMP_INTEGRATORS[name]
    except KeyError:
        raise ValueError(
            f"unknown integrator {name!r}; valid: {', '.join(PUMP_INTEGRATORS)}"
        ) from None


# ----------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class PumpArrays:
    """Everything a pumping kernel needs besides the state and the wind.

    Attributes:
        pp: the parameters (SI units).
        cl, cd: lift and drag coefficient per attack-angle index [-].
        alpha: attack-angle grid [rad].
        psi: bank-angle grid [rad].
        config: the ``[pump]`` section the parameters were built from.
    """

    pp: PumpParams
    cl: NDArray[np.float64]
    cd: NDArray[np.float64]
    alpha: NDArray[np.float64]
    psi: NDArray[np.float64]
    config: PumpConfig


def pack_pump(config: Config, duration: float | None = None) -> PumpArrays:
    """Build the pumping kernel parameters from ``config`` (``[pump]`` or its defaults);
    ``duration`` [s] overrides ``pump.duration``."""
    pc = config.pump or PumpConfig()
    dt = config.integrator.dt
    if pc.time_constant < dt:
        raise ValueError(f"pump.time_constant = {pc.time_constant}: below integrator.dt = {dt} s")
    t_ep = pc.duration if duration is None else duration
    pp = PumpParams(
        m_kite=float(config.kite.mass),
        inv_m_kite=1.0 / config.kite.mass,
        half_rho_a=0.5 * config.atmosphere.air_density * config.kite.area,
        g=float(config.atmosphere.gravity),
        dt=float(dt),
        z_crash=float(config.episode.crash_height),
        inv_tau=1.0 / pc.time_constant,
        v_max=float(pc.max_reel_speed),
        l_min=float(pc.min_length),
        l_max=float(pc.max_length),
        v_out=float(pc.reel_out_speed),
        v_in=float(pc.reel_in_speed),
        n_sub=float(steps_per(config.control.decision_interval, dt, "control.decision_interval")),
        n_max=float(math.floor(t_ep / dt + 1e-9)),
    )
    return PumpArrays(
        pp=pp,
        cl=np.asarray(config.aero.cl, dtype=np.float64),
        cd=np.asarray(config.aero.cd, dtype=np.float64),
        alpha=np.asarray(config.aero.alpha_rad, dtype=np.float64),
        psi=np.asarray(config.control.psi_rad, dtype=np.float64),
        config=pc,
    )


# ----------------------------------------------------------------------------- kernels
@njit
def pump_reset(
    s: np.ndarray,
    length: float,
    theta0: float,
    phi0: float,
    i_alpha: int,
    i_psi: int,
    wind_t0: float,
) -> None:
    """At rest, tether of length ``length`` [m] at polar angle ``theta0`` from the vertical and
    azimuth ``phi0`` from +x [rad], reel stopped, controls at the given grid indices."""
    s[:] = 0.0
    s[Q_KX] = length * np.sin(theta0) * np.cos(phi0)
    s[Q_KY] = length * np.sin(theta0) * np.sin(phi0)
    s[Q_KZ] = length * np.cos(theta0)
    s[Q_L] = length
    s[Q_IALPHA] = float(i_alpha)
    s[Q_IPSI] = float(i_psi)
    s[Q_WIND_T0] = wind_t0


@njit_callee
def _load(s: np.ndarray) -> Any:
    return (
        s[Q_KX], s[Q_KY], s[Q_KZ], s[Q_KVX], s[Q_KVY], s[Q_KVZ], s[Q_L], s[Q_VR], s[Q_WORK],
    )  # fmt: skip


@njit_callee
def _store(s: np.ndarray, y: Any, aux: Any, n_step: int, h: float) -> None:
    s[Q_KX], s[Q_KY], s[Q_KZ] = y[0], y[1], y[2]
    s[Q_KVX], s[Q_KVY], s[Q_KVZ] = y[3], y[4], y[5]
    s[Q_L], s[Q_VR], s[Q_WORK] = y[6], y[7], y[8]
    s[Q_AKX], s[Q_AKY], s[Q_AKZ] = aux[0], aux[1], aux[2]
    s[Q_TENSION] = aux[3]
    s[Q_SINBETA] = aux[4]
    s[Q_LACC] = aux[5]
    s[Q_STEP] = float(n_step)
    s[Q_T] = n_step * h


@njit_callee
def _load_aux(s: np.ndarray) -> Any:
    return (s[Q_AKX], s[Q_AKY], s[Q_AKZ], s[Q_TENSION], s[Q_SINBETA], s[Q_LACC])


@njit
def pump_interval(
    s: np.ndarray,
    pp: Any,
    cl: float,
    cd: float,
    psi: float,
    vc: float,
    n_steps: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
) -> int:
    """Integrate up to ``n_steps`` physics steps with fixed controls and reel command ``vc``
    [m/s]; stop on a crash (z_k <= crash height) or at the time limit (after step n_max + 1,
    as the towing kernel). Writes ``out`` (``PO_*``) and returns the status code."""
    cpsi = np.cos(psi)
    spsi = np.sin(psi)
    h = pp.dt
    t0 = s[Q_WIND_T0]
    y = _load(s)
    w0 = y[8]
    n0 = int(s[Q_STEP])
    n_run = 0
    if n_steps > 0:
        n_run = max(1, min(n_steps, int(pp.n_max) + 1 - n0))
    aux = _load_aux(s)
    t_max = -np.inf
    n_done = 0
    crashed = False
    nf = float(n0)
    while n_done < n_run:
        y, aux = step(pp, y, t0 + nf * h, cl, cd, cpsi, spsi, vc, wind, wdata, wrng)
        nf += 1.0
        n_done += 1
        t_max = max(t_max, aux[3])
        if y[2] <= pp.z_crash:
            crashed = True
            break
    n = n0 + n_done
    _store(s, y, aux, n, h)
    s[Q_VC] = vc
    status = RUNNING
    if crashed:
        status = CRASHED
    elif n_done > 0 and n >= int(pp.n_max) + 1:
        status = TIME_LIMIT
    acc = y[0] + y[1] + y[2] + y[3] + y[4] + y[5] + y[6] + y[7] + y[8]
    if not np.isfinite(acc):
        status = NONFINITE
    out[PO_N_STEPS] = n_done
    out[PO_ENERGY] = y[8] - w0
    out[PO_T_MAX] = t_max if n_done > 0 else aux[3]
    out[PO_KZ] = y[2]
    out[PO_T] = s[Q_T]
    out[PO_BETA] = np.arcsin(min(1.0, max(-1.0, aux[4])))
    return status


@njit_callee
def reel_speed_command(pp: Any, reel: int) -> float:
    """The commanded reel speed [m/s] of reel action ``reel`` (0 in, 1 hold, 2 out)."""
    if reel == REEL_OUT:
        return pp.v_out
    if reel == REEL_IN:
        return -pp.v_in
    return 0.0


@njit_callee
def reel_class(vc: float) -> int:
    """The reel action a commanded speed ``vc`` [m/s] stands for: ``REEL_OUT`` when positive,
    ``REEL_IN`` when negative, ``REEL_HOLD`` at zero (what the guidance's phase follows)."""
    if vc > 0.0:
        return REEL_OUT
    if vc < 0.0:
        return REEL_IN
    return REEL_HOLD


@njit
def pump_decision_box(
    s: np.ndarray,
    pp: Any,
    alpha_table: np.ndarray,
    cl_table: np.ndarray,
    cd_table: np.ndarray,
    psi_table: np.ndarray,
    alpha_cmd: float,
    psi_cmd: float,
    vc_cmd: float,
    max_dalpha: float,
    max_dpsi: float,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
) -> int:
    """One decision of continuous commands: attack and bank angle targets ``alpha_cmd``,
    ``psi_cmd`` [rad] through :func:`~kitetow.physics.decision.continuous_controls` (clipped
    to the grids' ranges and to ``max_dalpha``, ``max_dpsi`` [rad] from the angles applied so
    far, ``s[Q_ALPHA]``, ``s[Q_PSI]``, which they replace; CL, CD interpolated in alpha), the
    reel speed command ``vc_cmd`` [m/s] clipped to [-v_in, v_out] (the discrete reel commands
    are its ends and 0); then ``n_sub`` physics steps as :func:`pump_decision`."""
    a, ps, cl, cd = continuous_controls(
        s, alpha_cmd, psi_cmd, s[Q_ALPHA], s[Q_PSI], max_dalpha, max_dpsi, alpha_table,
        cl_table, cd_table, psi_table,
    )  # fmt: skip
    s[Q_ALPHA] = a
    s[Q_PSI] = ps
    vc = min(max(vc_cmd, -pp.v_in), pp.v_out)
    return pump_interval(s, pp, cl, cd, ps, vc, int(pp.n_sub), step, wind, wdata, wrng, out)


@njit
def pump_decision(
    s: np.ndarray,
    pp: Any,
    cl_table: np.ndarray,
    cd_table: np.ndarray,
    psi_table: np.ndarray,
    action: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
) -> int:
    """One decision: ``action`` = 9 reel + steer; ``steer`` moves (alpha, psi) as the towing
    action (:func:`kitetow.physics.decision.apply_action`), ``reel`` in {0 reel in, 1 hold,
    2 reel out} sets the commanded reel speed; then ``n_sub`` physics steps."""
    apply_action(s, action % 9, cl_table.shape[0], psi_table.shape[0])
    ia = int(s[Q_IALPHA])
    vc = reel_speed_command(pp, action // 9)
    return pump_interval(
        s, pp, cl_table[ia], cd_table[ia], psi_table[int(s[Q_IPSI])], vc, int(pp.n_sub), step,
        wind, wdata, wrng, out,
    )  # fmt: skip


@njit
def pump_rollout(
    s: np.ndarray,
    pp: Any,
    cl: float,
    cd: float,
    psi: float,
    vc: float,
    n_steps: int,
    record_every: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    traj: np.ndarray,
) -> int:
    """Integrate ``n_steps`` with fixed controls and reel command, storing the state every
    ``record_every`` steps into ``traj`` (row 0 the initial state); crash and time limit are
    ignored (for physics tests). Returns the rows written."""
    cpsi = np.cos(psi)
    spsi = np.sin(psi)
    h = pp.dt
    t0 = s[Q_WIND_T0]
    n = int(s[Q_STEP])
    y = _load(s)
    aux = _load_aux(s)
    traj[0, :] = s
    rows = 1
    s[Q_VC] = vc
    for i in range(n_steps):
        y, aux = step(pp, y, t0 + n * h, cl, cd, cpsi, spsi, vc, wind, wdata, wrng)
        n += 1
        if (i + 1) % record_every == 0 and rows < traj.shape[0]:
            _store(s, y, aux, n, h)
            traj[rows, :] = s
            rows += 1
    _store(s, y, aux, n, h)
    return rows
