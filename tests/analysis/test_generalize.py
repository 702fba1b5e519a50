"""Policies flown in other winds (``kitetow evaluate --wind``) and the generalization matrix."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from kitetow.analysis import generalize
from kitetow.analysis.evaluation import (
    EVAL_WIND_FILE,
    OWN_WIND,
    EvalSettings,
    _matches,
    evaluate_run,
    learned_q,
)
from kitetow.analysis.generalize import MATRIX_COLUMNS, generalization_matrix
from kitetow.cli import app
from kitetow.config import ConfigError, parse_config
from kitetow.config.wind_spec import WindSpec
from kitetow.rl.evaluate import Policy, load_evaluation
from kitetow.runs import create_run, load_run_config, train_run
from kitetow.wind import LinearWind, make_wind
from tests.sweep.conftest import TINY

#: The tiny gridded flow of the tests (a Couette flow).
FLOW = Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"
#: Two test episodes of 10 s (the tiny runs' evaluate section).
SETTINGS = EvalSettings(episodes=2, duration=10.0, seed=3)


def _train(folder: Path, **sections: object) -> Path:
    run = create_run(parse_config({**TINY, **sections}), folder, command=["test"])
    assert train_run(run, progress=False).status == "complete"
    return run


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two tiny runs: one trained in the default constant wind, one in a linear shear."""
    root = tmp_path_factory.mktemp("gen")
    return [
        _train(root / "calm"),
        _train(root / "shear", seed=8, wind={"kind": "linear", "v_ground": 9.0}),
    ]


def _cli(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, [*args, "--no-progress"])
    return res.exit_code, res.output


def _assert_same_flights(a: xr.Dataset, b: xr.Dataset) -> None:
    """Every variable and coordinate equal bit for bit."""
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_own_wind_through_wind_equals_the_plain_evaluation(
    runs: list[Path], tmp_path: Path
) -> None:
    run = runs[0]
    args = ["evaluate", str(run), "--episodes", "2", "--length", "10"]
    code, text = _cli(*args)
    assert code == 0, text
    plain = load_evaluation(run / "eval" / "learned.nc")
    assert plain.attrs["wind_name"] == OWN_WIND
    # the run's own wind, as its config.toml and as the kind with its defaults
    for spec, out in ((str(run / "config.toml"), "a"), ("constant", "b")):
        code, text = _cli(*args, "--wind", spec, "--out", str(tmp_path / out))
        assert code == 0, text
        again = load_evaluation(tmp_path / out / "learned.nc")
        _assert_same_flights(plain, again)
        for key in ("wind_json", "wind_config_json", "config_sha256", "seed", "q_sha256"):
            assert again.attrs[key] == plain.attrs[key], key
    assert load_evaluation(tmp_path / "a" / "learned.nc").attrs["wind_name"] == "calm"
    record = json.loads((tmp_path / "b" / EVAL_WIND_FILE).read_text())
    assert record["run"] == str(run.resolve())
    assert record["wind"]["kind"] == "constant"


def test_another_wind_flies_the_same_episodes_and_is_stored_apart(
    runs: list[Path], tmp_path: Path
) -> None:
    run = runs[0]
    own = evaluate_run(run, ["learned"], SETTINGS)["learned"]
    stamp = (run / "eval" / "learned.nc").stat().st_mtime_ns
    out = tmp_path / "linear"
    spec = WindSpec.parse("linear")
    other = evaluate_run(run, ["learned"], SETTINGS, test_wind=spec, eval_dir=out)["learned"]
    assert (run / "eval" / "learned.nc").stat().st_mtime_ns == stamp  # RUN/eval untouched
    np.testing.assert_array_equal(own["x0"].values, other["x0"].values)  # same episodes
    assert not np.array_equal(own["distance"].values, other["distance"].values)
    assert other.attrs["wind_name"] == "linear"
    assert json.loads(other.attrs["wind_config_json"])["kind"] == "linear"
    assert json.loads(other.attrs["wind_json"])["kind"] == "linear"
    assert json.loads((out / "summary.json").read_text())["learned"]["episodes"] == 2
    # the same call reuses the file; a file made in another wind is never reused
    stamp = (out / "learned.nc").stat().st_mtime_ns
    evaluate_run(run, ["learned"], SETTINGS, test_wind=spec, eval_dir=out)
    assert (out / "learned.nc").stat().st_mtime_ns == stamp
    cfg = load_run_config(run)
    pol = Policy.learned(learned_q(run))
    assert _matches(own, pol, SETTINGS, cfg, make_wind(cfg.wind))
    assert not _matches(own, pol, SETTINGS, cfg, LinearWind())
    # the folder belongs to the run in wind 'linear': another wind is refused
    with pytest.raises(ValueError, match=r"holds the evaluation of run .* in wind 'linear'"):
        evaluate_run(run, ["learned"], SETTINGS, test_wind=WindSpec.parse("log"), eval_dir=out)
    with pytest.raises(ValueError, match="needs its own folder"):
        evaluate_run(run, ["learned"], SETTINGS, test_wind=spec)
    with pytest.raises(ValueError, match="the run's own evaluation folder"):
        evaluate_run(run, ["learned"], SETTINGS, test_wind=spec, eval_dir=run / "eval")


def test_a_gridded_wind_from_a_file_beside_its_flow(runs: list[Path], tmp_path: Path) -> None:
    """The mean profile of a gridded flow named by a relative path in a wind file."""
    (tmp_path / "winds").mkdir()
    shutil.copy(FLOW, tmp_path / "winds" / "flow.nc")
    spec_file = tmp_path / "winds" / "couette-mean.toml"
    spec_file.write_text("[wind]\nkind = 'gridded'\npath = 'flow.nc'\nfrozen_mean = true\n")
    out = tmp_path / "out"
    code, text = _cli(
        "evaluate", str(runs[0]), "--episodes", "2", "--wind", str(spec_file), "--out", str(out)
    )
    assert code == 0, text
    ds = load_evaluation(out / "learned.nc")
    assert ds.attrs["wind_name"] == "couette-mean"
    described = json.loads(ds.attrs["wind_json"])
    assert described["kind"] == "gridded"
    assert described["frozen_mean"] is True
    section = json.loads(ds.attrs["wind_config_json"])
    assert section["path"] == str(tmp_path / "winds" / "flow.nc")
    assert section["z_max"] == 50.0  # "tether": the run's tether length


def test_wind_spec_files_are_validated_as_a_wind_section(tmp_path: Path) -> None:
    cfg = parse_config(TINY)
    (tmp_path / "sub").mkdir()
    good = tmp_path / "sub" / "w.toml"
    good.write_text("[wind]\nkind = 'gridded'\npath = 'flow.nc'\nz_max = 'tether'\n")
    spec = WindSpec.parse(str(good))
    assert spec.name == "w"
    wind = spec.config_for(cfg.replace(tether={"length": 60.0})).wind
    assert wind.path == tmp_path / "sub" / "flow.nc"  # type: ignore[union-attr]
    assert wind.z_max == 60.0  # type: ignore[union-attr]
    bad = tmp_path / "bad.toml"
    for text, fragment in (
        ("[wind]\nkind = 'constant'\nspeed = 3\n", "bad.toml: wind.speed = 3: unknown key"),
        ("[wind]\nkind = 'log'\nz0 = -1.0\n", "bad.toml: wind.z0 = -1.0: Input should be"),
        ("[wind]\nkind = 'storm'\n", "bad.toml: wind = {'kind': 'storm'}: Input tag 'storm'"),
    ):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=re.escape(fragment)):
            WindSpec.parse(str(bad)).config_for(cfg)
    bad.write_text("[kite]\nmass = 1.0\n")
    with pytest.raises(ConfigError, match=r"bad.toml: no \[wind\] table"):
        WindSpec.parse(str(bad))
    with pytest.raises(ConfigError, match="--wind 'storm': not a wind kind"):
        WindSpec.parse("storm")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def test_matrix_one_row_per_pair_and_resumes(
    runs: list[Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("[wind]\nkind = 'gridded'\npath = 'missing.nc'\n")
    winds = ["linear", str(runs[1] / "config.toml"), str(broken)]
    out = tmp_path / "matrix"
    cli = ["generalize", *map(str, runs), "--out", str(out), "--episodes", "2", "--seed", "3"]
    for w in winds:
        cli += ["--wind", w]
    # Ctrl-C at the third cell: the CLI stops with 130 and keeps the cells already evaluated
    real, calls = generalize.evaluate_run, []

    def interrupted(*args: object, **kw: object) -> object:
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(generalize, "evaluate_run", interrupted)
    code, text = _cli(*cli)
    assert code == 130, text
    assert "the same command continues" in text
    done = sorted(out.glob("cells/*/*/learned.nc"))
    assert len(done) == 2
    stamps = {p: p.stat().st_mtime_ns for p in done}
    monkeypatch.setattr(generalize, "evaluate_run", real)
    # the same command continues: the two cells are reused, the broken wind has no result
    code, text = _cli(*cli)
    assert code == 2, text
    assert "2 of 6 cells have no result" in text
    assert {p: p.stat().st_mtime_ns for p in done} == stamps
    rows = _rows(out / "generalization.csv")
    assert list(rows[0]) == list(MATRIX_COLUMNS)
    assert len(rows) == 6
    assert {(r["train_run"], r["test_wind"]) for r in rows} == {
        (r, w) for r in ("calm", "shear") for w in ("linear", "shear", "broken")
    }
    for r in rows:
        if r["test_wind"] == "broken":
            assert r["error"].startswith("wind 'broken'")
            assert "missing.nc" in r["error"]
            assert r["distance_median_m"] == ""
        else:
            assert r["error"] == ""
            assert r["episodes"] == "2"
            assert r["seed"] == "3"
            assert float(r["distance_q1_m"]) <= float(r["distance_median_m"])
            assert float(r["distance_median_m"]) <= float(r["distance_q3_m"])
            assert int(r["crashes"]) <= 2
            assert float(r["mean_height_m"]) > 0
    same = {(r["train_run"], r["test_wind"]): r["same_wind"] for r in rows}
    assert same[("shear", "shear")] == "True"
    assert same[("calm", "shear")] == "False"
    assert rows[0]["train_wind"].startswith("constant")
    for name in ("generalization.md", "generalization.png", "generalization.pdf"):
        assert (out / name).is_file()
    assert "| calm |" in (out / "generalization.md").read_text()
    # from Python: the same matrix, every cell reused
    res = generalization_matrix(runs, [WindSpec.parse(w) for w in winds], out, episodes=2, seed=3)
    assert len(res.rows) == 6
    assert len(res.failed) == 2
    assert {p: p.stat().st_mtime_ns for p in done} == stamps
    # a cell of the matrix is a folder of kitetow evaluate --wind
    cell = load_evaluation(out / "cells" / "calm" / "linear" / "learned.nc")
    alone = evaluate_run(
        runs[0], ["learned"], EvalSettings(episodes=2, duration=10.0, seed=3),
        test_wind=WindSpec.parse("linear"), eval_dir=tmp_path / "alone",
    )["learned"]  # fmt: skip
    _assert_same_flights(cell, alone)
