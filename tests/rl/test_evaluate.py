"""The compiled evaluator: determinism, shared test episodes, records, policies, files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import small_config
from kitetow.config import Config
from kitetow.rl.evaluate import (
    EVAL_STREAM_KEY,
    Policy,
    decisions_per_episode,
    evaluate,
    flight_episode,
    load_evaluation,
    rule_action,
    run_episodes,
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


@pytest.mark.parametrize("wind_kind", ["constant", "lognoise", "gridded"])
def test_flight_episode_is_the_evaluation_episode_sampled_finely(wind_kind: str) -> None:
    """The re-flight for the figures is bit for bit the evaluation's flight, sampled 10 times
    per decision; only the mean power may differ in the last bits (summed per piece)."""
    from kitetow.wind import LogNoiseWind
    from kitetow.wind.gridded import load_gridded

    wind = {
        "constant": None,
        "lognoise": LogNoiseWind(2.4, 0.1, (1.5, 0.1, 0.1)),
        "gridded": load_gridded(Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"),
    }[wind_kind]
    cfg = small_config()
    q = np.random.default_rng(1).normal(size=(N_S, 9))
    for pol in (Policy.learned(q), Policy.random()):
        ev = evaluate(cfg, pol, n_episodes=3, duration=12.0, seed=5, wind=wind, every=1)
        fl = flight_episode(cfg, pol, 2, duration=12.0, seed=5, wind=wind, sample_interval=0.025)
        assert fl.sizes["episode"] == 1
        assert int(fl["episode"][0]) == 2
        assert fl.attrs["sample_interval_s"] == pytest.approx(0.025)
        e, f = ev.isel(episode=2), fl.isel(episode=0)
        for name in ("distance", "return", "length", "crashed", "duration", "path_length",
                     "mean_height", "x_final", "y_final", "x0", "i_psi0", "dec_action",
                     "dec_i_beta", "dec_beta"):  # fmt: skip
            np.testing.assert_array_equal(f[name].values, e[name].values, err_msg=name)
        assert float(f["mean_power"]) == pytest.approx(float(e["mean_power"]), rel=1e-12)
        n = int(e["length"])
        t_fine = f["time"].values
        ok = np.isfinite(t_fine)
        # 10 samples per full decision (the last of a full episode has one physics step)
        assert ok.sum() <= 10 * n + 1
        assert ok.sum() >= 10 * (n - 1) + 2
        assert np.all(np.diff(t_fine[ok]) > 0)
        idx = np.searchsorted(t_fine[ok], e["time"].values[: n + 1])
        for name in ("kite_x", "kite_y", "kite_z", "vehicle_x", "tension", "beta", "psi"):
            np.testing.assert_array_equal(f[name].values[ok][idx], e[name].values[: n + 1],
                                          err_msg=name)  # fmt: skip


def test_flight_episode_sampling_and_errors() -> None:
    cfg = small_config()
    pol = Policy.fixed_control(cfg)
    f = flight_episode(cfg, pol, 0, duration=3.0, seed=0, sample_interval=1e-6)
    assert f.attrs["sample_interval_s"] == pytest.approx(cfg.integrator.dt)  # every step
    t = f["time"].values[0]
    np.testing.assert_allclose(np.diff(t[np.isfinite(t)]), cfg.integrator.dt, atol=1e-6)
    coarse = flight_episode(cfg, pol, 0, duration=3.0, seed=0, sample_interval=10.0)
    assert coarse.attrs["sample_interval_s"] == pytest.approx(0.25)  # one per decision
    with pytest.raises(ValueError, match="sample_interval"):
        flight_episode(cfg, pol, 0, sample_interval=0.0)
    with pytest.raises(ValueError, match="episode = -1"):
        flight_episode(cfg, pol, -1)


def test_constant_policy_and_unrecorded_episodes() -> None:
    cfg = small_config()
    keep = evaluate(cfg, Policy.constant(4), n_episodes=3, duration=5.0, seed=2)
    greedy = evaluate(cfg, Policy.learned(_q_keep()), n_episodes=3, duration=5.0, seed=2)
    for name in ("distance", "return", "dec_action", "kite_z"):
        np.testing.assert_array_equal(keep[name].values, greedy[name].values)
    assert np.all(keep["dec_action"].values[keep["dec_action"].values >= 0] == 4)
    assert Policy.constant(8).describe()["action"] == 8
    with pytest.raises(ValueError, match="action = 9"):
        Policy.constant(9)
    # records for the first episode only: the per-episode results do not change
    from kitetow._rng import seed_states
    from kitetow.rl.episode import initial_params
    from kitetow.wind import make_wind

    ic = initial_params(cfg, 0.0, "random", "random")
    env_ss, pol_ss = np.random.SeedSequence([2, EVAL_STREAM_KEY]).spawn(2)
    env, pol = seed_states(env_ss, 3), seed_states(pol_ss, 3)
    wind = make_wind(cfg.wind)
    # (the kernels advance the stream states in place: each call gets fresh copies)
    part = run_episodes(
        cfg, Policy.random(), wind, ic, env.copy(), pol.copy(), 5.0, n_recorded=1, chunk=2
    )
    full = run_episodes(cfg, Policy.random(), wind, ic, env.copy(), pol.copy(), 5.0)
    np.testing.assert_array_equal(part.ef, full.ef)
    np.testing.assert_array_equal(part.ei, full.ei)
    assert part.dec_i.shape[0] == part.traj.shape[0] == 1
    np.testing.assert_array_equal(part.traj[0], full.traj[0])
