"""Time integrators, registered by name. Each advances the kinematic state by one step ``h``.

The kinematic state is a tuple of 10 floats ``y = (kx, ky, kz, kvx, kvy, kvz, vx, vy, vvx, vvy)``
(kite position and velocity, vehicle position and velocity on the ground; SI units); inside
compiled loops it lives in registers. Every scheme has the signature::

    step(p, y, t, cl, cd, cpsi, spsi, wind, wdata, wrng) -> (y_new, aux)

with ``p`` the parameter vector (:mod:`kitetow.physics.layout`), ``t`` the flow time [s] at the
start of the step, ``(cl, cd)`` the aerodynamic coefficients and ``(cpsi, spsi)`` cos/sin of the
bank angle of the current decision, and ``wind(wdata, wrng, t, x, y, z) -> (u_x, u_y, u_z)`` a
compiled wind sampler. ``aux = (akx, aky, akz, avx, avy, tension, held, fallback, sin_beta)``
is the output of :func:`~kitetow.physics.dynamics.accelerations` at the start of the step.
All schemes call that one function and end with :func:`project`, which puts the kite back on the
tether sphere (|x_k - x_v| = R) and removes the radial relative velocity with an impulse along the
tether that conserves horizontal momentum.

* ``semi_implicit_euler``: the paper's scheme (symplectic Euler: velocities first, positions
  with the new velocities), first order. The reference default at h = 1 ms.
* ``rk4``: classical fourth-order Runge-Kutta on the index-reduced equations (tension from the
  acceleration-level constraint), then the same projection.

See ``docs/physics.md`` for the accuracy per unit of cost of each scheme.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from kitetow._jit import njit_inline
from kitetow.physics.dynamics import accelerations
from kitetow.physics.layout import (
    P_DT,
    P_INV_M_KITE,
    P_INV_M_VEH,
    P_INV_R,
    P_MU,
    P_R,
    P_RAIL,
    P_STOP_REV,
    P_V_REST,
)

Y = tuple[float, float, float, float, float, float, float, float, float, float]


@njit_inline
def impulse_gain(p: np.ndarray, y: Any) -> tuple[float, float]:
    """(1/(1/m + |e_r,h|^2/M) [kg], |e_r,h|^2) for the tether direction of ``y``: the effective
    mass of the two bodies along the tether, and the squared horizontal part of e_r."""
    inv_r = p[P_INV_R]
    erx = (y[0] - y[6]) * inv_r
    ery = 0.0 if p[P_RAIL] != 0.0 else (y[1] - y[7]) * inv_r
    he2 = erx * erx + ery * ery
    return 1.0 / (p[P_INV_M_KITE] + he2 * p[P_INV_M_VEH]), he2


@njit_inline
def project(p: np.ndarray, y: Any, held: bool, gain0: Any) -> Any:
    """Return ``y`` with |x_k - x_v| = R and (v_k - v_v) . e_r = 0.

    The position correction moves the kite radially; 1/|d| is one Newton step for the inverse
    square root started from 1/R, exact to rounding while |d|^2/R^2 - 1 < 1e-4 (one step of
    1 ms moves it by about 1e-7), with a full square root otherwise. The velocity correction is
    an impulse J = gain * w along the tether on both bodies (kite -J e_r, vehicle +J e_r,h), so
    the horizontal momentum m v_k,h + M v_v is unchanged exactly. ``gain0`` is
    :func:`impulse_gain` of the state at the start of the step (its division runs off the
    critical path); one Newton step corrects it to the new direction, leaving a radial velocity
    below 1e-9 of the one removed. A held vehicle does not move: the kite alone is corrected.
    """
    kx, ky, kz, kvx, kvy, kvz, vx, vy, vvx, vvy = y
    r = p[P_R]
    g0 = p[P_INV_R]
    dx = kx - vx
    dy = ky - vy
    dz = kz
    l2 = dx * dx + dy * dy + dz * dz
    delta = l2 * g0 * g0 - 1.0
    il = g0 * (1.0 - 0.5 * delta)  # Newton step for 1/sqrt(l2) from 1/R; error 3/8 delta^2
    if abs(delta) > 1e-4:
        il = 1.0 / np.sqrt(l2)
    erx = dx * il
    ery = dy * il
    erz = dz * il
    kx = vx + r * erx
    ky = vy + r * ery
    kz = r * erz
    w = (kvx - vvx) * erx + (kvy - vvy) * ery + kvz * erz
    if held:
        return (kx, ky, kz, kvx - w * erx, kvy - w * ery, kvz - w * erz, vx, vy, vvx, vvy)
    gain, he2_0 = gain0
    he2 = erx * erx if p[P_RAIL] != 0.0 else erx * erx + ery * ery
    gain = gain * (1.0 - (he2 - he2_0) * p[P_INV_M_VEH] * gain)
    j = w * gain
    jk = j * p[P_INV_M_KITE]
    jv = j * p[P_INV_M_VEH]
    vvx += jv * erx
    if p[P_RAIL] == 0.0:
        vvy += jv * ery
    return (kx, ky, kz, kvx - jk * erx, kvy - jk * ery, kvz - jk * erz, vx, vy, vvx, vvy)


@njit_inline
def semi_implicit_euler(
    p: np.ndarray,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """One step of the paper's semi-implicit Euler scheme (spec 1.6), then :func:`project`."""
    kx, ky, kz, kvx, kvy, kvz, vx, vy, vvx0, vvy0 = y
    h = p[P_DT]
    gain = impulse_gain(p, y)
    ux, uy, uz = wind(wdata, wrng, t, kx, ky, kz)
    aux = accelerations(
        p, kx, ky, kz, kvx, kvy, kvz, vx, vy, vvx0, vvy0, ux, uy, uz, cl, cd, cpsi, spsi
    )
    akx, aky, akz, avx, avy, _tension, held, _fallback, _sinbeta = aux
    vvx = vvx0 + h * avx
    vvy = vvy0 + h * avy
    stopped = False
    moving = vvx0 * vvx0 + vvy0 * vvy0 >= p[P_V_REST] * p[P_V_REST]
    if p[P_STOP_REV] != 0.0 and p[P_MU] > 0.0 and moving and vvx * vvx0 + vvy * vvy0 <= 0.0:
        # The velocity passes through zero within the step. With friction the vehicle comes to
        # rest there (to first order in h); the next step's static-friction check decides
        # whether it sticks or slides along the pull. Without it kinetic friction would flip
        # sign every step (the original code's chatter, stop_on_reversal = false).
        vvx = 0.0
        vvy = 0.0
        stopped = True  # at rest: the ground, not the vehicle, takes the projection impulse
    kvx += h * akx
    kvy += h * aky
    kvz += h * akz
    y1 = (
        kx + h * kvx, ky + h * kvy, kz + h * kvz, kvx, kvy, kvz,
        vx + h * vvx, vy + h * vvy, vvx, vvy,
    )  # fmt: skip
    return project(p, y1, held or stopped, gain), aux


@njit_inline
def _axpy(y: Any, a: float, k: Any) -> Any:
    """y + a k for 10-tuples."""
    return (
        y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4],
        y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8], y[9] + a * k[9],
    )  # fmt: skip


@njit_inline
def _deriv(
    p: np.ndarray,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """dy/dt and the accelerations' auxiliary outputs."""
    ux, uy, uz = wind(wdata, wrng, t, y[0], y[1], y[2])
    a = accelerations(
        p,
        y[0],
        y[1],
        y[2],
        y[3],
        y[4],
        y[5],
        y[6],
        y[7],
        y[8],
        y[9],
        ux,
        uy,
        uz,
        cl,
        cd,
        cpsi,
        spsi,
    )
    if a[6]:  # held: the vehicle does not move
        return (y[3], y[4], y[5], a[0], a[1], a[2], 0.0, 0.0, 0.0, 0.0), a
    return (y[3], y[4], y[5], a[0], a[1], a[2], y[8], y[9], a[3], a[4]), a


@njit_inline
def rk4(
    p: np.ndarray,
    y: Any,
    t: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
) -> Any:
    """One classical RK4 step of the index-reduced equations, then :func:`project`.

    The friction state (held or sliding) is decided per stage by
    :func:`~kitetow.physics.dynamics.accelerations`; across a stick-slip transition the scheme
    is only first order, as any fixed-step method is.
    """
    h = p[P_DT]
    k1, aux = _deriv(p, y, t, cl, cd, cpsi, spsi, wind, wdata, wrng)
    k2, a2 = _deriv(p, _axpy(y, 0.5 * h, k1), t + 0.5 * h, cl, cd, cpsi, spsi, wind, wdata, wrng)
    k3, a3 = _deriv(p, _axpy(y, 0.5 * h, k2), t + 0.5 * h, cl, cd, cpsi, spsi, wind, wdata, wrng)
    k4, a4 = _deriv(p, _axpy(y, h, k3), t + h, cl, cd, cpsi, spsi, wind, wdata, wrng)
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
        y[9] + w * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
    )
    held = aux[6] and a4[6]
    fallback = aux[7] or a2[7] or a3[7] or a4[7]
    if held:
        y1 = (y1[0], y1[1], y1[2], y1[3], y1[4], y1[5], y[6], y[7], 0.0, 0.0)
    aux = (aux[0], aux[1], aux[2], aux[3], aux[4], aux[5], aux[6], fallback, aux[8])
    return project(p, y1, held, impulse_gain(p, y)), aux


@dataclass(frozen=True)
class Integrator:
    """One registered time integrator and what the kernels need to know about it.

    Attributes:
        name: the configuration name (``integrator.scheme``).
        step: the compiled step ``step(p, y, t, cl, cd, cpsi, spsi, wind, wdata, wrng)``.
        order: formal order of accuracy [-] (checked by tests/physics/test_convergence.py).
        stages: evaluations of the wind and of :func:`accelerations` per step [-] (the cost
            unit of docs/physics.md).
        wind_at_start: True if the scheme samples the wind once per step, at the state the
            step starts from (then the batch kernel can sample any wind for all lanes before
            the step, see :func:`kitetow.physics.batch.batch_mode`).
    """

    name: str
    step: Callable[..., Any]
    order: int
    stages: int
    wind_at_start: bool


#: The registry: configuration name -> :class:`Integrator`. Adding a scheme is one entry here
#: (and its name in ``kitetow.config._registry.INTEGRATOR_NAMES``, which the tests compare).
REGISTRY: dict[str, Integrator] = {
    e.name: e
    for e in (
        Integrator("semi_implicit_euler", semi_implicit_euler, order=1, stages=1,
                   wind_at_start=True),
        Integrator("rk4", rk4, order=4, stages=4, wind_at_start=False),
    )
}  # fmt: skip

#: Views of :data:`REGISTRY`: step function, order, stages, wind sampled at the start, by name.
INTEGRATORS: dict[str, Callable[..., Any]] = {n: e.step for n, e in REGISTRY.items()}
ORDER: dict[str, int] = {n: e.order for n, e in REGISTRY.items()}
STAGES: dict[str, int] = {n: e.stages for n, e in REGISTRY.items()}
WIND_AT_START: dict[str, bool] = {n: e.wind_at_start for n, e in REGISTRY.items()}


def integrator(name: str) -> Integrator:
    """The registry entry of ``name``; ``ValueError`` listing the valid names otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; valid: {', '.join(REGISTRY)}") from None


def get_integrator(name: str) -> Callable[..., Any]:
    """The compiled step function registered as ``name``."""
    return integrator(name).step
