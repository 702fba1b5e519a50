"""Run-level evaluation: snapshots and their selection, the distilled table, cached files."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from kitetow.analysis.evaluation import (
    EvalSettings,
    SnapshotTrainer,
    eval_path,
    evaluate_run,
    learned_q,
    load_run_distilled,
    select_snapshot,
    snapshot_paths,
)
from kitetow.config import Config
from kitetow.runs import create_run, load_q_table, train_run


def _run(tmp_path: Path) -> Path:
    data = Config().model_dump(mode="json")
    data["episode"]["duration"] = 10.0
    data["initial"]["alpha0_deg"] = "random"
    data["initial"]["psi0_deg"] = "random"
    data["train"]["budget_decisions"] = 3000
    data["train"]["chunk_decisions"] = 200
    cfg = Config.model_validate(data)
    run = create_run(cfg, tmp_path / "run", command=["test"])
    trainer = SnapshotTrainer(cfg, None, run / "snapshots", start=1500, every=500)
    assert train_run(run, progress=False, trainer=trainer).status == "complete"
    return run


def test_snapshots_selection_and_policies(tmp_path: Path) -> None:
    run = _run(tmp_path)
    snaps = snapshot_paths(run)
    decisions = [int(p.stem[2:]) for p in snaps]
    assert len(snaps) == 3  # after 1500, 2000 and 2500 decisions (the final table is apart)
    assert all(1500 <= d < 3000 for d in decisions)
    assert decisions == sorted(decisions)
    q_final, _ = load_q_table(run)
    np.testing.assert_array_equal(learned_q(run), q_final)  # no selection yet
    val = EvalSettings(episodes=2, duration=5.0, seed=7)
    sel = select_snapshot(run, val)
    assert [c["snapshot"] for c in sel["candidates"]][-1] == "final"
    best = min(sel["candidates"], key=lambda c: (c["crashes"], -c["distance_median_m"]))
    assert sel["selected"] == best["snapshot"]
    assert (run / "q_selected.npz").exists()
    # a second round: the 2 best of the first, flown on other episodes, decide
    again = EvalSettings(episodes=3, duration=5.0, seed=8)
    sel2 = select_snapshot(run, val, finalists=2, final_settings=again)
    rows = sel2["candidates"]
    assert [r["crashes"] for r in rows] == [r["crashes"] for r in sel["candidates"]]
    fin = [r for r in rows if "final_round" in r]
    assert len(fin) == 2
    assert sel2["final_round_episodes"] == 3
    first = sorted(rows, key=lambda c: (c["crashes"], -c["distance_median_m"]))[:2]
    assert {r["snapshot"] for r in fin} == {r["snapshot"] for r in first}
    win = min(fin, key=lambda c: (c["crashes"] + c["final_round"]["crashes"],
                                  -c["final_round"]["distance_median_m"]))  # fmt: skip
    assert sel2["selected"] == win["snapshot"]

    settings = EvalSettings(episodes=2, duration=5.0, seed=1, switch_time=2.0)
    out = evaluate_run(run, ("learned", "distilled", "mixed", "random", "fixed"), settings)
    assert set(out) == {"learned", "distilled", "mixed", "random", "fixed"}
    assert load_run_distilled(run) is not None
    for name in out:
        assert eval_path(run, name).exists()
    np.testing.assert_array_equal(out["learned"]["x0"].values, out["fixed"]["x0"].values)
    # a second call reuses the files (same settings and tables)
    mtime = eval_path(run, "learned").stat().st_mtime_ns
    again = evaluate_run(run, ("learned", str(run / "distilled.csv")), settings)
    assert eval_path(run, "learned").stat().st_mtime_ns == mtime
    assert "distilled" in again  # the CSV table, named after its file stem
    with pytest.raises(ValueError, match="no such file"):
        evaluate_run(run, ("best",), settings)
    _check_q_file_messages(run, settings)


def _check_q_file_messages(run: Path, settings: EvalSettings) -> None:
    """A bad Q table file is named with where it came from: the configuration key, or the
    command-line option of ``kitetow evaluate``."""
    from typer.testing import CliRunner

    from kitetow.cli import app
    from kitetow.rl.sarsa import load_q

    bad = run.parent / "bad.npy"
    np.save(bad, np.zeros((10, 9)))
    nan = run.parent / "nan.npy"
    np.save(nan, np.full((792, 9), np.nan))
    shape = re.escape(f"sarsa.q_init_path = {str(bad)!r}: Q table has shape (10, 9), expected "
                      "(792, 9)")  # fmt: skip
    with pytest.raises(ValueError, match=shape):
        load_q(bad, 792, 9)
    with pytest.raises(ValueError, match=re.escape(f"--policy {str(nan)!r}: Q table has non-fin")):
        load_q(nan, 792, 9, source="--policy")
    with pytest.raises(ValueError, match=re.escape(f"policy = {str(bad)!r}: Q table has shape")):
        evaluate_run(run, (str(bad),), settings)
    res = CliRunner().invoke(app, ["evaluate", str(run), "-p", str(bad), "--no-progress"])
    assert res.exit_code == 2
    text = " ".join(res.output.split())  # rich wraps long lines
    assert f"--policy {str(bad)!r}: Q table has shape (10, 9), expected (792, 9)" in text
    assert "q_init_path" not in text
