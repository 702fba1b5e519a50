"""Sweeps with deep-RL trials: a trial whose configuration has a ``[deeprl]`` section trains
as ``kitetow deeprl train`` does, next to tabular trials of the same sweep file, and the
report has a row for each."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from kitetow.analysis.sweep import sweep_table, write_sweep_report
from kitetow.deeprl.runs import MODEL_FILE
from kitetow.runs import load_metrics, load_q_table, load_run_config
from kitetow.sweep import load_sweep, run_sweep
from kitetow.sweep.runner import trial_budget
from tests.sweep.conftest import TINY, write_sweep

from .conftest import TINY_KWARGS

DEEP = {
    "algo": "ppo",
    "total_decisions": 128,
    "checkpoint_every_decisions": 64,
    "net_arch": [8],
    "kwargs": TINY_KWARGS["ppo"],
}


def test_sweep_trains_tabular_and_deep_trials(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path / "in",
        {
            "mode": "list",
            "trial": [
                {"name": "sarsa"},
                {"name": "ppo", "deeprl": DEEP},
                {"name": "dqn", "deeprl": {**DEEP, "algo": "dqn", "kwargs": TINY_KWARGS["dqn"]}},
            ],
        },
    )
    spec = load_sweep(path)
    budgets = [trial_budget(t.config) for t in spec.trials]
    assert budgets == [TINY["train"]["budget_decisions"], 128, 128]
    out = tmp_path / "out"
    msgs: list[str] = []
    res = run_sweep(spec, out, runner="serial", progress=False, log=msgs.append)
    assert res.exit_code == 0, msgs
    assert res.done == ["sarsa", "ppo", "dqn"]

    for name, algo in (("ppo", "ppo"), ("dqn", "dqn")):
        run = out / "trials" / name
        assert load_run_config(run).deeprl.algo == algo  # type: ignore[union-attr]
        assert (run / MODEL_FILE).is_file()
        assert json.loads((run / "meta.json").read_text())["format"] == "kitetow-deeprl-run-1"
        status = json.loads((run / "status.json").read_text())
        assert status["status"] == "complete"
        assert status["decisions"] >= 128
        assert load_metrics(run)["distance"].size >= 1
    assert load_run_config(out / "trials" / "sarsa").deeprl is None
    assert load_q_table(out / "trials" / "sarsa")[0].size > 0

    again = run_sweep(spec, out, runner="serial", progress=False)
    assert again.skipped == ["sarsa", "ppo", "dqn"]
    assert not again.done

    columns, rows = sweep_table(out)
    assert [r["trial"] for r in rows] == ["sarsa", "ppo", "dqn"]
    assert "deeprl.algo" in columns
    assert [r["deeprl.algo"] for r in rows] == [None, "ppo", "dqn"]
    summ = json.loads((out / "trials" / "ppo" / "summary.json").read_text())
    assert rows[1]["final_mean_distance_m"] == summ["final_mean_distance_m"]
    assert not any(c.startswith("validation_") for c in columns)  # no trial validates
    files = write_sweep_report(out, tmp_path / "report")
    assert files


def test_sweep_table_has_the_validation_of_deep_trials(tmp_path: Path) -> None:
    val = {**DEEP, "validation_episodes": 1, "validation_duration": 5.0}
    path = write_sweep(
        tmp_path / "in",
        {
            "mode": "list",
            "trial": [{"name": "plain", "deeprl": DEEP}, {"name": "val", "deeprl": val}],
        },
    )
    out = tmp_path / "out"
    assert run_sweep(load_sweep(path), out, runner="serial", progress=False).exit_code == 0
    columns, rows = sweep_table(out)
    assert columns[-3:] == [
        "validation_best_score", "validation_best_decisions", "validation_score"
    ]  # fmt: skip
    summ = json.loads((out / "trials" / "val" / "summary.json").read_text())["validation"]
    assert rows[1]["validation_best_score"] == summ["best_score"]
    assert rows[1]["validation_best_decisions"] in (64, 128)
    assert rows[1]["validation_score"] == "mean distance [m]"
    assert rows[0]["validation_best_score"] is None
