"""Smoke test of ``kitetow reproduce`` at the tiny test scale: every step, every file."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kitetow.analysis.reproduce import SCALES, ReproduceError, reproduce, scale_config

ENV = {**os.environ, "COLUMNS": "200", "MPLBACKEND": "Agg"}
FIGURES = ("learning_curve", "flight", "timeseries", "visit_map", "distilled_rule", "distances",
           "occupancy", "wind")  # fmt: skip


def test_scales_and_configuration() -> None:
    assert set(SCALES) == {"smoke", "quick", "paper"}
    paper = SCALES["paper"]
    assert paper.budget == 600_000_000
    assert paper.n_envs == 1
    assert paper.eval_episodes == 166
    cfg = scale_config(SCALES["quick"], {"kind": "constant", "velocity": [12.0, 0.0, 0.0]})
    assert cfg.initial.alpha0_deg == "random"
    assert cfg.episode.duration == 350.0
    assert scale_config(paper, {"kind": "constant"}).initial.alpha0_deg == 20.0
    with pytest.raises(ReproduceError, match="--scale 'huge'"):
        reproduce("unused", "huge")
    with pytest.raises(ReproduceError, match="--wind 'storm'"):
        reproduce("unused", "smoke", "storm")


@pytest.mark.slow
def test_reproduce_smoke_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "r"
    r = subprocess.run(
        [sys.executable, "-m", "kitetow.cli", "reproduce", "--scale", "smoke", "--out", str(out),
         "--no-progress"],
        capture_output=True, text=True, check=False, cwd=tmp_path, env=ENV,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "median distance: learned" in r.stderr
    res = json.loads((out / "results.json").read_text())
    assert set(res["evaluation"]) == {"learned", "distilled", "mixed", "fixed", "random"}
    assert res["training"]["decisions"] > 0
    assert res["scale"] == "smoke"
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").stat().st_size > 5_000, name
        assert (out / "figures" / f"{name}.pdf").exists()
    for name in res["evaluation"]:
        assert (out / "run" / "eval" / f"{name}.nc").exists()
    sel = json.loads((out / "run" / "selection.json").read_text())
    assert len(sel["candidates"]) > 1  # snapshots from 50% of the budget on, and the final
    assert sel["candidates"][-1]["snapshot"] == "final"
    assert res["selection"]["selected"] == sel["selected"]
    assert "target psi" in (out / "run" / "distilled.toml").read_text()
    assert (out / "run" / "distilled.csv").read_text().startswith("beta_lo_deg")
    md = (out / "report.md").read_text()
    assert "| quantity | this run | paper |" in md
    assert "figures/flight.png" in md
    html = (out / "report.html").read_text()
    png = (out / "figures" / "distances.png").read_bytes()
    assert base64.b64encode(png).decode()[:100] in html
    # a second run reuses the training run and the evaluations
    r2 = subprocess.run(
        [sys.executable, "-m", "kitetow.cli", "evaluate", str(out / "run"), "-p", "learned",
         "-p", "fixed", "--episodes", "4", "--length", "60", "--no-progress"],
        capture_output=True, text=True, check=False, cwd=tmp_path, env=ENV,
    )  # fmt: skip
    assert r2.returncode == 0, r2.stderr
    assert "learned" in r2.stdout
    r3 = subprocess.run(
        [sys.executable, "-m", "kitetow.cli", "distill", str(out / "run"), "--method", "mode"],
        capture_output=True, text=True, check=False, cwd=tmp_path, env=ENV,
    )  # fmt: skip
    assert r3.returncode == 0, r3.stderr
    assert "Keep the attack angle" in r3.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "kitetow.cli", "evaluate", str(tmp_path / "nothing")],
        capture_output=True, text=True, check=False, cwd=tmp_path, env=ENV,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "not a run directory" in bad.stderr
