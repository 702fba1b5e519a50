"""Pumping SARSA: a tiny training run is deterministic and chunk-independent, the feedback
controller generates power, the cycle statistics, and the ``kitetow pump`` commands."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kitetow.config import Config, dump_config
from kitetow.pump_baseline import (
    FeedbackController,
    PumpController,
    baseline_cycles,
    cycle_starts,
    feedback_cycles,
    pump_preset,
    record_cycles,
)
from kitetow.rl.pump_trainer import (
    N_REC,
    PM_CRASHED,
    PM_DECISIONS,
    PM_LENGTH,
    PM_RETURN,
    PM_WORK,
    REC_ENERGY,
    REC_L,
    REC_T,
    REC_T_MAX,
    REC_VR,
    PumpTrainer,
    n_observations,
)


def _tiny(budget: int = 6000, duration: float = 6.0) -> Config:
    cfg = pump_preset()
    pump = {**(cfg.pump.model_dump() if cfg.pump else {}), "duration": duration}
    return cfg.replace(pump=pump, train={**cfg.train.model_dump(), "budget_decisions": budget})


def test_tiny_training_is_deterministic_and_chunk_independent() -> None:
    cfg = _tiny()
    trainer = PumpTrainer(cfg)
    assert trainer.n_states == n_observations(8, 11, 2) == 8 * 11 * 6 * 3 * 2
    a = trainer.init_state(3)
    m_a = trainer.run_chunk(a, 10_000)
    assert a.decisions == 6000
    b = trainer.init_state(3)
    parts = []
    while b.decisions < 6000:
        parts.append(trainer.run_chunk(b, 1))
    m_b = np.concatenate(parts)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    np.testing.assert_array_equal(m_a, m_b)
    assert a.visits.sum() == 6000
    # the episodes that ended were logged; the last one, cut by the budget, was not
    assert len(m_a) > 0
    assert m_a[-1, PM_DECISIONS] <= 6000
    assert not np.array_equal(a.q, trainer.init_state(3).q)  # it learned something
    c = trainer.init_state(4)
    trainer.run_chunk(c, 10_000)
    assert not np.array_equal(a.q, c.q)  # another seed, another run


def test_return_is_the_energy_less_the_tether_paid_out() -> None:
    cfg = _tiny(budget=8000, duration=6.0)
    pump = {**cfg.pump.model_dump(), "tether_value": 7000.0, "crash_penalty": 300.0}  # type: ignore[union-attr]
    cfg = cfg.replace(pump=pump)
    trainer = PumpTrainer(cfg)
    st = trainer.init_state(1)
    m = trainer.run_chunk(st, 10_000)
    paid_out = m[:, PM_LENGTH] - 50.0
    expected = (m[:, PM_WORK] - 7000.0 * paid_out) / 1000.0 - 300.0 * m[:, PM_CRASHED]
    np.testing.assert_allclose(m[:, PM_RETURN], expected, rtol=1e-9, atol=1e-6)
    assert np.any(np.abs(paid_out) > 1.0)  # the tether term mattered


def test_greedy_rollout_records_every_decision() -> None:
    cfg = _tiny(duration=3.0)
    trainer = PumpTrainer(cfg)
    st = trainer.init_state(0)
    rec = trainer.rollout(q=st.q)
    assert rec.shape[1] == N_REC
    assert rec[-1, REC_T] == pytest.approx(3.0, abs=2e-3)
    assert np.all(np.diff(rec[:, REC_T]) > 0)
    with pytest.raises(ValueError, match="exactly one"):
        trainer.rollout()
    with pytest.raises(ValueError, match="shape"):
        trainer.rollout(q=np.zeros((3, 27)))


def test_feedback_controller_generates_power_and_beats_static() -> None:
    stats, _rec = feedback_cycles(duration=80.0)
    assert stats.status == "time_limit"
    assert stats.n_cycles >= 2  # 22 s cycles
    assert stats.mean_power > 2000.0  # net kW from complete cycles
    assert stats.reel_out_time > 0.0
    assert stats.reel_in_time > 0.0
    cycle_time = stats.energy_per_cycle / stats.mean_power
    assert stats.reel_out_time + stats.reel_in_time <= cycle_time + 1e-9  # holds are the rest
    static = baseline_cycles(pump_preset(), PumpController(), duration=60.0)
    assert stats.mean_power > 10 * abs(static.mean_power)
    # without feedback (no bank) the same pattern makes no loops and far less power
    flat, _ = feedback_cycles(controller=FeedbackController(bank_amplitude=0), duration=60.0)
    assert not flat.mean_power > 0.5 * stats.mean_power


def test_cycle_statistics_of_a_sawtooth() -> None:
    # 2 s of reeling out at +3 m/s (+10 kW), 1 s reeling in at -6 m/s (-2 kW), repeated
    dt = 0.05
    t = np.arange(1, 241) * dt
    phase = np.mod(t - dt, 3.0)
    out = phase < 2.0
    rec = np.zeros((t.size, N_REC))
    rec[:, REC_T] = t
    rec[:, REC_VR] = np.where(out, 3.0, -6.0)
    rec[:, REC_L] = 50.0 + np.cumsum(rec[:, REC_VR]) * dt
    rec[:, REC_ENERGY] = np.where(out, 10e3, -2e3) * dt
    rec[:, REC_T_MAX] = np.where(out, 1e4, 1e3)
    starts = cycle_starts(rec[:, REC_L])
    assert len(starts) == 3  # minima at 6 s, 9 s, 12 s (the launch at 0 s is no cycle start)
    st = record_cycles(rec, dt, "time_limit")
    assert st.n_cycles == 2
    assert st.energy_per_cycle == pytest.approx(2 * 10e3 - 2e3)
    assert st.mean_power == pytest.approx(18e3 / 3.0)
    assert st.reel_out_time == pytest.approx(2.0)
    assert st.reel_in_time == pytest.approx(1.0)
    assert st.peak_tension == 1e4
    none = record_cycles(rec[:30], dt, "crashed")
    assert none.n_cycles == 0
    assert math.isnan(none.mean_power)


def _kitetow(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "kitetow.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        check=False,
    )


def test_pump_train_and_evaluate_commands(tmp_path: Path) -> None:
    cfg = _tiny(budget=4000, duration=4.0)
    dump_config(cfg, tmp_path / "pump.toml")
    r = _kitetow(
        "pump", "train", "--config", "pump.toml", "--out", "run", "--no-progress",
        "--chunk-episodes", "3", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    run = tmp_path / "run"
    for name in ("config.toml", "checkpoint.npz", "q_table.npz", "results.json"):
        assert (run / name).exists(), name
    for png in ("learning_curve.png", "cycle.png", "cycle_feedback.png"):
        assert (run / png).stat().st_size > 10_000, png
    res = json.loads((run / "results.json").read_text())
    assert res["decisions"] == 4000
    assert res["loyd"]["power_w"] > 5e4
    assert "mean cycle power" in r.stderr
    # a second run of the same seed gives the same Q table (the checkpoints change nothing)
    r2 = _kitetow(
        "pump", "train", "--config", "pump.toml", "--out", "run2", "--no-progress",
        "--no-evaluate", "--chunk-episodes", "1000", cwd=tmp_path,
    )  # fmt: skip
    assert r2.returncode == 0, r2.stderr
    q1 = np.load(run / "q_table.npz")["q"]
    q2 = np.load(tmp_path / "run2" / "q_table.npz")["q"]
    np.testing.assert_array_equal(q1, q2)
    bad = _kitetow("pump", "train", "--config", "pump.toml", "--out", "run", cwd=tmp_path)
    assert bad.returncode == 2
    assert "already holds a run" in bad.stderr
    assert _kitetow("pump", "evaluate", "nowhere", cwd=tmp_path).returncode == 2
    # three episodes: the first is the one above, the summary counts every episode's energy
    from kitetow.analysis.pump import evaluate_pump

    three = evaluate_pump(run, episodes=3, log=lambda _m: None)
    assert three["learned"] == res["learned"]
    over = three["over_episodes"]
    assert over["seeds"] == [0, 1, 2]
    trainer = PumpTrainer(cfg)
    q = np.load(run / "q_table.npz")["q"]
    energy = [np.sum(trainer.rollout(q=q, seed=s)[:, REC_ENERGY]) / 4.0 for s in (0, 1, 2)]
    assert over["learned"]["mean_power_w"] == float(np.mean(energy))
    assert over["feedback"]["episodes"] == 3
    bad = _kitetow("pump", "evaluate", "run", "--episodes", "0", cwd=tmp_path)
    assert bad.returncode == 2
    assert "--episodes 0" in bad.stderr


def test_interrupted_run_resumes_to_the_uninterrupted_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from kitetow.analysis.pump import load_pump_run, train_pump

    cfg = _tiny(budget=5000, duration=4.0)
    status, whole = train_pump(tmp_path / "a", cfg, chunk_episodes=4, progress=False, log=str)
    assert status == "complete"
    original = PumpTrainer.run_chunk
    calls = {"n": 0}

    def stop_after_first(self: PumpTrainer, state: object, max_episodes: int) -> object:
        out = original(self, state, max_episodes)  # type: ignore[arg-type]
        calls["n"] += 1
        if calls["n"] == 1:
            signal.raise_signal(signal.SIGINT)  # as Ctrl-C: the run stops after this chunk
        return out

    monkeypatch.setattr(PumpTrainer, "run_chunk", stop_after_first)
    status, part = train_pump(tmp_path / "b", cfg, chunk_episodes=4, progress=False, log=str)
    assert status == "interrupted"
    assert 0 < part.decisions < 5000
    monkeypatch.setattr(PumpTrainer, "run_chunk", original)
    status, resumed = train_pump(tmp_path / "b", resume=True, chunk_episodes=4, progress=False)
    assert status == "complete"
    np.testing.assert_array_equal(resumed.q, whole.q)
    np.testing.assert_array_equal(resumed.visits, whole.visits)
    _, _, m_a = load_pump_run(tmp_path / "a")
    _, _, m_b = load_pump_run(tmp_path / "b")
    np.testing.assert_array_equal(m_a, m_b)
