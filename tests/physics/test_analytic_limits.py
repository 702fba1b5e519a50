"""The constrained dynamics against analytic limits: pendulum period, free fall, conservation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kitetow.physics import layout as L
from kitetow.physics import pack
from tests.conftest import config_with, rollout, state_at

# No air (rho = 0), no crash: the mechanics of the constraint alone.
NO_AIR = {"air_density": 0.0}
NO_CRASH = {"crash_height": -1e9}


def _zero_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    idx = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    # linear interpolation of each crossing time
    return t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])


@pytest.mark.parametrize("scheme", ["semi_implicit_euler", "rk4"])
def test_hanging_pendulum_period(scheme: str) -> None:
    """Kite hanging below a held vehicle (errata): small oscillations have T = 2 pi sqrt(R/g)."""
    cfg = config_with(atmosphere=NO_AIR, episode=NO_CRASH, vehicle={"friction_coefficient": 100.0})
    pa = pack(cfg)
    amp = math.radians(2.0)
    s = state_at(pa, theta0=math.pi - amp)
    traj = rollout(cfg, s, 60_000, every=5, scheme=scheme)
    assert np.all(traj[:, L.S_HELD][1:] == 1.0), "the vehicle must stay held"
    t = traj[:, L.S_T]
    crossings = _zero_crossings(t, traj[:, L.S_KX] - traj[:, L.S_VX])
    period = 2.0 * np.mean(np.diff(crossings))
    r, g = cfg.tether.length, cfg.atmosphere.gravity
    small = 2 * math.pi * math.sqrt(r / g)
    finite = small * (1 + amp**2 / 16)  # first finite-amplitude correction
    assert abs(period / small - 1) < 0.01  # the criterion
    assert abs(period / finite - 1) < 1e-3


def test_kite_above_held_vehicle_is_an_equilibrium_of_the_rigid_constraint() -> None:
    """Kite straight above a held vehicle, no air: an (unstable) equilibrium in which the
    constraint carries the kite's weight in compression, T = -m g (the model's tether is a rigid
    rod, docs/physics.md; a real tether would go slack)."""
    cfg = config_with(atmosphere=NO_AIR, episode=NO_CRASH, vehicle={"friction_coefficient": 100.0})
    pa = pack(cfg)
    s = state_at(pa, theta0=0.0)
    traj = rollout(cfg, s, 1000, every=100)
    assert np.allclose(traj[1:, L.S_TENSION], -cfg.kite.mass * cfg.atmosphere.gravity, rtol=1e-12)
    assert np.allclose(traj[:, L.S_KZ], cfg.tether.length, rtol=1e-12)


@pytest.mark.parametrize(("scheme", "energy_tol"), [("semi_implicit_euler", 2e-3), ("rk4", 1e-7)])
def test_energy_and_momentum_conservation(scheme: str, energy_tol: float) -> None:
    """No wind, no friction, no air: a pendulum on a free cart conserves energy and horizontal
    momentum for 60 s (momentum exactly, energy within the scheme's error at 1 ms)."""
    cfg = config_with(
        atmosphere=NO_AIR,
        episode=NO_CRASH,
        vehicle={"friction_coefficient": 0.0, "stop_on_reversal": False},
    )
    pa = pack(cfg)
    s = state_at(pa, theta0=math.pi - math.radians(30.0), phi0=math.radians(20.0))
    traj = rollout(cfg, s, 60_000, every=50, scheme=scheme)
    m, big_m, g = cfg.kite.mass, cfg.vehicle.mass, cfg.atmosphere.gravity
    kv = traj[:, L.S_KVX : L.S_KVZ + 1]
    vv = traj[:, L.S_VVX : L.S_VVY + 1]
    energy = 0.5 * m * (kv**2).sum(1) + 0.5 * big_m * (vv**2).sum(1) + m * g * traj[:, L.S_KZ]
    scale = m * g * cfg.tether.length  # the energy scale of the swing
    assert np.max(np.abs(energy - energy[0])) / scale < energy_tol
    momentum = m * kv[:, :2] + big_m * vv
    assert np.max(np.abs(momentum - momentum[0])) < 1e-9
    # the vehicle really moved (the test is not trivial)
    assert np.ptp(traj[:, L.S_VX]) > 1.0
