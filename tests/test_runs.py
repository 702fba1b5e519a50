"""Run directories: files, checkpoints, SIGTERM/Ctrl-C, and resume after SIGKILL."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kitetow.config import Config, dump_config, load_config
from kitetow.rl.trainer import Trainer
from kitetow.runs import (
    RunError,
    create_run,
    learning_curve_figure,
    load_metrics,
    load_q_table,
    train_run,
)
from tests.conftest import cli_killed_after_metrics


def _config() -> Config:
    data = Config().model_dump()
    data["seed"] = 7
    data["episode"]["duration"] = 10.0
    data["sarsa"]["eps0"] = 0.2
    data["train"].update(
        budget_decisions=4000, chunk_episodes=5, chunk_decisions=400, checkpoint_every_episodes=15
    )
    return Config.model_validate(data)


@pytest.fixture(scope="module")
def reference() -> tuple[Trainer, Any, dict[str, np.ndarray]]:
    tr = Trainer(_config())
    state, metrics = tr.train()
    return tr, state, metrics


def test_run_directory_contents(tmp_path: Path, reference: Any) -> None:
    tr, ref_state, ref_metrics = reference
    run = create_run(tr.config, tmp_path / "run", command=["test"])
    res = train_run(run, progress=False, trainer=tr)
    assert res.status == "complete"
    assert res.exit_code == 0
    assert res.decisions == 4000
    assert load_config(run / "config.toml") == tr.config
    meta = json.loads((run / "meta.json").read_text())
    assert meta["seed"] == 7
    assert {"numpy", "numba", "python"} <= set(meta["versions"])
    assert "commit" in meta["git"]
    assert json.loads((run / "status.json").read_text())["status"] == "complete"
    q, visits = load_q_table(run)
    np.testing.assert_array_equal(q, ref_state.q)
    np.testing.assert_array_equal(visits, ref_state.visits)
    q_csv = np.loadtxt(run / "q_table.csv", delimiter=",")
    assert q_csv.shape == (792, 9)
    np.testing.assert_allclose(q_csv, q, rtol=1e-9)
    assert np.loadtxt(run / "visits.csv", delimiter=",").sum() == 4000
    m = load_metrics(run)
    for k in ref_metrics:
        np.testing.assert_array_equal(m[k], ref_metrics[k], err_msg=k)
    assert len(list((run / "metrics").glob("part_*.npz"))) >= 3
    summary = json.loads((run / "summary.json").read_text())
    assert summary["episodes"] == ref_state.episodes
    assert not list(run.rglob("*.tmp"))
    with pytest.raises(RunError, match="already holds a run"):
        create_run(tr.config, run)


def test_sigterm_checkpoints_and_resume_is_exact(tmp_path: Path, reference: Any) -> None:
    tr, ref_state, ref_metrics = reference
    run = create_run(tr.config, tmp_path / "run")

    class Interrupting(Trainer):
        calls = 0

        def run_chunk(self, *args: Any, **kwargs: Any) -> Any:
            out = super().run_chunk(*args, **kwargs)
            type(self).calls += 1
            if type(self).calls == 4:
                os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` or a scheduler would
            return out

    msgs: list[str] = []
    res = train_run(run, progress=False, trainer=Interrupting(tr.config), log=msgs.append)
    assert res.status == "interrupted"
    assert res.exit_code == 130
    assert 0 < res.decisions < 4000
    assert json.loads((run / "status.json").read_text())["status"] == "interrupted"
    assert msgs[-1].endswith(f"decisions; continue with: kitetow train --resume {run}")
    hint = re.escape(f"has a checkpoint; continue it with: kitetow train --resume {run}")
    with pytest.raises(RunError, match=hint):
        train_run(run, progress=False, trainer=tr)
    res2 = train_run(run, resume=True, progress=False, trainer=tr)
    assert res2.status == "complete"
    q, _ = load_q_table(run)
    np.testing.assert_array_equal(q, ref_state.q)
    np.testing.assert_array_equal(load_metrics(run)["return"], ref_metrics["return"])


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_same_q_table(tmp_path: Path, reference: Any) -> None:
    """``kitetow train`` SIGKILLed between a metrics part and its checkpoint, then
    ``kitetow train --resume``: the same Q table and metrics as an uninterrupted run."""
    tr, ref_state, ref_metrics = reference
    cfg_file = tmp_path / "small.toml"
    dump_config(tr.config, cfg_file)
    run = tmp_path / "run"
    cli = [sys.executable, "-c", "from kitetow.cli import main; main()", "train"]
    killed = [*cli_killed_after_metrics(2), "train"]
    p1 = subprocess.run([*killed, "--config", str(cfg_file), "--out", str(run), "--no-progress"],
                        capture_output=True, text=True, timeout=900)  # fmt: skip
    assert p1.returncode == -signal.SIGKILL, p1.stderr
    parts = sorted(p.name for p in (run / "metrics").glob("part_*.npz"))
    assert parts == ["part_00000.npz", "part_00001.npz", "part_00002.npz"]  # part 2 is orphaned
    assert not (run / "q_table.npz").exists()
    p2 = subprocess.run([*cli, "--resume", str(run), "--no-progress"], capture_output=True,
                        text=True, timeout=900)  # fmt: skip
    assert p2.returncode == 0, p2.stderr
    q, visits = load_q_table(run)
    np.testing.assert_array_equal(q, ref_state.q)
    np.testing.assert_array_equal(visits, ref_state.visits)
    m = load_metrics(run)
    for k in ref_metrics:
        np.testing.assert_array_equal(m[k], ref_metrics[k], err_msg=k)


def test_learning_curve_png_of_a_run(tmp_path: Path, reference: Any) -> None:
    """The run's learning curve is a PNG of its metrics, written where it is asked for."""
    tr, _, ref_metrics = reference
    run = create_run(tr.config, tmp_path / "run")
    train_run(run, progress=False, trainer=tr)
    out = learning_curve_figure(run, tmp_path / "figs" / "curve.png", window=3)
    assert out == tmp_path / "figs" / "curve.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ref_metrics["distance"].size > 3


def test_messages_name_the_command_that_resumes(tmp_path: Path, reference: Any) -> None:
    """A run started by another command (kitetow reproduce) names that command when it is
    interrupted or when a checkpoint blocks a fresh start."""
    tr, _, _ = reference
    run = create_run(tr.config, tmp_path / "run")
    cmd = f"kitetow reproduce --scale smoke --out {tmp_path}"

    class Interrupting(Trainer):
        def run_chunk(self, *args: Any, **kwargs: Any) -> Any:
            out = super().run_chunk(*args, **kwargs)
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C
            return out

    msgs: list[str] = []
    res = train_run(
        run, progress=False, trainer=Interrupting(tr.config), log=msgs.append,
        resume_command=cmd,
    )  # fmt: skip
    assert res.status == "interrupted"
    assert msgs[-1].startswith("interrupted by SIGINT at ")
    assert msgs[-1].endswith(f"; continue with: {cmd}")
    assert "kitetow train" not in msgs[-1]
    with pytest.raises(RunError, match=re.escape(f"has a checkpoint; continue it with: {cmd}")):
        train_run(run, progress=False, trainer=tr, resume_command=cmd)
    hint = re.escape(f"already holds a run; continue it with: kitetow train --resume {run}")
    with pytest.raises(RunError, match=hint):
        create_run(tr.config, run)
