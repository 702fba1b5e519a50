"""The distilled table: fitting on visits with known answers, file round trips, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kitetow.config import Config
from kitetow.rl.distill import (
    DistilledPolicy,
    fit_distilled,
    linear_distilled,
    load_distilled,
    visit_matrix,
)

EDGES = tuple(float(v) for v in np.linspace(-90.0, 90.0, 10))
CENTRES = 0.5 * (np.array(EDGES[1:]) + np.array(EDGES[:-1]))
PSI = np.arange(-15.0, 15.1, 3.0)


def _counts_on(target_deg: np.ndarray, spread: int = 0) -> np.ndarray:
    """Visits concentrated on psi = target per beta bin (plus neighbours if spread)."""
    m = np.zeros((9, 11), dtype=np.int64)
    for i, t in enumerate(target_deg):
        j = int(np.argmin(np.abs(PSI - t)))
        m[i, j] += 100
        if spread and 0 < j < 10:
            m[i, j - 1] += 10
            m[i, j + 1] += 10
    return m


def test_visit_matrix_counts_pairs() -> None:
    m = visit_matrix([0, 0, 3, 8, -1], [1, 1, 10, 0, 4], 9, 11)
    assert m.sum() == 4  # the -1 (after an episode's end) is dropped
    assert m[0, 1] == 2
    assert m[3, 10] == 1
    assert m[8, 0] == 1


def test_linear_fit_recovers_a_linear_rule() -> None:
    # psi = 6 - 0.15 beta, snapped: 12 (<= -40), 9 (-20), 6 (0), 3 (>= 20) within [3, 12]
    exact = np.clip(6.0 - 0.15 * CENTRES, 3.0, 12.0)
    m = _counts_on(exact, spread=1)
    fit = fit_distilled(m, EDGES, PSI, method="linear", psi_range_deg=(3.0, 12.0))
    assert fit.fit["k"] == pytest.approx(0.08, abs=0.05)  # clipping flattens the slope
    assert fit.fit["weighted_r"] < -0.8
    tgt = np.array(fit.psi_target_deg)
    assert np.all(np.diff(tgt) <= 0)  # decreasing with beta
    assert tgt[0] == 12.0
    assert tgt[-1] == 3.0


def test_mode_and_mean_fits_are_exact_on_peaked_visits() -> None:
    target = np.array([12, 12, 12, 9, 6, 3, 3, 3, 3], dtype=float)
    m = _counts_on(target, spread=1)
    assert fit_distilled(m, EDGES, PSI, method="mode").psi_target_deg == tuple(target)
    assert fit_distilled(m, EDGES, PSI, method="mean").psi_target_deg == tuple(target)
    # a bin with too few visits takes the linear value
    m2 = m.copy()
    m2[4] = 0
    m2[4, 0] = 1
    fit = fit_distilled(m2, EDGES, PSI, method="mode", min_visits=20)
    assert fit.psi_target_deg[4] != -15.0


def test_toml_and_csv_round_trip(tmp_path: Path) -> None:
    cfg = Config()
    table = linear_distilled(cfg)
    assert table.psi_target_deg == (12.0, 12.0, 12.0, 9.0, 6.0, 3.0, 3.0, 3.0, 3.0)
    back = load_distilled(table.save(tmp_path / "d.toml"))
    assert back == table
    csv_back = load_distilled(table.save(tmp_path / "d.csv"))
    assert csv_back.psi_target_deg == table.psi_target_deg
    assert csv_back.beta_edges_deg == table.beta_edges_deg
    text = (tmp_path / "d.toml").read_text()
    assert text.startswith("# kitetow distilled policy")
    assert "# Keep the attack angle" in text


def test_policy_indices_and_action_map() -> None:
    cfg = Config()
    table = linear_distilled(cfg)
    pol = table.policy(cfg)
    assert pol.kind == "rule"
    assert pol.alpha_target == 7
    np.testing.assert_array_equal(pol.psi_target, [9, 9, 9, 8, 7, 6, 6, 6, 6])
    mv = table.action_map(PSI)
    assert mv.shape == (9, 11)
    assert mv[0, 0] == 1
    assert mv[0, -1] == -1
    assert mv[0, 9] == 0
    hold = DistilledPolicy(table.beta_edges_deg, table.psi_target_deg, alpha_rule="hold")
    assert hold.policy(cfg).alpha_target == -1


def test_instructions_read_like_the_paper() -> None:
    lines = linear_distilled(Config()).instructions()
    assert lines[0].startswith("Keep the attack angle at its highest admissible value, 20 deg")
    assert "  beta below -30 deg: target psi = +12 deg" in lines
    assert "  beta from -30 to -10 deg: target psi = +9 deg" in lines
    assert "  beta above +10 deg: target psi = +3 deg" in lines
    # the trend sentence follows the sign of the fitted slope (psi* = psi_c - k beta)
    from dataclasses import replace

    base = linear_distilled(Config())
    falls = replace(base, fit={"k": 0.15, "psi_c_deg": 6.0}).instructions()[-1]
    rises = replace(base, fit={"k": -0.02, "psi_c_deg": -12.6}).instructions()[-1]
    assert falls.startswith("(The target falls with beta: about 0.15 deg")
    assert rises.startswith("(The target rises with beta: about 0.02 deg")


def test_errors_name_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[table]\nbeta_lo_deg = [0.0]\nbeta_hi_deg = [1.0]\n")
    with pytest.raises(ValueError, match=r"bad.toml.*missing key 'psi_target_deg'"):
        load_distilled(bad)
    gap = tmp_path / "gap.csv"
    gap.write_text("beta_lo_deg,beta_hi_deg,psi_target_deg\n0,10,3\n20,30,3\n")
    with pytest.raises(ValueError, match=r"gap\.csv.*bin 1 starts at 20"):
        load_distilled(gap)
    with pytest.raises(ValueError, match="cannot read"):
        load_distilled(tmp_path / "none.toml")
    table = DistilledPolicy(EDGES, (1.0,) * 9)
    with pytest.raises(ValueError, match=r"psi_target_deg\[0\] = 1.0: not a value of the psi grid"):
        table.policy(Config())
    with pytest.raises(ValueError, match="entries for 9 beta bins"):
        DistilledPolicy(EDGES, (3.0,) * 4)
    with pytest.raises(ValueError, match="no visits"):
        fit_distilled(np.zeros((9, 11)), EDGES, PSI)
