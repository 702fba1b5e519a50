"""Smoke tests of the command line (CleanRL-style: the real entry point, tiny budgets)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr


def _kitetow(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "kitetow.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        check=False,
    )


def test_simulate_writes_trajectory_and_figure(tmp_path: Path) -> None:
    r = _kitetow(
        "simulate", "--duration", "5", "--psi-deg", "6", "--out", str(tmp_path / "o"), cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    traj = xr.open_dataset(tmp_path / "o" / "trajectory.nc", engine="h5netcdf")
    assert float(traj.time[-1]) == pytest.approx(5.0, abs=1.1e-3)  # T/h + 1 steps, as KP
    assert (tmp_path / "o" / "trajectory.png").stat().st_size > 10_000


def test_config_dump_and_check(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    assert _kitetow("config", "dump", "--out", str(path), cwd=tmp_path).returncode == 0
    assert _kitetow("config", "check", str(path), cwd=tmp_path).returncode == 0
    path.write_text(path.read_text().replace("[kite]", "[kite]\nwingspan = 3"))
    r = _kitetow("config", "check", str(path), cwd=tmp_path)
    assert r.returncode == 2
    assert "kite.wingspan" in r.stdout


def test_cache_info_and_clean(tmp_path: Path) -> None:
    """``kitetow cache`` shows the cache of this source and removes other versions' kernels."""
    import os

    cache = tmp_path / "cache"
    env = {**os.environ, "KITETOW_CACHE": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-m", "kitetow.cli", "cache", *args]
        return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)

    r = run("info")
    assert r.returncode == 0, r.stderr
    assert str(cache / "numba") in r.stdout
    assert not (cache / "numba").exists()  # looking creates nothing
    here = Path(r.stdout.split("kernel cache: ")[1].split()[0])
    here.mkdir(parents=True)  # as the first compiled kernel does
    other = cache / "numba" / "py311-numba0.0-0123456789abcdef"
    (other / "kitetow").mkdir(parents=True)
    (other / "kitetow" / "k.nbi").write_bytes(b"x" * 1000)
    assert "other version py311-numba0.0-0123456789abcdef: 1 kernels" in run("info").stdout
    r = run("clean")
    assert r.returncode == 0, r.stderr
    assert not other.exists()
    assert here.exists()
    assert "1 cache directory removed" in r.stdout
    assert run("clean", "--all").returncode == 0
    assert not here.exists()


def test_help_keeps_units_and_placeholders() -> None:
    # help strings hold units in brackets and placeholders in capitals; the help renderer
    # must not take them for markup
    from typer.testing import CliRunner

    from kitetow.cli import app

    runner = CliRunner()
    sim = runner.invoke(app, ["simulate", "--help"], env={"COLUMNS": "200"})
    assert sim.exit_code == 0
    assert "flight time [s]" in sim.output
    assert "attack angle [deg]" in sim.output
    train = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "200"})
    assert "runs/STEM-TIME" in train.output
