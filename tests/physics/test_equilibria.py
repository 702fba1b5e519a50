"""Steady states and friction against independent solutions (scipy), and pinned force values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from kitetow.physics import accelerations, aero_force, pack
from kitetow.physics import layout as L
from kitetow.wind import ConstantWind
from tests.conftest import config_with, reference_aero_force, rollout, state_at

WIND = 12.0


def _kite_force_balance(cfg, theta: float, v_vehicle: float, ia: int) -> tuple[float, float]:
    """(tangential residual, radial load) of aero + gravity on a kite at rest relative to a
    vehicle moving at v_vehicle along x, tether at polar angle theta in the x-z plane."""
    rho, area, m, g = (
        cfg.atmosphere.air_density,
        cfg.kite.area,
        cfg.kite.mass,
        cfg.atmosphere.gravity,
    )
    e_r = np.array([math.sin(theta), 0.0, math.cos(theta)])
    e_th = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    v_rel = np.array([v_vehicle - WIND, 0.0, 0.0])
    f = reference_aero_force(rho, area, cfg.aero.cl[ia], cfg.aero.cd[ia], 0.0, e_r, v_rel)
    f = f + np.array([0.0, 0.0, -m * g])
    return float(f @ e_th), float(f @ e_r)


def test_aero_force_matches_paper_formula_on_random_inputs() -> None:
    cfg = config_with()
    pa = pack(cfg)
    rng = np.random.default_rng(1)
    for _ in range(200):
        e_r = rng.normal(size=3)
        e_r /= np.linalg.norm(e_r)
        v_rel = rng.normal(scale=10.0, size=3)
        cl, cd, psi = rng.uniform(0.3, 1.2), rng.uniform(0.01, 0.3), rng.uniform(-0.3, 0.3)
        ref = reference_aero_force(
            cfg.atmosphere.air_density, cfg.kite.area, cl, cd, psi, e_r, v_rel
        )
        got = aero_force(pa.p, *e_r, *v_rel, cl, cd, math.cos(psi), math.sin(psi))
        np.testing.assert_allclose(got[:3], ref, rtol=1e-12, atol=1e-12)
        assert got[3] == pytest.approx(v_rel[2] / np.linalg.norm(v_rel))


def test_pinned_force_values() -> None:
    """Kite at rest downwind (phi = 0, theta = 60 deg), 12 m/s, alpha = 20 deg, psi = 0.

    By hand: q = 1/2 rho A |v|^2 = 0.5 * 1.225 * 5 * 144 = 441 N; lift = 1.05 q = 463.05 N
    vertical (e_n = +z at psi = 0); drag = 0.21 q = 92.61 N along +x (spec 1.3 check).
    """
    cfg = config_with()
    pa = pack(cfg)
    th = math.pi / 3
    f = aero_force(pa.p, math.sin(th), 0.0, math.cos(th), -12.0, 0.0, 0.0, 1.05, 0.21, 1.0, 0.0)
    np.testing.assert_allclose(f[:3], [92.61, 0.0, 463.05], rtol=1e-12, atol=1e-12)
    # psi > 0 tilts the lift towards -y (spec 1.3)
    f = aero_force(
        pa.p,
        math.sin(th),
        0.0,
        math.cos(th),
        -12.0,
        0.0,
        0.0,
        1.05,
        0.21,
        math.cos(0.1),
        math.sin(0.1),
    )
    assert f[1] < 0


def test_static_friction_threshold() -> None:
    """A pull just below mu |N| leaves the vehicle at rest; just above, it slides along it."""
    base = config_with(vehicle={"friction_coefficient": 0.4})
    pa = pack(base)
    th = math.radians(60.0)
    r = base.tether.length
    kite = (r * math.sin(th), 0.0, r * math.cos(th))
    args = (*kite, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, WIND, 0.0, 0.0, 1.05, 0.21, 1.0, 0.0)
    # held tension from the independent force balance: radial load of aero + gravity
    _, radial = _kite_force_balance(base, th, 0.0, 7)
    t_hold = radial  # kite at rest: T = (F + m g) . e_r
    n = base.vehicle.mass * base.atmosphere.gravity - t_hold * math.cos(th)
    mu_star = t_hold * math.sin(th) / abs(n)
    for factor, held in ((1 + 1e-6, True), (1 - 1e-6, False)):
        cfg = config_with(vehicle={"friction_coefficient": mu_star * factor})
        pa = pack(cfg)
        akx, _aky, akz, avx, avy, tension, is_held, fallback, _ = accelerations(pa.p, *args)
        assert is_held is held
        assert not fallback
        if held:
            assert avx == 0.0
            assert avy == 0.0
            assert tension == pytest.approx(t_hold, rel=1e-12)
            # the kite is in equilibrium radially; only the tangential aero force accelerates it
            assert akx * math.sin(th) + akz * math.cos(th) == pytest.approx(0.0, abs=1e-9)
        else:
            assert avx > 0.0
            assert avy == 0.0
    # one integration step: at rest stays at rest, above the threshold it starts moving
    for factor, moves in ((1 + 1e-6, False), (1 - 1e-6, True)):
        cfg = config_with(vehicle={"friction_coefficient": mu_star * factor})
        s = state_at(pack(cfg), theta0=th)
        traj = rollout(cfg, s, 1, wind=ConstantWind((WIND, 0.0, 0.0)))
        assert bool(traj[-1, L.S_VVX] > 0.0) == moves


def test_steady_flight_held_vehicle_matches_force_balance() -> None:
    """Uniform 12 m/s, alpha = 20 deg, psi = 0, vehicle held: the kite settles where the
    tangential force vanishes (solved independently with brentq)."""
    cfg = config_with(vehicle={"friction_coefficient": 50.0})
    theta_eq = brentq(lambda th: _kite_force_balance(cfg, th, 0.0, 7)[0], 0.01, 1.5)
    s = state_at(pack(cfg), theta0=math.pi / 3)
    traj = rollout(cfg, s, 120_000, every=1000, wind=ConstantWind((WIND, 0.0, 0.0)))
    final = traj[-1]
    assert final[L.S_HELD] == 1.0
    theta = math.atan2(math.hypot(final[L.S_KX] - final[L.S_VX], final[L.S_KY]), final[L.S_KZ])
    assert theta == pytest.approx(theta_eq, abs=1e-6)
    assert np.linalg.norm(final[L.S_KVX : L.S_KVZ + 1]) < 1e-6
    _, radial = _kite_force_balance(cfg, theta_eq, 0.0, 7)
    assert final[L.S_TENSION] == pytest.approx(radial, rel=1e-6)


def test_steady_towing_matches_force_balance_with_friction() -> None:
    """Free vehicle: the steady state is a constant towing speed V where the kite is balanced in
    the co-moving frame and the tether pull equals kinetic friction (fsolve on (theta, V))."""
    cfg = config_with()
    m_veh, g, mu = cfg.vehicle.mass, cfg.atmosphere.gravity, cfg.vehicle.friction_coefficient

    def residual(x: np.ndarray) -> list[float]:
        th, v = x
        tang, t = _kite_force_balance(cfg, th, v, 7)
        return [tang, t * math.sin(th) - mu * abs(m_veh * g - t * math.cos(th))]

    theta_eq, v_eq = fsolve(residual, [0.2, 3.0], xtol=1e-13)
    assert max(abs(r) for r in residual(np.array([theta_eq, v_eq]))) < 1e-8
    s = state_at(pack(cfg), theta0=math.pi / 3)
    traj = rollout(cfg, s, 150_000, every=1000, wind=ConstantWind((WIND, 0.0, 0.0)))
    final = traj[-1]
    theta = math.atan2(final[L.S_KX] - final[L.S_VX], final[L.S_KZ])
    assert final[L.S_VVX] == pytest.approx(v_eq, rel=1e-6)
    assert theta == pytest.approx(theta_eq, abs=1e-6)
