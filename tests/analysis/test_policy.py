"""Policy analysis on synthetic sequences with known answers, and on a real evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from kitetow.analysis.policy import (
    Records,
    bank_side,
    conditional_psi,
    correlations,
    fraction_at_max_alpha,
    greedy_moves,
    lagged_pearson,
    lagged_visits,
    occupancy,
    policy_analysis,
)
from kitetow.constants import DEG

EDGES = np.linspace(-np.pi / 2, np.pi / 2, 10)
ALPHA = np.deg2rad(np.arange(6.0, 20.1, 2.0))
PSI = np.deg2rad(np.arange(-15.0, 15.1, 3.0))


def _records(i_alpha: np.ndarray, i_psi: np.ndarray, i_beta: np.ndarray) -> Records:
    centres = 0.5 * (EDGES[1:] + EDGES[:-1])
    beta = np.where(i_beta >= 0, centres[np.clip(i_beta, 0, 8)], np.nan)
    return Records(
        i_alpha=i_alpha, i_psi=i_psi, i_beta=i_beta, action=np.zeros_like(i_psi),
        beta=beta, alpha_grid=ALPHA, psi_grid=PSI, beta_edges=EDGES, dt=0.25,
    )  # fmt: skip


def test_lagged_pearson_known_answers() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 500))
    y = np.full_like(x, np.nan)
    y[:, 1:] = -x[:, :-1]  # y_t = -x_{t-1}
    assert lagged_pearson(x, y, 1) == pytest.approx(-1.0)
    assert abs(lagged_pearson(x, y, 0)) < 0.1
    assert lagged_pearson(x, x, 0) == pytest.approx(1.0)
    assert lagged_pearson(y, x, -1) == pytest.approx(-1.0)
    assert np.isnan(lagged_pearson(x[:, :2], x[:, :2], 5))


def test_lagged_pairs_never_cross_episodes() -> None:
    # two episodes; the second is the first reversed in sign. Within each, y_t = x_{t-1}.
    x = np.array([[1.0, 2.0, 3.0, 4.0], [-1.0, -2.0, -3.0, -4.0]])
    y = np.array([[np.nan, 1.0, 2.0, 3.0], [np.nan, -1.0, -2.0, -3.0]])
    assert lagged_pearson(x, y, 1) == pytest.approx(1.0)
    # the mask on y's time drops the first pair of each episode
    m = np.array([[False, False, True, True], [False, False, True, True]])
    assert lagged_pearson(x, y, 1, m) == pytest.approx(1.0)


def test_correlation_of_a_rule_following_sequence() -> None:
    # psi_t decreases with beta_{t-1}: psi index = 12 - beta bin, alpha at max
    rng = np.random.default_rng(1)
    n_ep, n = 3, 800
    ib = rng.integers(2, 7, size=(n_ep, n))
    ip = np.zeros_like(ib)
    ip[:, 0] = 5
    ip[:, 1:] = np.clip(12 - ib[:, :-1], 0, 10)
    rec = _records(np.full_like(ib, 7), ip, ib)
    c = correlations(rec, lags=(0, 1), t_min=0.0)
    assert c[1] == pytest.approx(-1.0)
    assert abs(c[0]) < 0.1
    assert fraction_at_max_alpha(rec) == 1.0
    counts = lagged_visits(rec, t_min=0.0, lag=1)
    assert counts.sum() == n_ep * (n - 1)
    cond = conditional_psi(counts, PSI / DEG)
    np.testing.assert_allclose(cond["mean_deg"][2:7], (PSI / DEG)[12 - np.arange(2, 7)])


def test_mirror_image_flips_the_side_and_the_correlation() -> None:
    # the rule above banks to psi > 0; its mirror image (y -> -y: psi -> -psi, beta unchanged)
    # banks to psi < 0 with the opposite correlation, and the mirrored correlation is the same
    rng = np.random.default_rng(2)
    ib = rng.integers(2, 7, size=(2, 600))
    ip = np.full_like(ib, 5)
    ip[:, 1:] = np.clip(12 - ib[:, :-1], 0, 10)
    rec = _records(np.full_like(ib, 7), ip, ib)
    mirror = _records(np.full_like(ib, 7), 10 - ip, ib)
    assert bank_side(rec, t_min=0.0) == 1
    assert bank_side(mirror, t_min=0.0) == -1
    c, cm = correlations(rec, t_min=0.0), correlations(mirror, t_min=0.0)
    for lag in c:
        assert cm[lag] == pytest.approx(-c[lag])
    assert bank_side(_records(ip * 0, np.full_like(ip, 5), ib), t_min=0.0) == 0  # psi = 0


def test_occupancy_counts_and_transient() -> None:
    ia = np.array([[7, 7, 6, 5, -1, -1]])
    ip = np.array([[5, 5, 6, 6, -1, -1]])
    ib = np.array([[4, 4, 3, 2, -1, -1]])
    rec = _records(ia, ip, ib)
    occ = occupancy(rec)
    assert occ["alpha"][7] == pytest.approx(0.5)
    assert occ["psi"][6] == pytest.approx(0.5)
    assert occ["beta"].sum() == pytest.approx(1.0)
    assert occ["alpha_deg"][-1] == pytest.approx(20.0)
    late = occupancy(rec, t_min=0.5)  # decisions 2 and 3
    assert late["alpha"][7] == 0.0
    assert late["alpha"][6] == pytest.approx(0.5)
    assert fraction_at_max_alpha(rec, t_min=0.5) == 0.0


def test_greedy_moves_read_the_table() -> None:
    q = np.zeros((792, 9))
    q[:, 5] = 1.0  # (0, +1): increase psi
    mv = greedy_moves(q, 8, 11, 9, 7)
    assert np.all(mv["A_psi"] == 1)
    assert np.all(mv["A_alpha"] == 0)
    with pytest.raises(ValueError, match="Q table shape"):
        greedy_moves(np.zeros((5, 9)), 8, 11, 9, 7)


def test_policy_analysis_of_an_evaluation(tiny_eval: xr.Dataset) -> None:
    pa = policy_analysis(tiny_eval, t_min=2.0)
    assert set(pa["correlation"]) == {0, 1, 2, 3, 4, 8}
    assert pa["bank_side"] in (-1, 0, 1)
    for lag, r in pa["correlation"].items():
        sign = -1 if pa["bank_side"] < 0 else 1
        assert pa["correlation_mirrored"][lag] == pytest.approx(sign * r, nan_ok=True)
    occ = pa["occupancy"]
    assert sum(occ["alpha"]) == pytest.approx(1.0)
    # the fixed-control policy sits at alpha = 20 deg after its first steps
    assert pa["fraction_max_alpha_periodic"] == pytest.approx(1.0)
    assert pa["occupancy_periodic"]["psi"][5] == pytest.approx(1.0)


def test_manoeuvre_summary_known_answers() -> None:
    from kitetow.analysis.policy import MANOEUVRE_KEYS, manoeuvre_summary

    # 3 episodes x 40 decisions: alpha at 6 deg (index 0) but every 4th decision at 20 deg;
    # banked to psi < 0 (index 5 - (bin - 4) mirrored), psi_t falling with beta_{t-1}
    rng = np.random.default_rng(1)
    i_beta = rng.integers(2, 7, size=(3, 40))
    i_psi = np.full_like(i_beta, -1)
    i_psi[:, 1:] = 1 + (i_beta[:, :-1] - 2)  # psi = -12..0 deg, rising with beta_{t-1}
    i_psi[:, 0] = 3
    i_alpha = np.zeros_like(i_beta)
    i_alpha[:, ::4] = 7
    rec = _records(i_alpha, i_psi, i_beta)
    m = manoeuvre_summary(rec, t_min=0.0)
    assert set(m) == set(MANOEUVRE_KEYS)
    assert m["alpha_mode_deg"] == pytest.approx(6.0)
    assert m["fraction_max_alpha"] == pytest.approx(0.25)
    assert m["alpha_mean_deg"] == pytest.approx(0.75 * 6.0 + 0.25 * 20.0)
    # the mirror y -> -y: the flight banks to psi < 0, the summary reports it as psi > 0
    assert m["psi_mean_deg"] > 0
    assert m["psi_mean_deg"] == pytest.approx(-np.mean(rec.psi_values()) / DEG)
    # psi rises with beta_{t-1} on the psi < 0 side: mirrored, it falls (the paper's sign)
    assert m["r_beta_psi_lag1"] == pytest.approx(-1.0)
    assert m["r_beta_psi_lag1"] == pytest.approx(-correlations(rec, t_min=0.0)[1])
    # nothing after t_min: NaN everywhere
    late = manoeuvre_summary(rec, t_min=1e3)
    assert all(np.isnan(v) for v in late.values())
