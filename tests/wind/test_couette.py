"""Turbulent plane Couette generator (Dedalus 3): file format, cache, resume, blow-up detection.

The generation tests use a tiny 8x8x16 box that runs in a few seconds; they are marked ``cfd``
and skipped when Dedalus (the ``cfd`` extra) is not installed. The format test of the shipped
fixture ``tests/data/couette_tiny.nc`` needs only xarray.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kitetow.config.base import ConfigError
from kitetow.wind import couette as cw
from kitetow.wind.cache import param_digest
from kitetow.wind.couette.resample import Resampler
from kitetow.wind.couette.run import work_dir
from kitetow.wind.couette.solver import Simulation
from kitetow.wind.gridded import level_range, resident_bytes_estimate

DATA = Path(__file__).resolve().parents[1] / "data"
FIXTURE = DATA / "couette_tiny.nc"

# 8x8x16 modes, 2 s fixed spin-up, 5 frames; a couple of seconds on one core. Re = 400 does not
# sustain turbulence: the end-of-spin-up turbulence check is off for this format test.
TINY = cw.CouetteParams(
    Re=400.0,
    nx=8,
    ny=8,
    nz=16,
    out_nz=7,
    record_duration=1.0,
    spinup_mode="fixed",
    min_spinup=2.0,
    dt_max=0.1,
    require_turbulence=False,
)


@pytest.fixture
def dedalus() -> Any:
    return pytest.importorskip("dedalus")


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv("KITETOW_CACHE", str(root))
    return root


def check_format(path: Path, params: cw.CouetteParams | None = None) -> Any:
    """Every promise of the file format (docs/wind-couette.md); returns the dataset."""
    xr = pytest.importorskip("xarray")
    ds = xr.open_dataset(path, engine="h5netcdf")
    for name in ("u", "v", "w"):
        da = ds[name]
        assert da.dims == ("time", "z", "y", "x")
        assert da.dtype == np.float32
        assert da.attrs["units"] == "m s-1"
        assert np.isfinite(da.values).all()
    t, z, y, x = (ds[c].values for c in ("time", "z", "y", "x"))
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), t[1] - t[0], rtol=1e-9)
    assert z[0] == 0.0
    assert (np.diff(z) > 0).all()
    a = ds.attrs
    assert a["kind"] == "couette"
    assert a["solver"].startswith("dedalus ")
    np.testing.assert_allclose(x, np.arange(x.size) * a["x_period"] / x.size)
    np.testing.assert_allclose(y, np.arange(y.size) * a["y_period"] / y.size)
    stored = json.loads(a["params"])
    assert a["param_hash"] == param_digest(stored)
    p = cw.CouetteParams.model_validate(stored)
    assert a["Re"] == p.Re
    assert a["resolution"] == f"{p.nx}x{p.ny}x{p.nz}"
    for key in ("kitetow_version", "created"):
        assert a[key]
    if params is not None:
        assert p == params
        np.testing.assert_allclose(t[1] - t[0], params.frame_interval)
        assert ds["u"].shape == (params.n_frames, *params.output_shape)
    # Couette mean profile: 0 at the ground, increasing with height, below the wall speed
    um = ds["u"].mean(("time", "y", "x")).values
    assert abs(um[0]) < 0.05 * p.U_W
    assert um[-1] > um[0]
    assert (um <= p.U_W * (1 + 1e-5)).all()
    return ds


def test_fixture_file_format() -> None:
    assert FIXTURE.stat().st_size < 1_000_000
    ds = check_format(FIXTURE)
    assert ds.sizes["time"] >= 2
    ds.close()


def test_params_validation() -> None:
    with pytest.raises(ValueError, match="nx = 7 must be even"):
        cw.CouetteParams(nx=7)
    with pytest.raises(ValueError, match="out_z_max"):
        cw.CouetteParams(out_z_max=150.0)
    with pytest.raises(ConfigError, match="bogus"):
        cw.couette_params("quick", bogus=1)
    with pytest.raises(ConfigError, match="unknown Couette preset"):
        cw.couette_params("huge")
    assert cw.parse_assignments(["Re=1500", "spinup_mode=fixed"]) == {
        "Re": 1500,
        "spinup_mode": "fixed",
    }
    p = cw.PRESETS["default"]
    assert math.isclose(p.time_unit, 50.0 / 15.0)
    assert p.n_frames == 3000  # 600 s of flow at 0.2 s, like the paper's record


def test_missing_dedalus_gives_install_hint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "dedalus", None)
    monkeypatch.setitem(sys.modules, "dedalus.public", None)
    with pytest.raises(ImportError, match=r"kitetow\[cfd\].*KITETOW_EXTRAS=dev,cfd"):
        cw.generate_couette(TINY, tmp_path / "x.nc", progress=False)


@pytest.mark.cfd
def test_tiny_generation_format_and_cache(dedalus: Any, cache: Path) -> None:
    path = cw.generate_couette(TINY, progress=False)
    assert path.parent == cache
    assert path.name == f"couette-{param_digest(TINY.to_dict())}.nc"
    ds = check_format(path, TINY)
    np.testing.assert_allclose(ds["z"].values, np.linspace(0.0, TINY.out_z_max, TINY.out_nz))
    ds.close()
    assert not any(p.name.startswith(".") for p in cache.iterdir())  # work dir removed
    mtime = path.stat().st_mtime_ns
    t0 = time.perf_counter()
    again = cw.generate_couette(TINY, progress=False)
    assert time.perf_counter() - t0 < 1.0
    assert again == path
    assert path.stat().st_mtime_ns == mtime


@pytest.mark.cfd
def test_explicit_out_and_lab_frame(dedalus: Any, tmp_path: Path) -> None:
    params = TINY.model_copy(update={"out_nx": 6, "out_ny": 4, "out_nz": 5, "out_z_max": 100.0})
    params = cw.CouetteParams.model_validate(params.to_dict())
    out = tmp_path / "sub" / "f.nc"
    assert cw.generate_couette(params, out, progress=False) == out
    ds = check_format(out, params)
    u = ds["u"].values
    # no-slip walls in the lab frame: ground at rest, top wall at U_W
    np.testing.assert_allclose(u[:, 0], 0.0, atol=1e-3)
    np.testing.assert_allclose(u[:, -1], params.U_W, atol=1e-3)
    np.testing.assert_allclose(ds["w"].values[:, [0, -1]], 0.0, atol=1e-3)
    ds.close()


@pytest.mark.cfd
def test_resume_after_interruption(
    dedalus: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    params = cw.CouetteParams.model_validate({**TINY.to_dict(), "record_duration": 2.0})
    ref = cw.generate_couette(params, tmp_path / "ref.nc", progress=False)

    out = tmp_path / "run.nc"
    real_call = Resampler.__call__
    calls = {"n": 0}

    def interrupt_after_four(self: Any, g: np.ndarray, tau: float) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] > 4:
            raise KeyboardInterrupt
        return real_call(self, g, tau)

    monkeypatch.setattr(Resampler, "__call__", interrupt_after_four)
    with pytest.raises(KeyboardInterrupt):
        cw.generate_couette(params, out, progress=False, checkpoint_every=0.0)
    assert not out.exists()
    work = work_dir(out, param_digest(params.to_dict()))
    assert (work / "checkpoint.npz").exists()

    monkeypatch.setattr(Resampler, "__call__", real_call)

    def no_fresh_start(self: Any, rng: Any) -> None:
        raise AssertionError("resume restarted from the initial condition")

    monkeypatch.setattr(Simulation, "initialise", no_fresh_start)
    assert cw.generate_couette(params, out, progress=False) == out
    assert not work.exists()
    xr = pytest.importorskip("xarray")
    with (
        xr.open_dataset(ref, engine="h5netcdf") as a,
        xr.open_dataset(out, engine="h5netcdf") as b,
    ):
        assert a["u"].shape == b["u"].shape
        # frames written before the interruption are bitwise those of the uninterrupted run
        np.testing.assert_array_equal(a["u"].values[:4], b["u"].values[:4])
        # after it, the multistep restart differs only slightly
        np.testing.assert_allclose(b["u"].values, a["u"].values, atol=0.05)


@pytest.mark.cfd
def test_no_resume_starts_again(dedalus: Any, tmp_path: Path) -> None:
    out = tmp_path / "f.nc"
    work = work_dir(out, param_digest(TINY.to_dict()))
    work.mkdir()
    (work / "checkpoint.npz").write_bytes(b"garbage")  # would fail to load
    assert cw.generate_couette(TINY, out, progress=False, resume=False) == out


@pytest.mark.cfd
def test_blowup_is_detected(dedalus: Any, tmp_path: Path) -> None:
    # an explicit-advection step 20 times the CFL limit diverges within a few steps
    bad = cw.CouetteParams.model_validate(
        {**TINY.to_dict(), "dt_max": 5.0, "cfl_safety": 20.0, "min_spinup": 200.0}
    )
    with pytest.raises(cw.CouetteBlowupError, match=r"blew up at t = .* s.*Re=400"):
        cw.generate_couette(bad, tmp_path / "bad.nc", progress=False)
    assert not (tmp_path / "bad.nc").exists()


@pytest.mark.cfd
def test_relaminarisation_is_reported(dedalus: Any, tmp_path: Path) -> None:
    # Re = 200 is below the transition threshold of plane Couette flow: the disturbance decays
    lam = cw.CouetteParams.model_validate(
        {
            **TINY.to_dict(),
            "Re": 200.0,
            "spinup_mode": "detect",
            "min_spinup": 15.0,
            "steady_window": 5.0,
            "init_amplitude": 0.05,
            "require_turbulence": True,
        }
    )
    with pytest.raises(cw.CouetteSpinupError, match="relaminarised"):
        cw.generate_couette(lam, tmp_path / "lam.nc", progress=False)
    # a fixed spin-up checks it too, when it ends
    fixed = cw.CouetteParams.model_validate({**lam.to_dict(), "spinup_mode": "fixed"})
    with pytest.raises(cw.CouetteSpinupError, match="relaminarised"):
        cw.generate_couette(fixed, tmp_path / "lam_fixed.nc", progress=False)


@pytest.mark.cfd
def test_sgs_term_runs(dedalus: Any, tmp_path: Path) -> None:
    les = cw.CouetteParams.model_validate({**TINY.to_dict(), "sgs_coefficient": 0.17})
    ds = check_format(cw.generate_couette(les, tmp_path / "les.nc", progress=False), les)
    ds.close()


@pytest.mark.cfd
def test_cli_runs_tiny(dedalus: Any, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from kitetow.cli import app

    out = tmp_path / "cli.nc"
    sets = [
        f"--set={k}={json.dumps(v) if not isinstance(v, str) else v}"
        for k, v in TINY.to_dict().items()
        if v is not None
    ]
    res = CliRunner().invoke(app, ["wind", "couette", *sets, "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert str(out) in res.output
    check_format(out, TINY).close()
    bad = CliRunner().invoke(app, ["wind", "couette", "--set", "nx=7", "--show-params"])
    assert bad.exit_code == 2
    assert "nx" in bad.output


@pytest.mark.cfd
def test_cli_benchmark_names_the_stepper(dedalus: Any) -> None:
    from typer.testing import CliRunner

    from kitetow.cli import app

    for stepper in ("batched", "dedalus"):
        res = CliRunner().invoke(
            app,
            ["wind", "couette", "--preset", "quick", "--benchmark", "0.5", "--stepper", stepper],
        )
        assert res.exit_code == 0, res.output
        assert f"quick ({stepper} stepper): " in res.output
        assert float(res.output.split(": ")[1].split()[0]) > 0.0
    bad = CliRunner().invoke(app, ["wind", "couette", "--benchmark", "1", "--stepper", "scipy"])
    assert bad.exit_code == 2
    assert "--stepper 'scipy'" in bad.output
    gen = CliRunner().invoke(app, ["wind", "couette", "--stepper", "dedalus", "--show-params"])
    assert gen.exit_code == 0  # --show-params stops before the check
    run = CliRunner().invoke(app, ["wind", "couette", "--stepper", "dedalus", "--duration", "1"])
    assert run.exit_code == 2
    assert "--stepper only applies to --benchmark" in run.output


def test_default_preset_holds_at_most_1_gb_in_the_sampler() -> None:
    """The default record (3000 frames) restricted to the tether length (50 m) fits in 1 GB,
    computed with the loader's own level selection and layout (no Dedalus needed)."""
    p = cw.PRESETS["default"]
    nz, ny, nx = p.output_shape
    z = np.linspace(0.0, p.out_z_max, nz)  # the output heights: uniform from the ground
    lo, hi = level_range(z, 50.0)
    held = resident_bytes_estimate(p.n_frames, z[lo : hi + 1], ny, nx)
    assert p.n_frames == 3000
    assert held <= 1e9, (
        f"{held / 1e9:.3f} GB for {p.n_frames} frames of {z[lo : hi + 1].size} x {ny} x {nx}"
    )
