"""The equations of motion of the kite + vehicle system, as one compiled function.

:func:`accelerations` returns the accelerations of kite and vehicle and the tether tension for
a given state, wind and control. Every integrator calls it; no other module writes an equation
of motion. The derivation, the frames and every difference from the original code are in
``docs/physics.md``; a summary:

* Aerodynamics [paper eq. (1), spec 1.3]: v_a = v_k - u, e_t = e_r x v_a / |.|,
  e_n = v_a x e_t / |.|, L = 1/2 rho A C_L |v_a|^2 (sin psi e_t + cos psi e_n),
  D = -1/2 rho A C_D |v_a| v_a.
* Tension from the second derivative of the constraint |d|^2 = R^2 (d = x_k - x_v), with the
  two normal-force branches N > 0 and N <= 0 (friction uses |N|), spec 1.5.
* Vehicle at rest: static friction holds it while the horizontal pull of the held-vehicle
  tension is at most mu |N|; otherwise it starts to slide along that pull.
"""

from __future__ import annotations

import numpy as np

from kitetow._jit import njit_inline
from kitetow.physics.layout import (
    P_G,
    P_HALF_RHO_A,
    P_INV_M_KITE,
    P_INV_M_VEH,
    P_INV_R,
    P_M_KITE,
    P_M_VEH,
    P_MU,
    P_R,
    P_RAIL,
    P_V_REST,
)


@njit_inline
def aerodynamic_force(
    q0: float,
    erx: float,
    ery: float,
    erz: float,
    vax: float,
    vay: float,
    vaz: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
) -> tuple[float, float, float, float]:
    """Aerodynamic force on the kite [N] and sin(beta) for relative velocity v_a [m/s].

    ``q0`` = rho A / 2 [kg/m]; ``e_r`` is the unit tether vector (tether root to kite).
    Returns (F_x, F_y, F_z, sin beta). When v_a is parallel to the tether the lift direction
    is undefined and only drag acts. The one aerodynamic model of kitetow: the towing
    equations (:func:`aero_force`) and the pumping ground station
    (:mod:`kitetow.physics.pump`) both call it.
    """
    va2 = vax * vax + vay * vay + vaz * vaz
    if va2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    va = np.sqrt(va2)
    qd = q0 * cd * va
    fx = -qd * vax
    fy = -qd * vay
    fz = -qd * vaz
    # c1 = e_r x v_a, so e_t = c1/|c1|. v_a x c1 has norm |v_a| |c1| (c1 is perpendicular to
    # v_a), so |v_a| e_t = |v_a| c1/|c1| and |v_a| e_n = (v_a x c1)/|c1|, and
    # L = q0 C_L |v_a| (sin psi |v_a| e_t + cos psi |v_a| e_n).
    c1x = ery * vaz - erz * vay
    c1y = erz * vax - erx * vaz
    c1z = erx * vay - ery * vax
    n1sq = c1x * c1x + c1y * c1y + c1z * c1z
    if n1sq > 1e-24 * va2:
        c2x = vay * c1z - vaz * c1y
        c2y = vaz * c1x - vax * c1z
        c2z = vax * c1y - vay * c1x
        lift = q0 * cl * np.sqrt(va2 / n1sq)  # = q0 C_L |v_a| / |c1|
        sva = spsi * va
        fx += lift * (sva * c1x + cpsi * c2x)
        fy += lift * (sva * c1y + cpsi * c2y)
        fz += lift * (sva * c1z + cpsi * c2z)
    return fx, fy, fz, vaz / va


@njit_inline
def aero_force(
    p: np.ndarray,
    erx: float,
    ery: float,
    erz: float,
    vax: float,
    vay: float,
    vaz: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
) -> tuple[float, float, float, float]:
    """:func:`aerodynamic_force` with rho A / 2 from the towing parameter vector ``p``."""
    return aerodynamic_force(p[P_HALF_RHO_A], erx, ery, erz, vax, vay, vaz, cl, cd, cpsi, spsi)


@njit_inline
def _sliding_tension(
    acal: float, g: float, m_veh: float, inv_mv: float, dz: float, cz: float, c0: float, b: float
) -> tuple[float, bool]:
    """Tension for a sliding vehicle, choosing the consistent normal-force branch.

    ``b`` = mu (d_h . v_hat). Branch N > 0 first (as the original code), then N <= 0. When
    neither is consistent the tension is set where N = 0 (friction vanishes) and the fallback
    flag is returned. The reciprocal of the first denominator depends only on positions and the
    vehicle velocity, so the CPU computes it while the aerodynamic force is still in flight.
    """
    inv_den1 = 1.0 / (c0 + cz * b * inv_mv)
    t1 = (acal - g * (dz - b)) * inv_den1
    if m_veh * g > t1 * cz:
        return t1, False
    t2 = (acal - g * (dz + b)) / (c0 - cz * b * inv_mv)
    if m_veh * g <= t2 * cz:
        return t2, False
    return m_veh * g / cz, True


@njit_inline
def accelerations(
    p: np.ndarray,
    kx: float,
    ky: float,
    kz: float,
    kvx: float,
    kvy: float,
    kvz: float,
    vx: float,
    vy: float,
    vvx: float,
    vvy: float,
    ux: float,
    uy: float,
    uz: float,
    cl: float,
    cd: float,
    cpsi: float,
    spsi: float,
) -> tuple[float, float, float, float, float, float, bool, bool, float]:
    """Accelerations of kite and vehicle, tension and friction state.

    Returns ``(akx, aky, akz, avx, avy, tension, held, fallback, sin_beta)`` in SI units.
    ``held`` is True when static friction keeps the vehicle at rest (its acceleration is 0),
    ``fallback`` when no tension branch was consistent (see :func:`_sliding_tension`).
    """
    inv_m = p[P_INV_M_KITE]
    m_veh = p[P_M_VEH]
    inv_mv = p[P_INV_M_VEH]
    r = p[P_R]
    inv_r = p[P_INV_R]
    mu = p[P_MU]
    g = p[P_G]
    rail = p[P_RAIL] != 0.0

    dx = kx - vx
    dy = ky - vy
    dz = kz
    erx = dx * inv_r
    ery = dy * inv_r
    erz = dz * inv_r

    fx, fy, fz, sinbeta = aero_force(
        p, erx, ery, erz, kvx - ux, kvy - uy, kvz - uz, cl, cd, cpsi, spsi
    )

    # Constraint d.d'' + |d'|^2 = 0 gives, for a sliding vehicle (b = mu d_h.v_hat),
    #   T (R/m + h2/(R M) +/- cz b/M) = A - g (dz -/+ b),  A = F.d/m + |d'|^2,
    # with h2 = |d_h|^2 (free) or d_x^2 (rail); for a held vehicle T = m (A - g dz)/R.
    ddx = kvx - vvx
    ddy = kvy - vvy
    acal = (fx * dx + fy * dy + fz * dz) * inv_m + ddx * ddx + ddy * ddy + kvz * kvz
    h2 = dx * dx if rail else dx * dx + dy * dy
    c0 = r * inv_m + h2 * inv_r * inv_mv
    cz = erz

    # Branch-free form (every quantity computed, the cases chosen by selects) so that the
    # batch kernel can vectorise it over environments; the scalar path runs the same code.
    # Friction direction: the velocity when moving; at rest the horizontal pull of the tension
    # the vehicle would feel if held, T_hold = m (A - g dz)/R (exact with a_v = 0).
    v2 = vvx * vvx if rail else vvx * vvx + vvy * vvy
    v_rest = p[P_V_REST]
    moving = v2 >= v_rest * v_rest
    t_hold = (acal - g * dz) * inv_r * p[P_M_KITE]
    n_hold = m_veh * g - t_hold * cz
    qx = vvx if moving else t_hold * erx
    qy = 0.0 if rail else (vvy if moving else t_hold * ery)
    q = np.sqrt(qx * qx + qy * qy)  # |v_v| when moving, |T_hold e_r,h| at rest
    inv_q = 1.0 / q
    hx = qx * inv_q
    hy = qy * inv_q
    b = mu * (dx * hx + dy * hy)
    t_slide, fb = _sliding_tension(acal, g, m_veh, inv_mv, dz, cz, c0, b)
    # At rest: static friction holds the vehicle while the pull is at most mu |N_hold|, and
    # also when sliding would not start along the pull.
    fr_slide = mu * abs(m_veh * g - t_slide * cz)
    starts = q > mu * abs(n_hold) and t_slide * (erx * hx + ery * hy) - fr_slide > 0.0
    held = not moving and not starts
    tension = t_hold if held else t_slide
    fallback = fb and not held

    if held:
        avx = 0.0
        avy = 0.0
    else:
        fr = mu * abs(m_veh * g - tension * cz)
        avx = (tension * erx - fr * hx) * inv_mv
        avy = 0.0 if rail else (tension * ery - fr * hy) * inv_mv

    akx = (fx - tension * erx) * inv_m
    aky = (fy - tension * ery) * inv_m
    akz = (fz - tension * erz) * inv_m - g
    return akx, aky, akz, avx, avy, tension, held, fallback, sinbeta
