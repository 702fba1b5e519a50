"""Synthetic Mann-model turbulence: statistics, periodicity, seeding and the cache."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("hipersim")

from kitetow.config import Config
from kitetow.config.wind import CouetteProfile, SyntheticParams, SyntheticWindConfig
from kitetow.wind.gridded import load_gridded, open_gridded
from kitetow.wind.synthetic import (
    SyntheticWind,
    convection_speed,
    generate_synthetic,
    mean_profile,
    params_from_flow,
    wall_damping,
)

SMALL = SyntheticParams.preset("small", seed=7)


@pytest.fixture(autouse=True)
def _cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("KITETOW_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def small(tmp_path: Path) -> Path:
    return generate_synthetic(SMALL, out=tmp_path / "small.nc")


def test_mean_profile_is_couette_like() -> None:
    p = SyntheticParams()
    z = np.array([0.0, 2.0, 5.0, 20.0, 50.0, 100.0])
    u = mean_profile(p, z)
    assert u[0] == 0.0  # no slip at the ground
    assert 8.0 < u[1] < 12.0  # spec 2.4: 8-12 m/s in the first 2-5 m
    assert 12.0 < u[3] < 15.0
    assert u[4] == pytest.approx(15.0)  # mid-channel: U_W / 2
    assert u[5] == pytest.approx(30.0)
    assert np.all(np.diff(u) > 0)


def test_statistics_match_the_targets(small: Path) -> None:
    with open_gridded(small) as ds:
        u, v, w = (ds[c].values.astype(np.float64) for c in ("u", "v", "w"))
        z = ds["z"].values
    np.testing.assert_allclose(u.mean(axis=(0, 2, 3)), mean_profile(SMALL, z), atol=1e-4)
    np.testing.assert_allclose(v.mean(axis=(0, 2, 3)), 0.0, atol=1e-5)
    su = SMALL.intensity * float(mean_profile(SMALL, np.array([SMALL.z_ref]))[0])
    damp = wall_damping(SMALL, z)
    np.testing.assert_allclose(u.std(axis=(0, 2, 3)), su * damp, rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(
        v.std(axis=(0, 2, 3)), su * SMALL.rms_ratio[0] * damp, rtol=1e-3, atol=1e-5
    )
    np.testing.assert_allclose(
        w.std(axis=(0, 2, 3)), su * SMALL.rms_ratio[1] * damp, rtol=1e-3, atol=1e-5
    )
    i50 = int(np.argmin(np.abs(z - 50.0)))
    assert u[:, i50].std() / u[:, i50].mean() == pytest.approx(0.07, rel=0.02)
    # the Mann model's shear distortion gives a negative <u'w'>, as in a boundary layer
    uw = ((u - u.mean(axis=(0, 2, 3), keepdims=True)) * w).mean(axis=(0, 2, 3))
    assert np.mean(uw[2:]) < 0.0


def test_frozen_turbulence_and_periodicity(small: Path) -> None:
    with open_gridded(small) as ds:
        u = ds["u"].values
        dt = float(ds["time"].values[1])
        x_period = float(ds.attrs["x_period"])
    n = u.shape[0]
    assert n == SMALL.nx // SMALL.shift_cells
    assert dt == pytest.approx(
        SMALL.shift_cells * SMALL.length_x / SMALL.nx / convection_speed(SMALL)
    )
    # frame k + 1 is frame k advected downstream by shift_cells cells (Taylor)
    np.testing.assert_array_equal(u[1], np.roll(u[0], SMALL.shift_cells, axis=-1))
    # ... and after the last frame the box is back at the first one: periodic in time
    np.testing.assert_array_equal(np.roll(u[-1], SMALL.shift_cells, axis=-1), u[0])
    g = load_gridded(small, z_max=50.0)
    pts = (1.3, 12.0, -7.0, 30.0)
    np.testing.assert_allclose(
        g.velocity(*pts),
        g.velocity(pts[0] + g.period, pts[1] + x_period, pts[2], pts[3]),
        atol=1e-5,
    )
    np.testing.assert_allclose(
        g.velocity(*pts), g.velocity(pts[0], pts[1], pts[2] - 3 * g.y_period, pts[3]), atol=1e-5
    )


def test_seeded_and_cached(tmp_path: Path) -> None:
    a = generate_synthetic(SMALL)
    mtime = a.stat().st_mtime_ns
    assert generate_synthetic(SMALL) == a  # cache hit: same file, not rewritten
    assert a.stat().st_mtime_ns == mtime
    assert a.parent == tmp_path / "cache"
    b = generate_synthetic(SMALL, out=tmp_path / "again.nc")
    c = generate_synthetic(SMALL.model_copy(update={"seed": 8}))
    assert c != a
    with open_gridded(a) as da, open_gridded(b) as db, open_gridded(c) as dc:
        np.testing.assert_array_equal(da["u"].values, db["u"].values)
        assert not np.array_equal(da["u"].values, dc["u"].values)
        assert da.attrs["param_hash"] == db.attrs["param_hash"] != dc.attrs["param_hash"]


def test_options_change_the_field() -> None:
    p = SMALL.model_copy(
        update={
            "rms": (0.5, 0.4, 0.3),
            "wall_damping_height": 0.0,
            "mean": CouetteProfile(wall_speed=20.0),
        }
    )
    with open_gridded(generate_synthetic(p)) as ds:
        z = ds["z"].values
        np.testing.assert_allclose(ds["w"].values.std(axis=(0, 2, 3)), 0.3, rtol=1e-3)
        np.testing.assert_allclose(
            ds["u"].values.mean(axis=(0, 2, 3)), mean_profile(p, z), atol=1e-4
        )
    with pytest.raises(ValueError, match="shift_cells = 5 does not divide nx = 32"):
        SyntheticParams.preset("small", shift_cells=5)
    with pytest.raises(ValueError, match="unknown synthetic preset 'nope'"):
        SyntheticParams.preset("nope")


def test_matched_to_a_flow(small: Path) -> None:
    p = params_from_flow(small, seed=11, nz=16)
    assert p.mean.shape == "table"
    assert p.length_x == pytest.approx(SMALL.length_x)
    with open_gridded(small) as ref, open_gridded(generate_synthetic(p)) as new:
        z = ref["z"].values
        keep = z <= 50
        np.testing.assert_allclose(
            new["u"].values.std(axis=(0, 2, 3))[keep],
            ref["u"].values.std(axis=(0, 2, 3))[keep],
            rtol=0.02,
            atol=1e-3,
        )


def test_wind_source_from_config() -> None:
    cfg = Config.model_validate(
        {"tether": {"length": 40.0}, "wind": {"kind": "synthetic", "params": SMALL.model_dump()}}
    ).wind
    assert isinstance(cfg, SyntheticWindConfig)
    assert cfg.z_max == 40.0  # follows the tether length
    w = SyntheticWind.from_config(cfg)
    assert w.describe()["kind"] == "synthetic"
    assert w.z[-1] >= 40.0
    u = w.velocity(0.0, 0.0, 0.0, 30.0)
    assert 10.0 < u[0] < 20.0


def test_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "hipersim", None)
    with pytest.raises(ImportError, match=r"pip install 'kitetow\[synthetic\]'"):
        generate_synthetic(SMALL.model_copy(update={"seed": 99}))
