"""The compiled evaluator: determinism, shared test episodes, records, policies, files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import small_config
from kitetow.config import Config
from kitetow.rl.evaluate import (
    Policy,
    decisions_per_episode,
    evaluate,
    load_evaluation,
    rule_action,
    save_evaluation,
    summary,
    switch_decision,
)
from kitetow.rl.policies import rollout

N_S = 792


def _q_keep() -> np.ndarray:
    q = np.zeros((N_S, 9))
    q[:, 4] = 1.0  # greedy = keep both controls
    return q


def test_rule_action_known_answers() -> None:
    tgt = np.array([5, 5, 7, 7, 7, 2, 2, 2, 2])
    # below the psi target, alpha below its target: (+1, +1) = 8
    assert rule_action(3, 4, 0, tgt, 7) == 8
    # at the psi target, alpha at the target: (0, 0) = 4
    assert rule_action(7, 5, 1, tgt, 7) == 4
    # above the psi target, alpha held (-1): (0, -1) = 3
    assert rule_action(2, 9, 6, tgt, -1) == 3
    # alpha above a lower target: (-1, 0) = 1
    assert rule_action(7, 2, 8, tgt, 3) == 1


def test_switch_and_decision_counts() -> None:
    cfg = Config()
    assert switch_decision(cfg, 100.0) == 401  # the original steps_before_switch
    assert switch_decision(cfg, 0.0) == 1
    assert decisions_per_episode(cfg, 600.0) == 2401


def test_deterministic_and_chunk_independent() -> None:
    cfg = small_config()
    pol = Policy.random()
    a = evaluate(cfg, pol, n_episodes=5, duration=8.0, seed=11, chunk=2)
    b = evaluate(cfg, pol, n_episodes=5, duration=8.0, seed=11, chunk=5)
    for name in ("distance", "path_length", "return", "dec_action", "dec_beta", "kite_z"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    c = evaluate(cfg, pol, n_episodes=5, duration=8.0, seed=12)
    assert not np.array_equal(a["x0"].values, c["x0"].values)


def test_policies_share_the_test_episodes() -> None:
    cfg = small_config()
    runs = [
        evaluate(cfg, p, n_episodes=4, duration=5.0, seed=3)
        for p in (Policy.learned(_q_keep()), Policy.random(), Policy.fixed_control(cfg))
    ]
    for name in ("x0", "y0", "i_alpha0", "i_psi0", "wind_time_offset"):
        for r in runs[1:]:
            np.testing.assert_array_equal(runs[0][name].values, r[name].values)
    # alpha0 and psi0 are random grid values
    assert len(set(runs[0]["i_psi0"].values.tolist())) > 1


def test_records_are_consistent() -> None:
    cfg = small_config()
    ds = evaluate(cfg, Policy.random(), n_episodes=3, duration=6.0, seed=0, every=3)
    n_dec = decisions_per_episode(cfg, 6.0)
    assert ds.sizes["decision"] == n_dec
    for i in range(3):
        e = ds.isel(episode=i)
        n = int(e["length"])
        acts = e["dec_action"].values
        assert np.all(acts[:n] >= 0)
        assert np.all(acts[n:] == -1)
        # the observed psi follows the previous action (clamped at the grid ends)
        ip = e["dec_i_psi"].values[:n].astype(int)
        dp = acts[: n - 1] % 3 - 1
        np.testing.assert_array_equal(ip[1:], np.clip(ip[:-1] + dp, 0, 10))
        assert int(ip[0]) == int(e["i_psi0"])
        t = e["time"].values
        assert t[0] == 0.0
        assert np.nanmax(t) == pytest.approx(float(e["duration"]), abs=1e-4)
        if not int(e["crashed"]):
            assert n == n_dec
        else:
            assert float(e["crash_time"]) == pytest.approx(float(e["duration"]))
        assert float(e["path_length"]) >= abs(float(e["distance"])) - 1e-6


def test_greedy_agrees_with_the_small_rollout_helper() -> None:
    cfg = small_config()
    q = np.random.default_rng(0).normal(size=(N_S, 9))
    ds = evaluate(cfg, Policy.learned(q), n_episodes=1, duration=10.0, seed=0)
    e = ds.isel(episode=0)
    x0, y0 = float(e["x0"]), float(e["y0"])
    a0, p0 = int(e["i_alpha0"]), int(e["i_psi0"])
    ref = rollout(
        cfg, "greedy", q, n_episodes=1, duration=10.0, seed=99,
        alpha0_deg=cfg.aero.alpha_deg[a0], psi0_deg=cfg.control.psi_deg[p0],
    )  # fmt: skip
    # constant wind: the dynamics do not depend on the start position
    assert float(e["distance"]) == pytest.approx(float(ref["distance"][0]), rel=1e-9, abs=1e-9)
    assert int(e["length"]) == int(ref["length"][0])
    assert x0 >= 0
    assert -20 <= y0 < 20


def test_fixed_control_reaches_and_holds_its_controls() -> None:
    cfg = small_config()
    ds = evaluate(cfg, Policy.fixed_control(cfg), n_episodes=3, duration=5.0, seed=2)
    ia = ds["dec_i_alpha"].values
    ip = ds["dec_i_psi"].values
    # at most 10 steps (psi from an end of the grid) to reach alpha = 20 deg, psi = 0 deg
    late = ia[:, 11:]
    assert np.all((late == 7) | (late == -1))
    assert np.all((ip[:, 11:] == 5) | (ip[:, 11:] == -1))


def test_mixed_switches_at_the_switch_time() -> None:
    cfg = small_config()
    q = _q_keep()
    rule = Policy.rule([0] * 9, 7, name="to_min_psi")
    mixed = Policy.mixed(q, rule, switch_time=2.0)
    ds = evaluate(cfg, mixed, n_episodes=2, duration=6.0, seed=4)
    ref = evaluate(cfg, Policy.learned(q), n_episodes=2, duration=6.0, seed=4)
    k = switch_decision(cfg, 2.0)
    acts = ds["dec_action"].values
    np.testing.assert_array_equal(acts[:, :k], ref["dec_action"].values[:, :k])
    assert np.all(acts[:, :k] == 4)
    ia = ds["dec_i_alpha"].values
    ip = ds["dec_i_psi"].values
    for i in range(2):
        n = int(ds["length"].values[i])
        for j in range(k, n):
            assert acts[i, j] == rule_action(int(ia[i, j]), int(ip[i, j]), 0, rule.psi_target, 7)


def test_protocols_and_flow_offsets() -> None:
    from kitetow.wind.gridded import load_gridded

    data = Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"
    wind = load_gridded(data)
    cfg = small_config()
    rnd = evaluate(cfg, Policy.random(), n_episodes=4, duration=2.0, seed=0, wind=wind)
    pap = evaluate(
        cfg, Policy.random(), n_episodes=4, duration=2.0, seed=0, wind=wind, protocol="paper"
    )
    off = rnd["wind_time_offset"].values
    assert np.all(off >= 0)
    assert np.all(off < wind.period)
    assert len(set(off.tolist())) == 4
    assert np.all(pap["wind_time_offset"].values == 0.0)
    assert rnd.attrs["flow_time_offset_range_s"] == pytest.approx(wind.period)


def test_save_load_and_summary(tmp_path: Path) -> None:
    cfg = small_config()
    ds = evaluate(cfg, Policy.random(), n_episodes=3, duration=4.0, seed=1)
    path = save_evaluation(ds, tmp_path / "e" / "random.nc")
    back = load_evaluation(path)
    np.testing.assert_array_equal(back["distance"].values, ds["distance"].values)
    np.testing.assert_array_equal(back["dec_i_beta"].values, ds["dec_i_beta"].values)
    assert back.attrs["policy"] == "random"
    s = summary(back)
    assert s["episodes"] == 3
    assert s["distance_q1_m"] <= s["distance_median_m"] <= s["distance_q3_m"]
    with pytest.raises(FileNotFoundError, match="no such evaluation file"):
        load_evaluation(tmp_path / "missing.nc")


def test_errors_name_the_problem() -> None:
    cfg = small_config()
    with pytest.raises(ValueError, match="Q table shape"):
        evaluate(cfg, Policy.learned(np.zeros((10, 9))), n_episodes=1)
    with pytest.raises(ValueError, match="outside"):
        evaluate(cfg, Policy.rule([11] * 9, 7), n_episodes=1)
    with pytest.raises(ValueError, match="9 beta bins"):
        evaluate(cfg, Policy.rule([1] * 4, 7), n_episodes=1)
    with pytest.raises(ValueError, match="needs a Q table"):
        Policy("x", "greedy")
    with pytest.raises(ValueError, match="kind"):
        Policy("x", "best")
    with pytest.raises(ValueError, match="not on the grids"):
        Policy.fixed_control(cfg, psi_deg=1.0)
    with pytest.raises(ValueError, match="protocol"):
        evaluate(cfg, Policy.random(), n_episodes=1, protocol="other")  # type: ignore[arg-type]
