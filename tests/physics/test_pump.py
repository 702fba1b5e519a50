"""The pumping ground station (kitetow.physics.pump) against conservation laws, the towing
kernel with the reel locked, the tether-length invariant and Loyd's crosswind limit."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from kitetow._rng import seed_states
from kitetow.config import Config, parse_config
from kitetow.physics import layout as L
from kitetow.physics import pack
from kitetow.physics import pump as P
from kitetow.wind import ConstantWind
from tests.conftest import rollout, state_at


def pump_config(pump: dict[str, Any] | None = None, **sections: dict[str, Any]) -> Config:
    """The default configuration with some keys replaced and a ``[pump]`` section."""
    data = Config().model_dump()
    for name, values in sections.items():
        data[name].update(values)
    data["pump"] = pump or {}
    return parse_config(data)


def pump_rollout(
    cfg: Config,
    s: np.ndarray,
    n_steps: int,
    *,
    vc: float,
    every: int = 1,
    wind: Any = None,
    i_alpha: int | None = None,
    psi: float = 0.0,
    scheme: str | None = None,
) -> np.ndarray:
    """Fixed controls and reel command ``vc`` [m/s]; the recorded states (rows)."""
    pa = P.pack_pump(cfg)
    wind = wind or ConstantWind((0.0, 0.0, 0.0))
    ia = int(s[P.Q_IALPHA]) if i_alpha is None else i_alpha
    step = P.get_pump_integrator(scheme or cfg.integrator.scheme)
    traj = np.zeros((n_steps // every + 1, P.N_PUMP_STATE))
    rng = seed_states(0, 1)[0]
    rows = P.pump_rollout(
        s, pa.pp, pa.cl[ia], pa.cd[ia], psi, vc, n_steps, every, step, wind.kernel, wind.data,
        rng, traj,
    )  # fmt: skip
    return traj[:rows]


def pump_state(length: float, theta0: float, phi0: float = 0.0, i_alpha: int = 7) -> np.ndarray:
    s = np.zeros(P.N_PUMP_STATE)
    P.pump_reset(s, length, theta0, phi0, i_alpha, 5, 0.0)
    return s


@pytest.mark.parametrize(("scheme", "tol"), [("semi_implicit_euler", 3e-3), ("rk4", 1e-8)])
def test_energy_balance_with_the_reel_moving(scheme: str, tol: float) -> None:
    """No air: a kite swinging below the ground station while the winch reels out (with its
    first-order lag) keeps kinetic + potential energy + reel work constant, to the scheme's
    accuracy at 1 ms (Euler first order, RK4 to rounding)."""
    cfg = pump_config(atmosphere={"air_density": 0.0}, episode={"crash_height": -1e9})
    s = pump_state(50.0, math.pi - math.radians(30.0), math.radians(20.0))
    traj = pump_rollout(cfg, s, 15_000, vc=1.0, every=50, scheme=scheme)
    m, g = cfg.kite.mass, cfg.atmosphere.gravity
    kv = traj[:, P.Q_KVX : P.Q_KVZ + 1]
    energy = 0.5 * m * (kv**2).sum(1) + m * g * traj[:, P.Q_KZ] + traj[:, P.Q_WORK]
    scale = m * g * 50.0
    assert np.max(np.abs(energy - energy[0])) / scale < tol
    # not trivial: the tether lengthened by ~15 m and the winch took work against the swing
    assert traj[-1, P.Q_L] - 50.0 > 14.0
    assert traj[-1, P.Q_WORK] > 0.2 * scale


def test_locked_reel_is_the_towing_kite_with_a_held_vehicle() -> None:
    """Reel locked (v_r = 0, L = 50 m): the pumping kernel flies the towing kernel's kite over a
    held vehicle at the origin (friction 100 holds it), bit for bit, in a 12 m/s wind."""
    cfg = pump_config(vehicle={"friction_coefficient": 100.0}, episode={"crash_height": -1e9})
    wind = ConstantWind((12.0, 0.0, 0.0))
    psi = math.radians(6.0)
    n = 3000
    s_tow = state_at(pack(cfg), theta0=math.pi / 3, i_alpha=7, i_psi=7)
    tow = rollout(cfg, s_tow, n, every=10, wind=wind, psi=psi)
    pump = pump_rollout(cfg, pump_state(50.0, math.pi / 3), n, vc=0.0, every=10, wind=wind, psi=psi)
    assert np.all(tow[1:, L.S_HELD] == 1.0)
    pos = tow[:, L.S_KX : L.S_KVZ + 1]
    np.testing.assert_array_equal(pump[:, P.Q_KX : P.Q_KVZ + 1], pos)
    np.testing.assert_array_equal(pump[1:, P.Q_TENSION], tow[1:, L.S_TENSION])
    assert np.all(pump[:, P.Q_L] == 50.0)
    assert np.all(pump[:, P.Q_WORK] == 0.0)
    assert np.ptp(pos[:, 1]) > 5.0  # the bank angle moved the kite out of the x-z plane


def test_tether_length_and_reel_limits_along_random_decisions() -> None:
    """Random steering and reel actions in a 12 m/s wind for 60 s: after every decision
    |x_k| = L(t) (to 1e-8: the projection's Newton step, at kite speeds up to ~300 m/s here)
    and the radial kite speed is v_r, L stays in [L_min, L_max] and |v_r| <= v_r_max; the reel
    work is the sum of the decisions' energies."""
    cfg = pump_config(episode={"crash_height": -1e9})
    pa = P.pack_pump(cfg, duration=60.0)
    wind = ConstantWind((12.0, 0.0, 0.0))
    rng = seed_states(3, 1)[0]
    draw = np.random.default_rng(3)
    s = pump_state(50.0, math.pi / 3)
    out = np.zeros(P.N_PUMP_OUT)
    energy = 0.0
    lengths = []
    for k in range(240):
        # 10 s of each reel command (out, in, hold): both length limits are reached
        reel = (P.REEL_OUT, P.REEL_IN, P.REEL_HOLD)[(k // 40) % 3]
        a = 9 * reel + int(draw.integers(9))
        status = P.pump_decision(
            s, pa.pp, pa.cl, pa.cd, pa.psi, a, P.pump_euler, wind.kernel, wind.data, rng, out
        )
        assert status in (L.RUNNING, L.TIME_LIMIT)
        energy += out[P.PO_ENERGY]
        x = s[P.Q_KX : P.Q_KZ + 1]
        v = s[P.Q_KVX : P.Q_KVZ + 1]
        length = s[P.Q_L]
        assert abs(np.linalg.norm(x) / length - 1.0) < 1e-8
        assert abs(x @ v / length - s[P.Q_VR]) < 1e-9 * max(1.0, np.linalg.norm(v))
        assert cfg.pump is not None
        assert cfg.pump.min_length <= length <= cfg.pump.max_length
        assert abs(s[P.Q_VR]) <= cfg.pump.max_reel_speed
        lengths.append(length)
    assert min(lengths) == cfg.pump.min_length
    assert max(lengths) == cfg.pump.max_length
    assert energy == pytest.approx(s[P.Q_WORK], rel=1e-12)


def test_crosswind_reel_out_power_against_loyd() -> None:
    """Loyd's crosswind kite: no gravity, a light kite (0.1 kg, 0.1 ms steps) sweeping across
    the wind in the plane of the tether and the wind (psi = 0) while reeling out at f v_w.
    Along the sweep the tension is the massless quasi-steady one,
    T_qs = 1/2 rho A C_R (1 + E^2) (v_w cos phi - v_r)^2 (E = C_L/C_D, C_R = |(C_L, C_D)|),
    within the kite's inertia (1.5 %); at phi = 0 the power peaks at f = 1/3 and is Loyd's
    P = 2/27 rho A v_w^3 C_L E^2 times C_R (1 + E^2) / (C_L E^2) (docs/physics.md)."""
    cfg = pump_config(
        {"max_reel_speed": 10.0, "reel_out_speed": 6.0},
        atmosphere={"gravity": 0.0},
        episode={"crash_height": -1e9},
        kite={"mass": 0.1},
        integrator={"dt": 1e-4},
    )
    pa = P.pack_pump(cfg)
    ia = 2  # alpha = 10 deg, the best glide ratio of the table
    cl, cd = pa.cl[ia], pa.cd[ia]
    e, cr = cl / cd, math.hypot(cl, cd)
    rho_a = cfg.atmosphere.air_density * cfg.kite.area
    vw, phi0, l0 = 12.0, -0.4, 50.0
    wind = ConstantWind((vw, 0.0, 0.0))
    p_zero = {}
    for f in (0.2, 1.0 / 3.0, 0.5):
        vr = f * vw
        # the quasi-steady state at azimuth phi0: apparent wind at angle atan(E) to the tether
        er = np.array([math.cos(phi0), math.sin(phi0), 0.0])
        ephi = np.array([-math.sin(phi0), math.cos(phi0), 0.0])
        v_t = e * (vw * math.cos(phi0) - vr) - vw * math.sin(phi0)
        s = np.zeros(P.N_PUMP_STATE)
        s[P.Q_KX : P.Q_KZ + 1] = l0 * er
        s[P.Q_KVX : P.Q_KVZ + 1] = vr * er + v_t * ephi
        s[P.Q_L], s[P.Q_VR] = l0, vr
        traj = pump_rollout(cfg, s, 6000, vc=vr, wind=wind, i_alpha=ia)
        phi = np.arctan2(traj[:-1, P.Q_KY], traj[:-1, P.Q_KX])
        tension = traj[1:, P.Q_TENSION]  # of the step starting at phi
        t_qs = 0.5 * rho_a * cr * (1.0 + e * e) * (vw * np.cos(phi) - vr) ** 2
        assert np.all(traj[:, P.Q_KZ] == 0.0)
        assert phi[-1] > 0.15  # the kite crossed the wind's direction
        assert np.max(np.abs(tension / t_qs - 1.0)) < 0.015
        i0 = int(np.argmin(np.abs(phi)))
        p_zero[f] = tension[i0] * traj[i0 + 1, P.Q_VR]
        p_qs = 0.5 * rho_a * cr * (1.0 + e * e) * vw**3 * f * (1.0 - f) ** 2
        assert p_zero[f] == pytest.approx(p_qs, rel=5e-3)
    assert p_zero[1.0 / 3.0] > max(p_zero[0.2], p_zero[0.5])
    loyd = 2.0 / 27.0 * rho_a * vw**3 * cl * e * e
    assert p_zero[1.0 / 3.0] / loyd == pytest.approx(cr * (1 + e * e) / (cl * e * e), rel=5e-3)


def test_pump_section_is_optional_and_validated() -> None:
    """A configuration without ``[pump]`` dumps as before; bad values name the key."""
    assert "pump" not in Config().model_dump()
    pa = P.pack_pump(Config())
    assert pa.pp.l_min == 30.0
    assert pa.pp.l_max == 80.0
    assert pa.pp.inv_tau == 5.0
    with pytest.raises(ValueError, match=r"pump.time_constant = 0.0001"):
        pump_config({"time_constant": 1e-4})
    with pytest.raises(ValueError, match=r"initial_length = 90.0 m"):
        pump_config({"initial_length": 90.0})
    with pytest.raises(ValueError, match=r"pump.winch = 1: unknown key"):
        pump_config({"winch": 1})
