"""Sweep files: trials, names, wind selection, paths, and the errors of bad files."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from kitetow.cli import app
from kitetow.sweep import SweepError, load_sweep, run_sweep
from kitetow.sweep.manifest import check_against, new_manifest
from tests.sweep.conftest import TINY, write_sweep


def test_grid_is_the_cartesian_product(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path,
        {
            "axes": {
                "seed": [0, 1, 2],
                "wind": ["linear", "lognoise"],
                "sarsa": {"algorithm": ["sarsa", "expected_sarsa"]},
            }
        },
    )
    spec = load_sweep(path)
    assert spec.mode == "grid"
    assert len(spec.trials) == 12
    assert spec.keys == ["seed", "wind", "sarsa.algorithm"]
    t = spec.trials[3]
    assert t.name == "seed=0_wind=lognoise_algorithm=expected_sarsa"
    assert t.config.seed == 0
    assert t.config.wind.kind == "lognoise"
    assert t.config.sarsa.algorithm == "expected_sarsa"
    assert t.config.train.budget_decisions == TINY["train"]["budget_decisions"]  # from the base
    assert len({tr.config_sha256 for tr in spec.trials}) == 12


def test_listed_trials_crossed_with_axes_and_wind_tables(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path,
        {
            "mode": "list",
            "trial": [
                {"name": "paper", "sarsa": {"lr_n0": 1e4}},
                {"wind": {"kind": "log", "v_ref": 3.0}, "sarsa.lr0": 0.05},
            ],
            "axes": {"seed": [3, 4]},
        },
        base={**TINY, "wind": {"kind": "constant", "velocity": [10.0, 0.0, 0.0]}},
    )
    spec = load_sweep(path)
    names = [t.name for t in spec.trials]
    assert names == ["paper_seed=3", "paper_seed=4", "trial-1_seed=3", "trial-1_seed=4"]
    assert [t.listed for t in spec.trials] == ["paper", "paper", "trial-1", "trial-1"]
    assert spec.trials[0].config.wind.velocity == (10.0, 0.0, 0.0)  # the base's wind
    log = spec.trials[2].config.wind
    assert (log.kind, log.v_ref, log.z0) == ("log", 3.0, 0.1)  # the base's velocity dropped
    assert spec.trials[2].values == {"wind.kind": "log", "wind.v_ref": 3.0, "sarsa.lr0": 0.05,
                                     "seed": 3}  # fmt: skip


def test_names_fall_back_to_positions_where_labels_collide(tmp_path: Path) -> None:
    winds = [{"kind": "log", "v_ref": 2.0}, {"kind": "log", "v_ref": 3.0}]
    path = write_sweep(tmp_path, {"axes": {"wind": winds, "sarsa.lr0": [0.1, 0.2]}})
    names = [t.name for t in load_sweep(path).trials]
    assert names == ["wind=0_lr0=0.1", "wind=0_lr0=0.2", "wind=1_lr0=0.1", "wind=1_lr0=0.2"]


def test_inline_base_and_paths_relative_to_their_files(tmp_path: Path) -> None:
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "base.toml").write_text("[sarsa]\nq_init_path = 'q.npy'\n")
    (tmp_path / "a.toml").write_text("base = 'cfg/base.toml'\n[axes]\nseed = [1]\n")
    spec = load_sweep(tmp_path / "a.toml")
    assert spec.trials[0].config.sarsa.q_init_path == tmp_path / "cfg" / "q.npy"
    (tmp_path / "b.toml").write_text(
        "mode = 'list'\n[base.train]\nbudget_decisions = 50\n"
        "[[trial]]\nname = 'x'\nsarsa.q_init_path = 'q2.npy'\n"
    )
    spec = load_sweep(tmp_path / "b.toml")
    assert spec.trials[0].config.train.budget_decisions == 50
    assert spec.trials[0].config.sarsa.q_init_path == tmp_path / "q2.npy"


@pytest.mark.parametrize(
    ("sweep", "fragment"),
    [
        ({"axes": {"sarsa": {"lr_n00": [1.0]}}},
         "(trial lr_n00=1): sarsa.lr_n00 = 1.0: unknown key"),
        ({"axes": {"sarsa.lr0": [0.1, 2.0]}},
         "(trial lr0=2): sarsa.lr0 = 2.0: Input should be less than or equal to 1"),
        ({"axes": {"wind": ["linear", "breeze"]}}, "(trial wind=breeze): wind = {'kind': 'breeze'}: Input tag 'breeze'"),
        ({"axes": {"seed": []}}, "axes.seed = []: empty axis; expected a list of at least one"),
        ({"axes": {"seed": 3}}, "axes.seed = 3: expected a list of values"),
        ({"axes": {"seed": [1, 1]}}, "trial 'seed=1': duplicate trial name (trials 0 and 1)"),
        ({"mode": "list", "trial": [{"name": "a", "seed": 1}, {"name": "a", "seed": 2}]},
         "trial 'a': duplicate trial name"),
        ({"mode": "list", "trial": [{"name": "../x", "seed": 1}]},
         "trial[0].name = '../x': expected a name of letters"),
        ({"axes": {"seed.x": [1]}}, "seed.x = 1: seed is a value, not a section"),
        ({"mode": "cartesian", "axes": {"seed": [1]}}, "mode = 'cartesian': expected one of grid"),
        ({"axis": {"seed": [1]}}, "axis = {'seed': [1]}: unknown key; expected one of base"),
        ({"mode": "grid"}, 'axes: missing; mode = "grid" expects an [axes] table'),
        ({"axes": {"seed": [1]}, "evaluate": "yes"}, "evaluate = 'yes': expected true or false"),
    ],
)  # fmt: skip
def test_bad_sweep_files_name_file_key_and_value(
    tmp_path: Path, sweep: dict[str, object], fragment: str
) -> None:
    path = write_sweep(tmp_path, sweep)
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    assert fragment in str(err.value)
    assert str(path) in str(err.value)


def test_bad_base(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text("base = 'nope.toml'\n[axes]\nseed = [1]\n")
    with pytest.raises(SweepError, match=r"base = 'nope.toml': no such file"):
        load_sweep(tmp_path / "s.toml")
    (tmp_path / "bad.toml").write_text("[kite]\nmass = -1.0\n")
    (tmp_path / "s.toml").write_text("base = 'bad.toml'\n[axes]\nseed = [1]\n")
    with pytest.raises(SweepError, match=r"bad.toml: kite.mass = -1.0"):
        load_sweep(tmp_path / "s.toml")


def test_changed_trial_is_named(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, {"axes": {"seed": [0, 1]}})
    manifest = new_manifest(load_sweep(path))
    out = tmp_path / "out"
    grown = write_sweep(tmp_path, {"axes": {"seed": [0, 1, 2]}})
    merged = check_against(load_sweep(grown), manifest, out)  # trials may be added
    assert [t["name"] for t in merged["trials"]] == ["seed=0", "seed=1", "seed=2"]
    changed = write_sweep(
        tmp_path, {"axes": {"seed": [0, 1]}}, base={**TINY, "sarsa": {"eps0": 0.3}}
    )
    with pytest.raises(SweepError, match=r"trial seed=0: configuration changed since the sweep"):
        check_against(load_sweep(changed), manifest, out)
    fewer = write_sweep(tmp_path, {"axes": {"seed": [1]}})
    with pytest.raises(SweepError, match=r"trial seed=0: in the sweep of .* but not in this"):
        check_against(load_sweep(fewer), manifest, out)


def test_cli_bad_sweep_writes_nothing(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, {"axes": {"sarsa.lr0": [0.1, 2.0]}})
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["sweep", "run", str(path), "--out", str(out), "--serial"])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1
    assert re.search(r"^error: invalid configuration: .*sweep.toml \(trial lr0=2\)", lines[0])
    assert not out.exists()
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("x")
    ok = write_sweep(tmp_path, {"axes": {"seed": [1]}})
    res = CliRunner().invoke(app, ["sweep", "run", str(ok), "--out", str(tmp_path / "busy")])
    assert res.exit_code == 2
    assert "--out" in res.output
    assert "directory is not empty" in res.output
    res = CliRunner().invoke(app, ["sweep", "report", str(tmp_path / "busy")])
    assert res.exit_code == 2
    assert "not a sweep directory (no sweep.json)" in res.output


def test_ray_missing_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    path = write_sweep(tmp_path, {"axes": {"seed": [1]}})
    with pytest.raises(ImportError, match=re.escape("pip install 'kitetow[sweep]'")):
        run_sweep(load_sweep(path), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
    res = CliRunner().invoke(
        app, ["sweep", "run", str(path), "--out", str(tmp_path / "o"), "--serial",
              "--max-concurrent", "2"],
    )  # fmt: skip
    assert res.exit_code == 2
    assert "--max-concurrent 2: cannot be used with --serial" in res.output
