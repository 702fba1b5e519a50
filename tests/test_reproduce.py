"""Smoke test of ``kitetow reproduce`` at the tiny test scale: every step, every file."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kitetow.analysis.reproduce import (
    SCALES,
    ReproduceError,
    reproduce,
    reproduce_command,
    scale_config,
)
from kitetow.config import Config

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
    # the scales differ from the paper's defaults only where they say so
    quick, smoke = SCALES["quick"], SCALES["smoke"]
    assert (quick.budget, quick.n_envs, quick.eval_episodes, quick.wind) == (
        6_000_000, 2, 50, "linear")  # fmt: skip
    assert (quick.finalists, quick.finalist_episodes) == (3, 50)
    # the learning rate's visit scale follows the budget at quick scale, the paper's at paper
    assert cfg.sarsa.lr_n0 == pytest.approx(1e4 * 6e6 / 6e8)
    assert scale_config(paper, {"kind": "constant"}).sarsa.lr_n0 == Config().sarsa.lr_n0 == 1e4
    assert paper.finalists == 0
    assert quick.train_duration == paper.train_duration == 350.0
    assert (smoke.budget, smoke.eval_episodes, smoke.eval_duration) == (20_000, 4, 60.0)
    assert smoke.select_snapshots
    assert quick.select_snapshots
    assert not paper.select_snapshots
    assert list(SCALES) == ["smoke", "quick", "paper"]


def test_scale_budget_follows_the_kernel_the_wind_runs_in() -> None:
    quick, paper = SCALES["quick"], SCALES["paper"]
    # winds the batch kernel vectorises get 5x the decisions and 32 environments at quick
    for kind in ("linear", "constant"):
        fast = quick.for_wind(kind)
        assert (fast.budget, fast.n_envs) == (30_000_000, 32)
        cfg = scale_config(fast, {"kind": kind})
        assert cfg.train.budget_decisions == 30_000_000
        assert cfg.train.n_envs == 32
        # n0 and the epsilon schedule follow the budget actually trained
        assert cfg.sarsa.lr_n0 == pytest.approx(1e4 * 3e7 / 6e8)
    for kind in ("lognoise", "gridded", "synthetic"):
        assert quick.for_wind(kind) == quick
    # the paper's scale is one environment and 6e8 decisions in every wind
    assert paper.for_wind("linear") == paper
    assert paper.for_wind("linear", n_envs=32).n_envs == 32
    assert paper.for_wind("linear", n_envs=32).budget == 600_000_000
    assert quick.for_wind("lognoise", n_envs=8).budget == 6_000_000
    assert SCALES["smoke"].for_wind("linear").budget == 40_000
    with pytest.raises(ReproduceError, match="--n-envs 0"):
        quick.for_wind("linear", n_envs=0)


def test_report_verdict_and_wind_caveat() -> None:
    from kitetow.analysis.reproduce import _verdict, _wind_caveat

    ok = {"distance_mean_m": 6700.0, "crashes": 0, "episodes": 50}
    assert _verdict(ok, 240.0).startswith("**The kite learned to fly**")
    assert "1 of 50 test episodes crashed" in _verdict({**ok, "crashes": 1}, 240.0)
    assert "did not learn" in _verdict({**ok, "distance_mean_m": 400.0}, 240.0)
    assert _wind_caveat("couette") == ""
    assert "nothing rewards height" in _wind_caveat("constant")
    assert "sheared" in _wind_caveat("lognoise")


def test_report_says_how_much_the_snapshots_differed() -> None:
    from kitetow.analysis.reproduce import _selection_spread

    cands = [{"snapshot": "q_1", "crashes": 3}, {"snapshot": "q_2", "crashes": 0},
             {"snapshot": "final", "crashes": 1}]  # fmt: skip
    text = _selection_spread({"candidates": cands, "validation_episodes": 20})
    assert text == (
        "1 of 3 candidates flew all 20 validation episodes, the worst crashed in 3; "
        "the final table crashed in 1."
    )
    clean = [{**c, "crashes": 0} for c in cands]
    assert _selection_spread({"candidates": clean, "validation_episodes": 20}).startswith(
        "Every candidate flew all 20"
    )
    assert _selection_spread({"candidates": []}) == ""


def test_reproduce_names_its_own_command_to_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert reproduce_command("out/r", "quick", None, 0) == [
        "kitetow", "reproduce", "--scale", "quick", "--out", "out/r"]  # fmt: skip
    assert reproduce_command("o", "paper", "couette", 3)[-4:] == ["--wind", "couette", "--seed",
                                                                 "3"]  # fmt: skip
    assert reproduce_command("o", "paper", "linear", 0, 32)[-4:] == ["--wind", "linear",
                                                                    "--n-envs", "32"]  # fmt: skip
    import kitetow.runs
    from kitetow.runs import RunResult

    seen: dict[str, object] = {}

    def interrupted(run_dir: Path, **kwargs: object) -> RunResult:
        seen.update(kwargs)
        return RunResult(Path(run_dir), "interrupted", 1, 10, 0.1)

    monkeypatch.setattr(kitetow.runs, "train_run", interrupted)
    out = tmp_path / "my out"
    res = reproduce(out, "smoke", progress=False)
    assert res["status"] == "interrupted"
    assert seen["resume_command"] == f"kitetow reproduce --scale smoke --out '{out}'"
    meta = json.loads((out / "run" / "meta.json").read_text())
    assert meta["command"] == ["kitetow", "reproduce", "--scale", "smoke", "--out", str(out)]


def test_cli_names_a_bad_environment_count(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "kitetow.cli", "reproduce", "--scale", "smoke", "--n-envs", "0",
         "--out", str(tmp_path / "r"), "--no-progress"],
        capture_output=True, text=True, check=False, cwd=tmp_path, env=ENV,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "--n-envs 0: expected an integer >= 1" in r.stderr
    assert not (tmp_path / "r" / "run").exists()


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
    # the second round flies the 3 best of the first again, on episodes of another seed
    finalists = [c for c in sel["candidates"] if "final_round" in c]
    assert len(finalists) == min(3, len(sel["candidates"])) == sel["finalists"]
    assert sel["selected"] in {c["snapshot"] for c in finalists}
    assert sel["final_round_seed"] != sel["validation_seed"]
    assert "target psi" in (out / "run" / "distilled.toml").read_text()
    assert (out / "run" / "distilled.csv").read_text().startswith("beta_lo_deg")
    gif = out / "figures" / "flight.gif"
    assert gif.read_bytes()[:6] == b"GIF89a"
    assert 1_000 < gif.stat().st_size < 3_000_000
    assert res["figures"]["animation"] == str(gif)
    assert res["animation"]["frames"] > 1
    assert res["flight_sample_interval_s"] == pytest.approx(0.025)
    md = (out / "report.md").read_text()
    assert "| quantity | this run | paper |" in md
    assert "figures/flight.png" in md
    assert "![Animation of the same flight" in md
    assert "(figures/flight.gif)" in md
    assert "sampled every 0.025 s of physics" in md
    html = (out / "report.html").read_text()
    png = (out / "figures" / "distances.png").read_bytes()
    assert base64.b64encode(png).decode()[:100] in html
    assert "data:image/gif;base64," + base64.b64encode(gif.read_bytes()).decode()[:100] in html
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
