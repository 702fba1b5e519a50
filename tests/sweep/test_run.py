"""Running sweeps: serial and Ray give the same run directories, reruns skip and resume, a
failed trial leaves the others alone, and the report has one row per trial."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from kitetow.analysis.sweep import (
    EVAL_COLUMNS,
    SPEED_COLUMNS,
    TRAIN_COLUMNS,
    sweep_table,
    write_sweep_report,
)
from kitetow.cli import app
from kitetow.rl.trainer import Trainer
from kitetow.runs import load_metrics, load_q_table
from kitetow.sweep import load_sweep, read_manifest, run_sweep
from tests.conftest import cli_killed_after_metrics
from tests.sweep.conftest import TINY, write_sweep

GRID = {"axes": {"seed": [0, 1], "wind": ["constant"]}}


@pytest.fixture(scope="module")
def serial_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A two-trial sweep, run one trial after the other: (sweep file, sweep directory)."""
    root = tmp_path_factory.mktemp("serial")
    path = write_sweep(root / "in", GRID)
    out = root / "out"
    msgs: list[str] = []
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False, log=msgs.append)
    assert res.exit_code == 0, msgs
    assert res.done == ["seed=0_wind=constant", "seed=1_wind=constant"]
    return path, out


def _same_runs(a: Path, b: Path) -> None:
    np.testing.assert_array_equal(load_q_table(a)[0], load_q_table(b)[0])
    np.testing.assert_array_equal(load_q_table(a)[1], load_q_table(b)[1])
    ma, mb = load_metrics(a), load_metrics(b)
    for k in ma:
        np.testing.assert_array_equal(ma[k], mb[k], err_msg=k)


def test_serial_sweep_makes_run_directories(serial_sweep: tuple[Path, Path]) -> None:
    path, out = serial_sweep
    spec = load_sweep(path)
    manifest = read_manifest(out)
    assert [t["name"] for t in manifest["trials"]] == [t.name for t in spec.trials]
    assert [t["config_sha256"] for t in manifest["trials"]] == [
        t.config_sha256 for t in spec.trials
    ]
    assert manifest["axes"] == {"seed": [0, 1], "wind": ["constant"]}
    assert {s["state"] for s in manifest["states"].values()} == {"done"}
    for t in spec.trials:
        run = out / "trials" / t.name
        assert json.loads((run / "status.json").read_text())["status"] == "complete"
        ref_state, _ = Trainer(t.config).train()  # the trial is an ordinary run
        np.testing.assert_array_equal(load_q_table(run)[0], ref_state.q)
    a, b = (load_q_table(out / "trials" / t.name)[0] for t in spec.trials)
    assert not np.array_equal(a, b)  # the seeds differ


def test_rerun_skips_finished_trials(serial_sweep: tuple[Path, Path]) -> None:
    path, out = serial_sweep
    q_file = out / "trials" / "seed=0_wind=constant" / "q_table.npz"
    before = q_file.stat().st_mtime_ns
    msgs: list[str] = []
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False, log=msgs.append)
    assert res.skipped == ["seed=0_wind=constant", "seed=1_wind=constant"]
    assert res.done == []
    assert "seed=0_wind=constant: skipped (done earlier)" in msgs
    assert q_file.stat().st_mtime_ns == before


@pytest.fixture(scope="module")
def ray_local() -> Iterator[Any]:
    """Ray on this machine, started once for the module (startup takes seconds)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


def test_ray_gives_the_serial_results(
    serial_sweep: tuple[Path, Path], ray_local: Any, tmp_path: Path
) -> None:
    path, serial_out = serial_sweep
    msgs: list[str] = []
    res = run_sweep(
        load_sweep(path), tmp_path / "ray", runner="ray", cpus_per_trial=1, progress=False,
        log=msgs.append,
    )  # fmt: skip
    assert res.exit_code == 0, msgs
    assert sorted(res.done) == ["seed=0_wind=constant", "seed=1_wind=constant"]
    assert ray_local.is_initialized()  # a Ray started by the caller is left running
    for name in res.done:
        assert f"{name}: running" in msgs
        _same_runs(serial_out / "trials" / name, tmp_path / "ray" / "trials" / name)


def _interrupt_when(path: Path, stop: threading.Event) -> None:
    """SIGINT to this process as soon as ``path`` exists (a trial's first checkpoint)."""
    while not stop.wait(0.005):
        if path.exists():
            os.kill(os.getpid(), signal.SIGINT)
            return


def test_ctrl_c_on_ray_checkpoints_the_running_trials(ray_local: Any, tmp_path: Path) -> None:
    """Ctrl-C of the driver cancels the Ray tasks, whose training loops checkpoint and stop;
    the rerun resumes them to the Q tables of uninterrupted runs."""
    base = {**TINY, "train": {**TINY["train"], "budget_decisions": 20_000}}
    path = write_sweep(tmp_path / "in", {"axes": {"seed": [0, 1]}}, base=base)
    out = tmp_path / "out"
    stop = threading.Event()
    first = out / "trials" / "seed=0" / "checkpoint.npz"
    watcher = threading.Thread(target=_interrupt_when, args=(first, stop))
    watcher.start()
    msgs: list[str] = []
    try:
        res = run_sweep(load_sweep(path), out, runner="ray", progress=False, log=msgs.append)
    finally:
        stop.set()
        watcher.join()
    assert res.exit_code == 130, msgs
    assert sorted(res.interrupted) == ["seed=0", "seed=1"]
    assert json.loads((first.parent / "status.json").read_text())["status"] == "interrupted"
    res = run_sweep(load_sweep(path), out, runner="ray", progress=False, log=msgs.append)
    assert sorted(res.done) == ["seed=0", "seed=1"], msgs
    assert "seed=0: resumed" in " ".join(msgs)
    for t in load_sweep(path).trials:
        ref_state, _ = Trainer(t.config).train()
        np.testing.assert_array_equal(load_q_table(out / "trials" / t.name)[0], ref_state.q)


def test_failed_trial_does_not_stop_the_others(tmp_path: Path) -> None:
    path = write_sweep(tmp_path / "in", {"axes": {"seed": [0, 1]}, "evaluate": True})
    calls: list[str] = []

    def evaluator(run_dir: Path) -> dict[str, Any]:
        calls.append(run_dir.name)
        if run_dir.name == "seed=0":
            raise ValueError("no test episodes today")
        return {"distance_median_m": 1.0}

    msgs: list[str] = []
    out = tmp_path / "out"
    res = run_sweep(
        load_sweep(path), out, runner="serial", progress=False, evaluator=evaluator,
        log=msgs.append,
    )  # fmt: skip
    assert calls == ["seed=0", "seed=1"]
    assert res.failed == {"seed=0": "no test episodes today"}
    assert res.done == ["seed=1"]
    assert res.exit_code == 1
    assert "seed=0: failed (no test episodes today)" in msgs
    assert "ValueError: no test episodes today" in (out / "errors" / "seed=0.txt").read_text()
    assert read_manifest(out)["states"]["seed=0"] == {
        "state": "failed", "error": "no test episodes today"
    }  # fmt: skip
    calls.clear()
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False, evaluator=evaluator)
    assert calls == ["seed=0"]  # the evaluated trial is skipped, the failed one tried again
    assert res.skipped == ["seed=1"]


def test_killed_sweep_resumes_the_interrupted_trial(tmp_path: Path) -> None:
    """SIGKILL in the middle of the second trial (after its third metrics part); the rerun
    skips the first and resumes the second, which ends as an uninterrupted run."""
    base = {**TINY, "train": {**TINY["train"], "budget_decisions": 800}}
    trials = [
        {"name": "a", "seed": 1, "train": {"checkpoint_every_episodes": 1000}},  # one part
        {"name": "b", "seed": 2},  # a part every 4 episodes
    ]
    path = write_sweep(tmp_path / "in", {"mode": "list", "trial": trials}, base=base)
    out = tmp_path / "out"
    cli = [*cli_killed_after_metrics(2), "sweep", "run"]
    p1 = subprocess.run([*cli, str(path), "--out", str(out), "--serial", "--no-progress"],
                        capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p1.returncode == -signal.SIGKILL, p1.stderr
    assert "a: done" in p1.stderr
    b = out / "trials" / "b"
    assert (b / "checkpoint.npz").exists()
    assert not (b / "q_table.npz").exists()
    a_mtime = (out / "trials" / "a" / "q_table.npz").stat().st_mtime_ns

    msgs: list[str] = []
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False, log=msgs.append)
    assert res.skipped == ["a"]
    assert res.done == ["b"]
    assert any(m.startswith("b: resumed (from the checkpoint at ") for m in msgs), msgs
    assert (out / "trials" / "a" / "q_table.npz").stat().st_mtime_ns == a_mtime
    ref_state, ref_metrics = Trainer(load_sweep(path).trials[1].config).train()
    q, visits = load_q_table(b)
    np.testing.assert_array_equal(q, ref_state.q)
    np.testing.assert_array_equal(visits, ref_state.visits)
    m = load_metrics(b)
    for k in ref_metrics:
        np.testing.assert_array_equal(m[k], ref_metrics[k], err_msg=k)
    # the report of a list-mode sweep groups the curves by the [[trial]] tables
    columns, rows = sweep_table(out)
    assert columns[:2] == ["trial", "listed"]
    assert [r["listed"] for r in rows] == ["a", "b"]
    files = write_sweep_report(out, tmp_path / "report")
    assert [k for k in files if k.startswith("learning_curves")] == ["learning_curves_trial"]


def test_report_has_a_row_per_trial(serial_sweep: tuple[Path, Path], tmp_path: Path) -> None:
    _, out = serial_sweep
    columns, rows = sweep_table(out)
    assert columns == ["trial", "seed", "wind", "state", "status", *TRAIN_COLUMNS, *SPEED_COLUMNS]
    assert [r["trial"] for r in rows] == ["seed=0_wind=constant", "seed=1_wind=constant"]
    assert [r["seed"] for r in rows] == [0, 1]
    assert all(r["decisions"] == TINY["train"]["budget_decisions"] for r in rows)
    summary = json.loads((out / "trials" / "seed=1_wind=constant" / "summary.json").read_text())
    assert rows[1]["final_mean_distance_m"] == summary["final_mean_distance_m"]

    dest = tmp_path / "report"
    res = CliRunner().invoke(app, ["sweep", "report", str(out), "--out", str(dest)])
    assert res.exit_code == 0, res.output
    with open(dest / "trials.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == columns
    assert [r["trial"] for r in table] == [r["trial"] for r in rows]
    assert float(table[1]["final_mean_distance_m"]) == pytest.approx(
        summary["final_mean_distance_m"]
    )
    md = (dest / "report.md").read_text()
    assert "| trial | seed | wind | state |" in md
    assert "| seed=1_wind=constant | 1 | constant | done |" in md
    assert (dest / "figures" / "learning_curves_wind.png").stat().st_size > 0
    again = CliRunner().invoke(app, ["sweep", "report", str(out), "--out", str(dest)])
    assert again.exit_code == 2
    assert "--overwrite" in again.output
    files = write_sweep_report(out, tmp_path / "seeds", group_by="seed")
    assert "learning_curves_seed" in files


def test_evaluation_columns(tmp_path: Path) -> None:
    """``evaluate = true`` with the standard evaluation: its numbers are in the table."""
    path = write_sweep(tmp_path / "in", {"axes": {"seed": [3]}, "evaluate": True})
    from kitetow.analysis.sweep import evaluate_trial

    out = tmp_path / "out"
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False,
                    evaluator=evaluate_trial)  # fmt: skip
    assert res.done == ["seed=3"]
    columns, rows = sweep_table(out)
    assert columns[-len(EVAL_COLUMNS) :] == [f"eval_{c}" for c in EVAL_COLUMNS]
    ev = json.loads((out / "trials" / "seed=3" / "eval" / "summary.json").read_text())["learned"]
    assert rows[0]["eval_episodes"] == TINY["evaluate"]["episodes"]
    assert rows[0]["eval_distance_median_m"] == ev["distance_median_m"]
    # the manoeuvre columns are those of the learned policy's evaluation file
    import xarray as xr

    from kitetow.analysis.policy import Records, manoeuvre_summary, periodic_start

    with xr.open_dataset(out / "trials" / "seed=3" / "eval" / "learned.nc") as ds:
        rec = Records.from_dataset(ds.load())
    t_min = periodic_start(rec)
    assert 4.9 < t_min < 5.5  # the second half of the 10 s test episodes
    man = manoeuvre_summary(rec, t_min=t_min)
    for key, value in man.items():
        assert rows[0][f"eval_{key}"] == pytest.approx(value, nan_ok=True)
    assert 6.0 <= rows[0]["eval_alpha_mean_deg"] <= 20.0
    assert 0.0 <= rows[0]["eval_fraction_max_alpha"] <= 1.0


def test_ctrl_c_checkpoints_and_the_rerun_finishes(tmp_path: Path) -> None:
    """SIGINT while the first trial trains (sent once its first checkpoint is on disk): the
    trial checkpoints and the sweep stops; the rerun resumes it to the uninterrupted result."""
    base = {**TINY, "train": {**TINY["train"], "budget_decisions": 8000}}
    path = write_sweep(tmp_path / "in", {"axes": {"seed": [0, 1]}}, base=base)
    out = tmp_path / "out"
    status = out / "trials" / "seed=0" / "status.json"
    stop = threading.Event()
    watcher = threading.Thread(
        target=_interrupt_when, args=(status.with_name("checkpoint.npz"), stop)
    )
    watcher.start()
    try:
        res = run_sweep(load_sweep(path), out, runner="serial", progress=False)
    finally:
        stop.set()
        watcher.join()
    assert res.exit_code == 130
    assert res.interrupted == ["seed=0", "seed=1"]
    assert json.loads(status.read_text())["status"] == "interrupted"
    assert read_manifest(out)["states"]["seed=0"]["state"] == "interrupted"
    assert not (out / "trials" / "seed=1").exists()  # never started
    msgs: list[str] = []
    res = run_sweep(load_sweep(path), out, runner="serial", progress=False, log=msgs.append)
    assert res.done == ["seed=0", "seed=1"]
    assert any(m.startswith("seed=0: resumed") for m in msgs)
    ref_state, _ = Trainer(load_sweep(path).trials[0].config).train()
    np.testing.assert_array_equal(load_q_table(out / "trials" / "seed=0")[0], ref_state.q)
