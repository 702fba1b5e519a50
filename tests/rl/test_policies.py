"""Greedy / random / fixed rollouts."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import small_config
from kitetow.rl.policies import TRAJ_COLUMNS, rollout


def test_fixed_policy_is_reproducible_and_matches_duration() -> None:
    cfg = small_config()
    a = rollout(cfg, "fixed", fixed_action=4, n_episodes=3, duration=20.0, seed=1,
                alpha0_deg=20.0, psi0_deg=0.0, record=True)  # fmt: skip
    b = rollout(cfg, "fixed", fixed_action=4, n_episodes=3, duration=20.0, seed=1,
                alpha0_deg=20.0, psi0_deg=0.0)  # fmt: skip
    np.testing.assert_array_equal(a["return"], b["return"])
    # constant wind and fixed controls: the dynamics do not depend on (x0, y0)
    np.testing.assert_allclose(a["distance"], a["distance"][0], rtol=1e-9)
    traj = a["trajectory"]
    assert traj.shape[0] == a["length"][0]
    assert np.all(traj[:, 7] == 4)
    # alpha = 20 deg, psi = 0 flies the 20 s without crashing: the return is the sum of rewards
    assert a["crashed"][0] == 0
    np.testing.assert_allclose(traj[:, 8].sum(), a["return"][0], rtol=1e-12)
    assert a["length"][0] == 81
    assert a["duration"][0] == pytest.approx(20.001)


def test_greedy_follows_the_table() -> None:
    cfg = small_config()
    q = np.zeros((792, 9))
    q[:, 4] = 1.0  # greedy = keep the controls
    g = rollout(
        cfg, "greedy", q, n_episodes=2, duration=15.0, seed=3, alpha0_deg=20.0, psi0_deg=0.0
    )
    f = rollout(
        cfg,
        "fixed",
        fixed_action=4,
        n_episodes=2,
        duration=15.0,
        seed=3,
        alpha0_deg=20.0,
        psi0_deg=0.0,
    )
    np.testing.assert_array_equal(g["return"], f["return"])


def test_random_policy_and_errors() -> None:
    cfg = small_config()
    r = rollout(cfg, "random", n_episodes=4, duration=10.0, seed=0)
    assert r["length"].shape == (4,)
    assert np.all(r["length"] >= 1)
    with pytest.raises(ValueError, match="valid: greedy, random, fixed"):
        rollout(cfg, "best")
    with pytest.raises(ValueError, match="needs a Q table"):
        rollout(cfg, "greedy")
    with pytest.raises(ValueError, match="fixed_action = 9"):
        rollout(cfg, "fixed", fixed_action=9)


def test_recorded_trajectory_follows_the_actions() -> None:
    cfg = small_config()
    r = rollout(cfg, "random", n_episodes=2, duration=10.0, seed=4, record=True)
    traj = r["trajectory"]
    n = int(r["length"][0])
    assert traj.shape == (n, len(TRAJ_COLUMNS))
    ia, ip, a = (traj[:, j].astype(int) for j in (4, 5, 7))
    # the indices after decision k are those after k - 1 moved by action k (clamped)
    np.testing.assert_array_equal(ia[1:], np.clip(ia[:-1] + a[1:] // 3 - 1, 0, 7))
    np.testing.assert_array_equal(ip[1:], np.clip(ip[:-1] + a[1:] % 3 - 1, 0, 10))
    assert np.all(np.diff(traj[:, 0]) > 0)
    penalty = float(r["return"][0]) - float(traj[:, 8].sum())
    assert penalty == pytest.approx(-1000.0 if r["crashed"][0] else 0.0, abs=1e-9)
