"""Invariants under arbitrary controls and winds: tether length, tangency, determinism, status."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kitetow._rng import integer, seed_states
from kitetow.physics import layout as L
from kitetow.physics import pack, run_decision
from kitetow.physics.integrators import get_integrator
from kitetow.wind import ConstantWind, LogNoiseWind
from tests.conftest import config_with, rollout, state_at


def _random_flight(seed: int, scheme: str, n_decisions: int) -> tuple[np.ndarray, list[int]]:
    """Random actions in a noisy wind; returns the states after every physics step of the
    first decisions (via rollout) plus statuses of run_decision."""
    cfg = config_with(integrator={"scheme": scheme}, episode={"crash_height": -1e9})
    pa = pack(cfg)
    wind = LogNoiseWind(v_ref=2.4, z0=0.1, sigma=(1.5, 0.5, 0.5))
    rng = seed_states(seed, 1)[0]
    s = state_at(pa, x0=3.0, y0=-2.0)
    out = np.zeros(L.N_OUT)
    step = get_integrator(scheme)
    rows = []
    statuses = []
    for _ in range(n_decisions):
        a = integer(rng, 9)
        statuses.append(
            run_decision(s, pa.p, pa.cl, pa.cd, pa.psi, a, step, wind.kernel, wind.data, rng, out)
        )
        rows.append(s.copy())
    return np.array(rows), statuses


def _length_and_radial_speed(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.stack(
        [
            states[:, L.S_KX] - states[:, L.S_VX],
            states[:, L.S_KY] - states[:, L.S_VY],
            states[:, L.S_KZ],
        ],
        1,
    )
    dv = np.stack(
        [
            states[:, L.S_KVX] - states[:, L.S_VVX],
            states[:, L.S_KVY] - states[:, L.S_VVY],
            states[:, L.S_KVZ],
        ],
        1,
    )
    length = np.linalg.norm(d, axis=1)
    return length, np.einsum("ij,ij->i", d, dv) / length


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    theta0=st.floats(0.2, 1.3),
    phi0=st.floats(-1.0, 1.0),
    psi=st.floats(-0.26, 0.26),
    ia=st.integers(0, 7),
)
def test_tether_length_every_step(
    seed: int, theta0: float, phi0: float, psi: float, ia: int
) -> None:
    """|x_k - x_v| = R to 1e-9 relative after every physics step, and the relative velocity is
    tangent to the sphere."""
    cfg = config_with(episode={"crash_height": -1e9})
    pa = pack(cfg)
    s = state_at(pa, theta0=theta0, phi0=phi0, i_alpha=ia)
    wind = LogNoiseWind(v_ref=3.0, z0=0.1, sigma=(2.0, 1.0, 1.0))
    traj = rollout(cfg, s, 3000, every=1, wind=wind, psi=psi, seed=seed)
    length, radial = _length_and_radial_speed(traj)
    assert np.max(np.abs(length / cfg.tether.length - 1)) < 1e-9
    speed = np.linalg.norm(traj[:, L.S_KVX : L.S_KVZ + 1], axis=1) + 1.0
    assert np.max(np.abs(radial) / speed) < 1e-9


def test_tether_length_under_random_actions_both_schemes() -> None:
    for scheme in ("semi_implicit_euler", "rk4"):
        states, _ = _random_flight(7, scheme, 400)
        length, _ = _length_and_radial_speed(states)
        assert np.max(np.abs(length / 50.0 - 1)) < 1e-9, scheme


def test_same_seed_is_bit_identical_and_other_seed_differs() -> None:
    a, sa = _random_flight(123, "semi_implicit_euler", 200)
    b, sb = _random_flight(123, "semi_implicit_euler", 200)
    c, _ = _random_flight(124, "semi_implicit_euler", 200)
    assert np.array_equal(a, b)
    assert sa == sb
    assert not np.array_equal(a, c)


def test_nan_wind_is_rejected_at_the_boundary() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        ConstantWind((float("nan"), 0.0, 0.0))


def test_nonfinite_state_gives_a_status_not_a_crash_or_silent_nan() -> None:
    cfg = config_with()
    pa = pack(cfg)
    wind = ConstantWind((12.0, 0.0, 0.0))
    s = state_at(pa)
    s[L.S_KVX] = np.nan  # a blow-up below the boundary
    out = np.zeros(L.N_OUT)
    rng = seed_states(0, 1)[0]
    step = get_integrator("semi_implicit_euler")
    status = run_decision(s, pa.p, pa.cl, pa.cd, pa.psi, 4, step, wind.kernel, wind.data, rng, out)
    assert status == L.NONFINITE


def test_full_episode_has_the_papers_decision_count() -> None:
    """350 s at 0.25 s: 1401 decisions, the last of one physics step (spec 3.4)."""
    cfg = config_with(vehicle={"friction_coefficient": 0.4})
    pa = pack(cfg)
    wind = ConstantWind()
    s = state_at(pa, i_alpha=7, i_psi=5)
    out = np.zeros(L.N_OUT)
    rng = seed_states(0, 1)[0]
    step = get_integrator("semi_implicit_euler")
    n = 0
    while True:
        status = run_decision(
            s, pa.p, pa.cl, pa.cd, pa.psi, 4, step, wind.kernel, wind.data, rng, out
        )
        n += 1
        if status != L.RUNNING:
            break
    assert status == L.TIME_LIMIT
    assert n == cfg.episode.n_decisions(cfg.control.decision_interval) == 1401
    assert out[L.O_N_STEPS] == 1
    assert s[L.S_STEP] == 350_001
