"""Every registered integrator converges at its formal order (Dedalus-style: parametrised over
the registry, so a new scheme is tested automatically)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kitetow.physics import ORDER, pack
from kitetow.physics import layout as L
from kitetow.physics.integrators import INTEGRATORS
from kitetow.wind import ConstantWind
from tests.conftest import config_with, rollout, state_at

T_END = 2.0  # s of flight from rest: a strong transient, no friction events
WIND = ConstantWind((12.0, 0.0, 0.0))


def _final_position(scheme: str, dt: float) -> np.ndarray:
    # A heavy vehicle held by friction: smooth dynamics (no stick-slip events).
    cfg = config_with(
        integrator={"dt": dt},
        vehicle={"friction_coefficient": 10.0, "mass": 1e4},
        control={"decision_interval": 0.4},
    )
    pa = pack(cfg)
    s = state_at(pa, theta0=math.pi / 3, phi0=0.3, i_alpha=4)
    n = round(T_END / dt)
    traj = rollout(cfg, s, n, every=n, wind=WIND, psi=math.radians(6.0), scheme=scheme)
    assert traj[-1, L.S_HELD] == 1.0
    return traj[-1, [L.S_KX, L.S_KY, L.S_KZ]]


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return _final_position("rk4", 1.25e-4)


@pytest.mark.parametrize("scheme", sorted(INTEGRATORS))
def test_observed_order(scheme: str, reference: np.ndarray) -> None:
    dts = [2e-3, 1e-3, 5e-4] if ORDER[scheme] == 1 else [8e-3, 4e-3, 2e-3]
    errors = [float(np.linalg.norm(_final_position(scheme, dt) - reference)) for dt in dts]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - ORDER[scheme]) < 0.35), (scheme, errors, orders)
