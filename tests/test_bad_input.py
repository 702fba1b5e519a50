"""Bad input and faults: every command prints one line naming what is wrong, exits with code 2
and writes nothing (no new file, no changed file).

One case is one line of :data:`CASES`: the command line (``{tmp}`` is the test folder, also the
working directory), the setup that prepares the folder (a function of :data:`SETUPS`), the
fragment the message must contain, and optionally files to add (name -> text or bytes).
Almost every case fails before a kernel is compiled or run, so the table runs in seconds.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from kitetow.cli import app
from kitetow.config import Config, dump_config, load_config, parse_config

DATA = Path(__file__).resolve().parent / "data"
FLOW = DATA / "couette_tiny.nc"

#: A configuration that runs in a second (tiny budget, constant wind).
SMALL = {
    "train": {"budget_decisions": 400, "chunk_decisions": 200},
    "evaluate": {"episodes": 2, "duration": 10.0},
}


# ----------------------------------------------------------------------------- setups
def _flow_variant(tmp: Path, name: str, edit: Callable[[object], object]) -> None:
    import xarray as xr

    with xr.open_dataset(FLOW, engine="h5netcdf", decode_times=False) as ds:
        out = edit(ds.load())
        assert isinstance(out, xr.Dataset)
        out.to_netcdf(tmp / name, engine="h5netcdf")


def _nan(ds: object) -> object:
    out = ds.copy(deep=True)  # type: ignore[attr-defined]
    out["u"].values[0, 1, 2, 3] = np.nan
    return out


def _units(ds: object) -> object:
    out = ds.copy(deep=True)  # type: ignore[attr-defined]
    out["u"].attrs["units"] = "km/h"
    return out


def _empty_z(ds: object) -> object:
    return ds.isel(z=slice(0, 0))  # type: ignore[attr-defined]


def setup_none(tmp: Path) -> None:
    """Nothing: an empty folder."""


def setup_flows(tmp: Path) -> None:
    """A good gridded file and bad ones: empty, garbage, NaN, no w, wrong units, no z."""
    shutil.copy(FLOW, tmp / "flow.nc")
    (tmp / "empty.nc").write_bytes(b"")
    (tmp / "garbage.nc").write_bytes(b"this is not netCDF\n" * 10)
    _flow_variant(tmp, "nan.nc", _nan)
    _flow_variant(tmp, "no_w.nc", lambda ds: ds.drop_vars("w"))  # type: ignore[attr-defined]
    _flow_variant(tmp, "units.nc", _units)
    _flow_variant(tmp, "empty_z.nc", _empty_z)
    for name in ("empty", "garbage", "nan", "no_w", "units", "empty_z", "missing", "flow"):
        text = f"[wind]\nkind = 'gridded'\npath = '{name}.nc'\n"
        (tmp / f"{name}.toml").write_text(text, encoding="utf-8")


def _config(tmp: Path, **sections: dict[str, object]) -> Path:
    data = {**SMALL, **sections}
    path = tmp / "c.toml"
    dump_config(parse_config(data), path)
    return path


def setup_config(tmp: Path) -> None:
    """A valid small configuration ``c.toml``."""
    _config(tmp)


def setup_userdir(tmp: Path) -> None:
    """A run ``run/``, ``c.toml``, a folder ``mine/`` holding a user's file, and a file ``file``."""
    setup_run(tmp)
    shutil.copy(FLOW, tmp / "flow.nc")
    (tmp / "mine").mkdir()
    (tmp / "mine" / "notes.txt").write_text("my notes\n", encoding="utf-8")
    (tmp / "file").write_text("a file\n", encoding="utf-8")


def setup_outputs(tmp: Path) -> None:
    """Outputs of earlier commands: ``sim/`` of simulate, ``report/`` of analyze, the stats of
    ``flow.nc`` and a dumped ``c.toml``, plus a finished run ``run``."""
    setup_run(tmp)
    (tmp / "sim").mkdir()
    for name in ("trajectory.nc", "trajectory.png", "trajectory.pdf"):
        (tmp / "sim" / name).write_text("earlier output\n", encoding="utf-8")
    (tmp / "report").mkdir()
    (tmp / "report" / "report.md").write_text("earlier report\n", encoding="utf-8")
    shutil.copy(FLOW, tmp / "flow.nc")
    for suffix in (".png", ".pdf", ".nc"):
        (tmp / f"flow-stats{suffix}").write_text("earlier stats\n", encoding="utf-8")


def setup_run(tmp: Path) -> None:
    """A finished run ``run/`` (configuration, metadata, a Q table) and ``c.toml``."""
    cfg = _config(tmp)
    run = tmp / "run"
    (run / "metrics").mkdir(parents=True)
    dump_config(load_config(cfg), run / "config.toml")
    (run / "meta.json").write_text(json.dumps({"format": "kitetow-run-1"}), encoding="utf-8")
    (run / "status.json").write_text(json.dumps({"status": "complete"}), encoding="utf-8")
    np.savez(run / "q_table.npz", q=np.zeros((792, 9)), visits=np.zeros((792, 9), np.int64))
    np.savez(tmp / "no_q.npz", table=np.zeros((792, 9)))
    (tmp / "policies").mkdir()


def setup_damaged_run(tmp: Path) -> None:
    """Interrupted runs with a truncated / empty checkpoint, a damaged final Q table, and one
    whose ``config.toml`` was edited after it started."""
    setup_run(tmp)
    for name in ("truncated", "zero", "edited"):
        shutil.copytree(tmp / "run", tmp / name)
        (tmp / name / "q_table.npz").unlink()
    np.savez(tmp / "truncated" / "checkpoint.npz", q=np.zeros((792, 9)))
    data = (tmp / "truncated" / "checkpoint.npz").read_bytes()
    (tmp / "truncated" / "checkpoint.npz").write_bytes(data[: len(data) // 2])
    (tmp / "zero" / "checkpoint.npz").write_bytes(b"")
    (tmp / "run" / "q_table.npz").write_bytes(b"PK\x03\x04 truncated")
    from kitetow.rl.trainer import Trainer
    from kitetow.wind import ConstantWind

    cfg = load_config(tmp / "edited" / "config.toml")
    Trainer(cfg, ConstantWind()).init_state(0).save(tmp / "edited" / "checkpoint.npz")
    edited = cfg.replace(seed=7)
    dump_config(edited, tmp / "edited" / "config.toml")


SETUPS: dict[str, Callable[[Path], None]] = {
    name.removeprefix("setup_"): fn for name, fn in globals().items() if name.startswith("setup_")
}


# ----------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One bad command line: ``args``, ``setup`` (a key of SETUPS), a fragment of the message,
    extra ``files`` (relative name -> text) written after the setup."""

    cls: str
    args: str
    setup: str
    fragment: str
    files: dict[str, str | bytes] = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.cls}: {self.args}"


SIM = "simulate --out {tmp}/o"
TRAIN = "train -o {tmp}/r -c"
# fmt: off
CASES: list[Case] = [
    # 1. failures below the CLI become one line (gridded files, npz files, --out, text files)
    Case("1", f"{SIM} --config empty.toml", "flows", "empty.nc: cannot be read as netCDF-4"),
    Case("1", f"{SIM} --config garbage.toml", "flows", "garbage.nc: cannot be read as netCDF-4"),
    Case("1", f"{SIM} --config missing.toml", "flows", "missing.nc': no such file"),
    Case("1", f"{SIM} --config no_w.toml", "flows", "'w'"),
    Case("1", f"{SIM} --config nan.toml", "flows", "non-finite"),
    Case("1", f"{SIM} --config units.toml", "flows", "km/h"),
    Case("1", f"{TRAIN} empty.toml", "flows", "empty.nc: cannot be read as netCDF-4"),
    Case("1", f"{TRAIN} garbage.toml", "flows", "garbage.nc: cannot be read as netCDF-4"),
    Case("1", f"{TRAIN} missing.toml", "flows", "missing.nc': no such file"),
    Case("1", f"{TRAIN} no_w.toml", "flows", "'w'"),
    Case("1", f"{TRAIN} nan.toml", "flows", "non-finite"),
    Case("1", f"{TRAIN} units.toml", "flows", "km/h"),
    Case("1", "wind info empty_z.nc", "flows", "empty_z.nc"),
    Case("1", "wind stats empty_z.nc", "flows", "empty_z.nc"),
    Case("1", "wind info garbage.nc", "flows", "garbage.nc: cannot be read as netCDF-4"),
    Case("1", "wind stats empty.nc", "flows", "empty.nc: cannot be read as netCDF-4"),
    Case("1", "wind synthetic --params [1,2]", "none", "--params '[1,2]': expected a JSON object"),
    Case("1", "wind synthetic --params {", "none", "--params '{': not valid JSON"),
    Case("1", "wind synthetic --params {\"nx\":3}", "none", "nx = 3"),
    Case("1", "train --resume truncated", "damaged_run", "truncated/checkpoint.npz: damaged"),
    Case("1", "train --resume zero", "damaged_run", "zero/checkpoint.npz: damaged"),
    Case("1", "train --resume edited", "damaged_run", "edited/config.toml: does not match"),
    Case("1", "train --resume run/config.toml", "run", "run/config.toml: not a run directory"),
    Case("1", "evaluate run --no-progress", "damaged_run", "run/q_table.npz: damaged"),
    Case("1", "evaluate truncated --no-progress", "damaged_run", "checkpoint.npz: damaged"),
    Case("1", "evaluate run -p no_q.npz --no-progress", "run", "no array 'q'"),
    Case("1", "evaluate run -p policies --no-progress", "run", "cannot be read as a Q table"),
    Case("1", "evaluate nothing --no-progress", "none", "nothing: not a run directory"),
    Case("1", "simulate --config latin1.toml", "none", "latin1.toml: not a UTF-8 text file", {"latin1.toml": "# caf\xe9\n".encode("latin-1")}),
    Case("1", "config check latin1.toml", "none", "latin1.toml: not a UTF-8 text file", {"latin1.toml": "# caf\xe9\n".encode("latin-1")}),
    Case("1", "simulate --out file", "userdir", "--out file: is a file"),
    Case("1", "train -c c.toml -o file", "userdir", "--out file: is a file"),
    Case("1", "train -c c.toml -o file/run", "userdir", "file is a file"),
    Case("1", "analyze run --out run/q_table.npz", "run", "is a file"),
    Case("1", "wind stats flow.nc --out file", "userdir", "file/flow-stats.png: cannot be created"),
    Case("1", "config dump --out mine", "userdir", "--out mine: is a directory"),
    Case("1", "train -c nothing.toml", "none", "nothing.toml: cannot read configuration file"),
    # 2. checked where it is checked: config check and every option before any work
    Case("2", "config check c.toml", "none", "control.decision_interval = 0.25: not a whole", {"c.toml": "[integrator]\ndt = 0.003\n"}),
    Case("2", "config check c.toml", "none", "episode.duration = inf", {"c.toml": "[episode]\nduration = inf\n"}),
    Case("2", "config check c.toml", "none", "initial.alpha0_deg = 7.0: not a value of the grid", {"c.toml": "[initial]\nalpha0_deg = 7.0\n"}),
    Case("2", "config check c.toml", "none", "initial.psi0_deg = 1.0: not a value of the grid", {"c.toml": "[initial]\npsi0_deg = 1.0\n"}),
    Case("2", "config check missing.toml", "flows", "missing.nc': no such file"),
    Case("2", "config check nan.toml", "flows", "non-finite"),
    Case("2", "config check c.toml", "none", "sarsa.q_init_path = ", {"c.toml": "[sarsa]\nq_init_path = 'q.npy'\n"}),
    Case("2", f"{TRAIN} c.toml", "none", "control.decision_interval = 0.25", {"c.toml": "[integrator]\ndt = 0.003\n"}),
    Case("2", f"{SIM} --config c.toml", "none", "control.decision_interval = 0.25", {"c.toml": "[integrator]\ndt = 0.003\n"}),
    Case("2", "reproduce --flight-dt 0 --out {tmp}/o --no-progress", "none", "--flight-dt 0.0: expected a finite number > 0"),
    Case("2", "reproduce --flight-dt nan --out {tmp}/o --no-progress", "none", "--flight-dt nan: expected a finite number > 0"),
    Case("2", "reproduce --n-envs 0 --wind couette --out {tmp}/o", "none", "--n-envs 0"),
    Case("2", "reproduce --seed -1 --out {tmp}/o", "none", "--seed -1: expected an integer >= 0"),
    Case("2", "reproduce --scale huge --out {tmp}/o", "none", "--scale 'huge': valid"),
    Case("2", "reproduce --wind storm --out {tmp}/o", "none", "--wind 'storm': valid"),
    # 3. leftovers: a rejected command leaves nothing (checked for every case below)
    Case("3", f"{TRAIN} c.toml", "none", "sarsa.q_init_path = ", {"c.toml": "[sarsa]\nq_init_path = 'q.npz'\n", "q.npz": b"PK"}),
    Case("3", "evaluate run -p learned -p no_q.npz --no-progress", "run", "no array 'q'"),
    Case("3", "evaluate run -p fixed -p best --no-progress", "run", "'best': not one of"),
    Case("3", "evaluate run --episodes 0 --no-progress", "run", "--episodes 0: expected"),
    Case("3", "evaluate run --length nan --no-progress", "run", "--length nan: expected"),
    Case("3", "evaluate run --length -5 --no-progress", "run", "--length -5.0: expected"),
    Case("3", "evaluate run --every 0 --no-progress", "run", "--every 0: expected"),
    Case("3", "evaluate run --switch-time nan --no-progress", "run", "--switch-time nan"),
    Case("3", "evaluate run --seed -3 --no-progress", "run", "--seed -3: expected"),
    Case("3", "evaluate run --protocol odd --no-progress", "run", "--protocol 'odd': valid"),
    Case("3", "evaluate run --model best --no-progress", "run", "--model best: only for deep-RL"),
    Case("3", "evaluate run --stochastic --no-progress", "run", "--stochastic: only for deep-RL runs"),
    Case("3", "evaluate run --wind storm --out o --no-progress", "run", "--wind 'storm': not a wind kind (constant, linear"),
    Case("3", "evaluate run --wind w.toml --out o --no-progress", "run", "w.toml: wind.speed = 3: unknown key", {"w.toml": "[wind]\nkind = 'constant'\nspeed = 3\n"}),
    Case("3", "evaluate run --wind w.toml --out o --no-progress", "run", "w.toml: wind.z0 = -1.0: Input should be greater than 0", {"w.toml": "[wind]\nkind = 'log'\nz0 = -1.0\n"}),
    Case("3", "evaluate run --wind w.toml --out o --no-progress", "run", "w.toml: no [wind] table", {"w.toml": "[kite]\nmass = 1.0\n"}),
    Case("3", "evaluate run --wind gridded --out o --no-progress", "run", "--wind gridded: wind.path: required key is missing"),
    Case("3", "evaluate run --wind sub/w.toml --out o --no-progress", "run", "sub/flow.nc': no such file", {"sub/w.toml": "[wind]\nkind = 'gridded'\npath = 'flow.nc'\n"}),
    Case("3", "evaluate run --wind linear --no-progress", "run", "--wind linear: give --out DIR"),
    Case("3", "evaluate run --out o --no-progress", "run", "--out o: only with --wind"),
    Case("3", "generalize run --wind storm --out o --no-progress", "run", "--wind 'storm': not a wind kind"),
    Case("3", "generalize run --wind w.toml --out o --no-progress", "run", "w.toml: wind.speed = 3: unknown key", {"w.toml": "[wind]\nkind = 'constant'\nspeed = 3\n"}),
    Case("3", "generalize run --wind linear --wind sub/linear.toml --out o --no-progress", "run", "the same name 'linear'", {"sub/linear.toml": "[wind]\nkind = 'linear'\n"}),
    Case("3", "generalize run run --wind linear --out o --no-progress", "run", "runs run and run: the same name 'run'"),
    Case("3", "generalize run --wind linear --out o --episodes 0 --no-progress", "run", "--episodes 0: expected"),
    Case("3", "generalize run --wind linear --out o --policy best --no-progress", "run", "--policy 'best': valid"),
    Case("3", "generalize run --wind linear --out o --policy distilled --no-progress", "run", "needs the run's distilled table"),
    Case("3", "generalize nothing --wind linear --out o --no-progress", "none", "nothing: not a run directory"),
    Case("3", "analyze run --episodes 0 --no-progress", "run", "--episodes 0: expected"),
    Case("3", "analyze run --length inf --no-progress", "run", "--length inf: expected"),
    Case("3", "distill run --t-min nan", "run", "--t-min nan: expected"),
    Case("3", "distill run --method best", "run", "--method 'best': valid"),
    Case("3", f"{SIM} --alpha-deg 40", "none", "alpha_deg = 40.0 is outside"),
    # 4. data overwritten: a user's folder or an earlier output is refused
    Case("4", "train -c c.toml -o mine", "userdir", "--out mine: directory is not empty"),
    Case("4", "train -c c.toml -o run", "run", "already holds a run"),
    Case("4", "simulate --out mine", "userdir", "--out mine: directory is not empty"),
    Case("4", "simulate --out sim", "outputs", "--out sim: holds outputs of an earlier run"),
    Case("4", "demo --out sim", "outputs", "--out sim: holds outputs of an earlier run"),
    Case("4", "analyze run --out report", "outputs", "--out report: holds outputs"),
    Case("4", "analyze run --out mine", "userdir", "--out mine: directory is not empty"),
    Case("4", "analyze run --out run", "run", "--out run: directory is not empty"),
    Case("4", "evaluate run --wind linear --out run/eval --no-progress", "run", "the run's own evaluation folder"),
    Case("4", "evaluate run --wind linear --out mine --no-progress", "userdir", "--out mine: directory is not empty"),
    Case("4", "evaluate run --wind linear --out o --no-progress", "run", "--out o: holds the evaluation of run /elsewhere/run in wind 'log'", {"o/wind.json": '{"run": "/elsewhere/run", "wind_name": "log", "wind": {}}'}),
    Case("4", "generalize run --wind linear --out mine --no-progress", "userdir", "--out mine: directory is not empty"),
    Case("4", "reproduce --out mine", "userdir", "--out mine: directory is not empty"),
    Case("4", "wind stats flow.nc", "outputs", "flow-stats.png: file exists"),
    Case("4", "config dump --out c.toml", "config", "--out c.toml: file exists"),
    Case("4", "wind synthetic --preset small --out c.toml", "config", "--out c.toml: file exists"),
    # 5. nonsense is rejected: non-finite parameters, zero or negative durations and counts
    Case("5", "config check c.toml", "none", "kite.mass = nan", {"c.toml": "[kite]\nmass = nan\n"}),
    Case("5", "config check c.toml", "none", "atmosphere.air_density = inf", {"c.toml": "[atmosphere]\nair_density = inf\n"}),
    Case("5", "config check c.toml", "none", "wind.velocity.0 = nan", {"c.toml": "[wind]\nkind = 'constant'\nvelocity = [nan, 0.0, 0.0]\n"}),
    Case("5", "config check c.toml", "none", "wind.kind: required key is missing", {"c.toml": "[wind]\nvelocity = [1.0, 0.0, 0.0]\n"}),
    Case("5", "config check c.toml", "none", "initial.vehicle_x_range", {"c.toml": "[initial]\nvehicle_x_range = [0.0, inf]\n"}),
    Case("5", f"{TRAIN} c.toml", "none", "episode.crash_height = nan", {"c.toml": "[episode]\ncrash_height = nan\n"}),
    Case("5", f"{SIM} --duration 0", "none", "--duration 0.0: expected a finite number > 0"),
    Case("5", f"{SIM} --duration -1", "none", "--duration -1.0: expected"),
    Case("5", f"{SIM} --duration nan", "none", "--duration nan: expected"),
    Case("5", f"{SIM} --duration inf", "none", "--duration inf: expected"),
    Case("5", f"{SIM} --psi-deg nan", "none", "--psi-deg nan: expected a finite number"),
    Case("5", f"{SIM} --alpha-deg nan", "none", "--alpha-deg nan: expected a finite number"),
    Case("5", "train -c c.toml -o r --greedy-episodes -1", "config", "--greedy-episodes -1"),
    Case("5", "wind info flow.nc --z-max nan", "outputs", "--z-max nan: expected"),
    Case("5", "wind info flow.nc --z-max 0", "outputs", "--z-max 0.0: expected"),
    Case("5", "wind synthetic --params {\"height\":NaN}", "none", "height = nan"),
    Case("5", "wind couette --re nan --show-params", "none", "Re = nan"),
    Case("5", "wind couette --benchmark 0", "none", "--benchmark 0.0: expected"),
    # 6. paths: relative names are relative to the configuration file
    Case("6", "config check sub/c.toml", "flows", "sub/flow.nc': no such file", {"sub/c.toml": "[wind]\nkind = 'gridded'\npath = 'flow.nc'\n"}),
    Case("6", f"{TRAIN} sub/c.toml", "flows", "sub/flow.nc': no such file", {"sub/c.toml": "[wind]\nkind = 'gridded'\npath = 'flow.nc'\n"}),
    # 7. user text is printed as it is, never as rich markup
    Case("7", "config check c.toml", "none", 'kite.[red]x = 1: unknown key', {"c.toml": '[kite]\n"[red]x" = 1\n'}),
    Case("7", "config check c.toml", "none", "kite.[/] = 1: unknown key", {"c.toml": '[kite]\n"[/]" = 1\n'}),
    Case("7", "simulate --out [bold]o --duration nan", "none", "--duration nan"),
    Case("7", "evaluate [red]run --no-progress", "none", "[red]run: not a run directory"),
    Case("7", "reproduce --wind [x] --out o", "none", "--wind '[x]': valid"),
    Case("7", "config check syn.toml", "no_hipersim", "pip install 'kitetow[synthetic]'", {"syn.toml": "[wind]\nkind = 'synthetic'\n"}),
]
# fmt: on


def setup_no_hipersim(tmp: Path) -> None:
    """The optional extra 'synthetic' is not installed (hipersim cannot be imported)."""


SETUPS["no_hipersim"] = setup_no_hipersim


def _snapshot(root: Path) -> dict[str, str]:
    """Every path below ``root`` with a digest of its content ("dir" for folders)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    SETUPS[case.setup](tmp_path)
    for name, content in case.files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
    if case.setup == "no_hipersim":
        monkeypatch.setitem(sys.modules, "hipersim", None)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    args = [a.replace("{tmp}", str(tmp_path)) for a in case.args.split(" ")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, (res.output, res.exception)
    text = res.output
    assert "Traceback" not in text, text
    assert case.fragment in text, text
    lines = [line for line in text.splitlines() if line.strip()]
    assert len([x for x in lines if x.startswith("error: ")]) == 1, text
    assert _snapshot(tmp_path) == before, "the command wrote or changed files"


def test_every_class_has_cases() -> None:
    assert {c.cls for c in CASES} == {str(i) for i in range(1, 8)}
    assert {c.setup for c in CASES} <= set(SETUPS)


# ----------------------------------------------------------------------------- beyond the table
def test_relative_wind_path_is_relative_to_the_config_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``config check`` finds the file beside the configuration from any folder, and a new run
    stores the absolute path."""
    from kitetow.runs import create_run, load_run_config

    sub = tmp_path / "sub"
    sub.mkdir()
    shutil.copy(FLOW, sub / "flow.nc")
    (sub / "c.toml").write_text("[wind]\nkind = 'gridded'\npath = 'flow.nc'\n", encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    res = CliRunner().invoke(app, ["config", "check", str(Path("..") / "sub" / "c.toml")])
    assert res.exit_code == 0, res.output
    assert "valid" in res.output
    cfg = load_config(Path("..") / "sub" / "c.toml", resolve_paths=True)
    assert cfg.wind.path == (sub / "flow.nc").resolve()  # type: ignore[union-attr]
    # as written without resolve_paths; a new run stores it absolute (against the cwd)
    plain = load_config(sub / "c.toml")
    assert plain.wind.path == Path("flow.nc")  # type: ignore[union-attr]
    monkeypatch.chdir(sub)
    create_run(plain, tmp_path / "run")
    stored = load_run_config(tmp_path / "run")
    assert stored.wind.path == sub / "flow.nc"  # type: ignore[union-attr]
    assert str(sub / "flow.nc") in (tmp_path / "run" / "config.toml").read_text()


def test_overwrite_replaces_only_the_outputs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``config dump --overwrite`` replaces the file it was refused to replace without."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text("old\n", encoding="utf-8")
    res = CliRunner().invoke(app, ["config", "dump", "--out", "c.toml", "--overwrite"])
    assert res.exit_code == 0, res.output
    assert load_config(tmp_path / "c.toml") == Config()


def test_a_run_that_fails_at_its_start_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failure after the run directory is made (here: the trainer fails at its first chunk)
    removes it, so the same command can be given again."""
    from kitetow.rl.trainer import Trainer

    monkeypatch.chdir(tmp_path)
    _config(tmp_path)

    def broken(self: Trainer, *args: object, **kw: object) -> None:
        raise ValueError("wind sampler: broken on purpose")

    monkeypatch.setattr(Trainer, "run_chunk", broken)
    res = CliRunner().invoke(app, ["train", "-c", "c.toml", "-o", "r", "--no-progress"])
    assert res.exit_code == 2, res.output
    assert "broken on purpose" in res.output
    assert not (tmp_path / "r").exists()
    (tmp_path / "empty").mkdir()
    res = CliRunner().invoke(app, ["train", "-c", "c.toml", "-o", "empty", "--no-progress"])
    assert res.exit_code == 2, res.output
    assert list((tmp_path / "empty").iterdir()) == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--out", "ro/o"],
        ["train", "-c", "c.toml", "-o", "ro/o"],
        ["analyze", "run", "--out", "ro/o"],
        ["reproduce", "--out", "ro/o"],
        ["config", "dump", "--out", "ro/c.toml"],
    ],
    ids=" ".join,
)
def test_read_only_parent(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str]) -> None:
    """An output under a folder that cannot be written is refused before any work."""
    setup_run(tmp_path)
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o555)
    monkeypatch.chdir(tmp_path)
    try:
        res = CliRunner().invoke(app, args)
    finally:
        (tmp_path / "ro").chmod(0o755)
    assert res.exit_code == 2, res.output
    assert "ro is not writable" in res.output
    assert list((tmp_path / "ro").iterdir()) == []
