"""SARSA kernels: one update by hand, variants, traces, and convergence on a tiny MDP."""

from __future__ import annotations

import numpy as np
import pytest

from kitetow.config.rl import ALGORITHM_NAMES
from kitetow.rl.sarsa import (
    ALGO_EXPECTED_SARSA,
    ALGO_Q_LEARNING,
    ALGO_SARSA,
    ALGO_SARSA_LAMBDA,
    ALGORITHMS,
    LEARNERS,
    TabularAgent,
    algorithm_code,
    init_q,
    learner,
    trace_capacity,
)
from kitetow.rl.schedules import make_params

GREEDY = {"eps0": 0.0, "t_b": 1e18}


def eta(n: float) -> float:
    return 0.1 / (1.0 + (n / 1e4) ** 0.6)


def test_registry() -> None:
    assert tuple(ALGORITHMS) == ALGORITHM_NAMES
    with pytest.raises(ValueError, match="valid: sarsa, expected_sarsa, sarsa_lambda, q_learning"):
        algorithm_code("ql")
    for name, entry in LEARNERS.items():
        assert learner(name) is entry
        assert ALGORITHMS[name] == entry.code
    assert LEARNERS["sarsa_lambda"].traces
    assert not LEARNERS["sarsa"].traces
    assert not LEARNERS["q_learning"].on_policy
    assert LEARNERS["expected_sarsa"].on_policy


def test_init_q_is_seeded_and_noisy() -> None:
    a = init_q(792, 9, 3000.0, 0.01, 5)
    b = init_q(792, 9, 3000.0, 0.01, 5)
    np.testing.assert_array_equal(a, b)
    assert a.mean() == pytest.approx(3000.0, abs=2.0)
    assert a.std() == pytest.approx(30.0, rel=0.05)
    assert not np.array_equal(a, init_q(792, 9, 3000.0, 0.01, 6))


def test_one_sarsa_update_by_hand() -> None:
    ag = TabularAgent(4, 3, make_params(**GREEDY))
    ag.q[:] = [[1.0, 2.0, 0.5], [3.0, 7.0, 7.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    a0 = ag.act(0)
    assert a0 == 1  # greedy
    np.testing.assert_array_equal(ag.q[0], [1.0, 2.0, 0.5])  # no update on the first step
    assert ag.visits[0, 1] == 1
    a1 = ag.act(1, r_prev=5.0)
    assert a1 == 1  # tie between 1 and 2 goes to the lowest index
    # Q(0,1) += eta(n=1) [5 + 1 * Q(1,1) - Q(0,1)]
    assert ag.q[0, 1] == pytest.approx(2.0 + eta(1) * (5.0 + 7.0 - 2.0), rel=1e-14)
    # terminal: Q(1,1) += eta(n_before=0) [R + R_term - Q(1,1)]
    e = ag.end(2.0, -1000.0)
    assert e == pytest.approx(0.1)
    assert ag.q[1, 1] == pytest.approx(7.0 + 0.1 * (2.0 - 1000.0 - 7.0), rel=1e-14)
    assert ag.visits.sum() == 2


def test_visit_count_includes_the_current_selection() -> None:
    # the same pair twice in a row: its count is 2 when it is updated (spec: increment at selection)
    ag = TabularAgent(1, 2, make_params(**GREEDY))
    ag.q[:] = [[5.0, 1.0]]
    ag.act(0)
    ag.act(0, r_prev=1.0)
    assert ag.q[0, 0] == pytest.approx(5.0 + eta(2) * (1.0 + 5.0 - 5.0), rel=1e-14)


def test_discount() -> None:
    ag = TabularAgent(2, 1, make_params(gamma=0.5, **GREEDY))
    ag.q[:] = [[1.0], [4.0]]
    ag.act(0)
    ag.act(1, r_prev=1.0)
    assert ag.q[0, 0] == pytest.approx(1.0 + eta(1) * (1.0 + 0.5 * 4.0 - 1.0))
    ag.end(1.0, -10.0)
    assert ag.q[1, 0] == pytest.approx(4.0 + 0.1 * (1.0 + 0.5 * (-10.0) - 4.0))


def test_expected_sarsa_update_by_hand() -> None:
    eps = 0.3
    ag = TabularAgent(2, 3, make_params(eps0=eps, t_b=1e18, algorithm=ALGO_EXPECTED_SARSA), seed=1)
    ag.q[:] = [[0.0, 0.0, 0.0], [1.0, 4.0, 4.0]]
    ag.act(0)
    a = ag.act(1, r_prev=2.0)
    s0a0 = np.argwhere(ag.visits[0] == 1)[0, 0]
    expected = (1 - eps) * 4.0 + eps * (1.0 + 4.0 + 4.0) / 3
    assert ag.q[0, s0a0] == pytest.approx(eta(1) * (2.0 + expected), rel=1e-13)
    assert ag.visits[1, a] == 1


def test_q_learning_bootstraps_on_the_greedy_value() -> None:
    # eps = 1: the behaviour is uniform, but the target is max_a Q(S_1, a) whatever was chosen
    ag = TabularAgent(2, 3, make_params(eps0=1.0, t_b=1e18, algorithm=ALGO_Q_LEARNING), seed=4)
    ag.q[:] = [[0.0, 0.0, 0.0], [1.0, 7.0, 4.0]]
    a0 = ag.act(0)
    ag.act(1, r_prev=2.0)
    assert ag.q[0, a0] == pytest.approx(eta(1) * (2.0 + 7.0), rel=1e-13)
    # with SARSA the same draws bootstrap on the chosen action instead
    sa = TabularAgent(2, 3, make_params(eps0=1.0, t_b=1e18, algorithm=ALGO_SARSA), seed=4)
    sa.q[:] = [[0.0, 0.0, 0.0], [1.0, 7.0, 4.0]]
    assert sa.act(0) == a0
    a1 = sa.act(1, r_prev=2.0)
    assert sa.q[0, a0] == pytest.approx(eta(1) * (2.0 + [1.0, 7.0, 4.0][a1]), rel=1e-13)


def test_sarsa_lambda_traces_by_hand() -> None:
    lam = 0.5
    ag = TabularAgent(
        3, 1, make_params(lam=lam, cutoff=1e-3, algorithm=ALGO_SARSA_LAMBDA, **GREEDY)
    )
    ag.q[:] = [[0.0], [0.0], [10.0]]
    ag.act(0)
    ag.act(1, r_prev=1.0)  # delta1 = 1 + 0 - 0 = 1 on e(0) = 1
    q0_1 = eta(1) * 1.0
    assert ag.q[0, 0] == pytest.approx(q0_1)
    ag.act(2, r_prev=2.0)  # delta2 = 2 + 10 - 0 = 12 on e(0) = 0.5, e(1) = 1
    assert ag.q[1, 0] == pytest.approx(eta(1) * 12.0)
    assert ag.q[0, 0] == pytest.approx(q0_1 + eta(1) * 12.0 * lam)
    assert ag.tr_n[0] == 2
    ag.end(0.0)  # delta3 = 0 - 10 on e(2)=1 (eta(0)), e(1)=0.5, e(0)=0.25
    assert ag.q[2, 0] == pytest.approx(10.0 - 0.1 * 10.0)
    assert ag.q[1, 0] == pytest.approx(eta(1) * 12.0 - eta(1) * 10.0 * 0.5)
    assert ag.q[0, 0] == pytest.approx(q0_1 + eta(1) * 12.0 * lam - eta(1) * 10.0 * 0.25)
    assert ag.tr_n[0] == 0
    assert np.all(ag.tr_pos == -1)


def test_traces_below_cutoff_are_dropped() -> None:
    ag = TabularAgent(
        50, 1, make_params(lam=0.5, gamma=1.0, cutoff=0.1, algorithm=ALGO_SARSA_LAMBDA, **GREEDY)
    )
    for s in range(50):
        ag.act(s, r_prev=0.0)
    # live traces: 1 (just bumped, then decayed to 0.5), 0.25, 0.125; 0.0625 < 0.1 is gone
    assert ag.tr_n[0] == 3
    assert sorted(ag.tr_val[: ag.tr_n[0]].tolist()) == [0.125, 0.25, 0.5]
    assert trace_capacity(1.0, 0.5, 0.1, 50) >= 3


def _episodes(algorithm: int, lam: float, n_episodes: int, seed: int) -> TabularAgent:
    """Chain of 6 states; 0 = left, 1 = stay, 2 = right; -1 per decision; state 5 ends the episode;
    episodes start in 0 and are cut after 40 decisions. Optimal: always right, Q*(s, right) = -(5 - s).
    """
    sp = make_params(lr0=0.4, lr_n0=1.0, lr_power=0.0, eps0=0.3, eps_c=300.0, t_b=2000.0, kappa=1.0,
                     lam=lam, cutoff=1e-4, algorithm=algorithm)  # fmt: skip
    ag = TabularAgent(6, 3, sp, seed=seed, q0=0.0)
    for _ in range(n_episodes):
        s = 0
        r = 0.0
        for _t in range(40):
            a = ag.act(s, r)
            s = min(max(s + a - 1, 0), 5)
            r = -1.0
            if s == 5:
                break
        ag.end(r, 0.0)
    return ag


@pytest.mark.parametrize(
    ("algorithm", "lam"),
    [(ALGO_SARSA, 0.0), (ALGO_EXPECTED_SARSA, 0.0), (ALGO_SARSA_LAMBDA, 0.8)],
)
def test_tiny_mdp_converges(algorithm: int, lam: float) -> None:
    ag = _episodes(algorithm, lam, 1500, seed=3)
    assert [ag.greedy_action(s) for s in range(5)] == [2, 2, 2, 2, 2]
    np.testing.assert_allclose(ag.q[:5, 2], [-5.0, -4.0, -3.0, -2.0, -1.0], atol=0.15)


def test_lambda_zero_is_sarsa() -> None:
    a = _episodes(ALGO_SARSA, 0.0, 200, seed=9)
    b = _episodes(ALGO_SARSA_LAMBDA, 0.0, 200, seed=9)
    # equal up to rounding: the trace path multiplies by e = 1 (FMA contraction differs)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-12)
    np.testing.assert_array_equal(a.visits, b.visits)
