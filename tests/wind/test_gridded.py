"""Gridded wind: file format round trip, validation messages, and the compiled sampler."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from kitetow.config import GriddedWindConfig
from kitetow.wind import make_wind
from kitetow.wind.gridded import (
    GriddedWind,
    GriddedWindError,
    info,
    level_range,
    load_gridded,
    make_dataset,
    resident_bytes_estimate,
    save_gridded,
)

NT, NZ, NY, NX = 4, 7, 5, 6
DT = 0.2
DX, DY = 2.5, 3.0
X0, Y0 = 1.0, -7.5
# a non-uniform (Chebyshev-like) z axis starting above the ground
Z = 60.0 * (1.0 - np.cos(0.5 * np.pi * (np.arange(NZ) + 0.5) / NZ))


def _arrays(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {c: rng.normal(size=(NT, NZ, NY, NX)).astype(np.float32) for c in ("u", "v", "w")}


def _dataset(seed: int = 0, **kw: object) -> xr.Dataset:
    a = _arrays(seed)
    return make_dataset(
        a["u"], a["v"], a["w"],
        time=DT * np.arange(NT), z=Z, y=Y0 + DY * np.arange(NY), x=X0 + DX * np.arange(NX),
        kind="test", params={"seed": seed}, **kw,  # type: ignore[arg-type]
    )  # fmt: skip


@pytest.fixture
def flow(tmp_path: Path) -> Path:
    return save_gridded(_dataset(), tmp_path / "flow.nc")


def _reference(
    comp: np.ndarray, zc: np.ndarray, t: float, x: float, y: float, z: float, linear: bool = False
) -> float:
    """Independent trilinear interpolation (scipy) on the grid padded with its periodic images."""

    def frame_value(k: int) -> float:
        a = comp[k % NT]
        a = np.concatenate([a, a[:, :1]], axis=1)
        a = np.concatenate([a, a[:, :, :1]], axis=2)
        xs = X0 + DX * np.arange(NX + 1)
        ys = Y0 + DY * np.arange(NY + 1)
        it = RegularGridInterpolator((zc, ys, xs), a)
        xw = X0 + np.mod(x - X0, NX * DX)
        yw = Y0 + np.mod(y - Y0, NY * DY)
        return float(it([[min(max(z, zc[0]), zc[-1]), yw, xw]])[0])

    s = t / DT
    k = math.floor(s)
    if not linear:
        # a held frame jumps at a frame boundary: within rounding of one, either frame is right
        assume(abs(s - round(s)) > 1e-9)
        return frame_value(k)
    f = s - k
    return (1 - f) * frame_value(k) + f * frame_value(k + 1)


# ---------------------------------------------------------------- file format
def test_round_trip(flow: Path) -> None:
    a = _arrays()
    g = load_gridded(flow, below_first_level="clamp")
    np.testing.assert_array_equal(g.frames[..., 0], a["u"])
    np.testing.assert_array_equal(g.frames[..., 2], a["w"])
    np.testing.assert_allclose(g.z, Z)
    assert g.n_frames == NT
    assert g.dt_frame == pytest.approx(DT)
    assert g.x_period == pytest.approx(NX * DX)
    assert g.y_period == pytest.approx(NY * DY)
    assert g.attrs["kind"] == "test"
    assert g.describe()["param_hash"] == g.attrs["param_hash"]
    with xr.open_dataset(flow, engine="h5netcdf") as ds:
        assert ds["u"].dtype == np.float32
        assert ds["u"].attrs["units"] == "m s-1"
        assert ds.attrs["x_period"] == pytest.approx(NX * DX)


def test_save_is_atomic_and_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "flow.nc"
    save_gridded(_dataset(seed=1), path)
    save_gridded(_dataset(seed=2), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flow.nc"]  # no temporary left
    np.testing.assert_array_equal(load_gridded(path).frames[:, 1:, :, :, 0], _arrays(2)["u"])


def test_save_rejects_invalid_data_and_keeps_old_file(tmp_path: Path) -> None:
    path = save_gridded(_dataset(seed=1), tmp_path / "flow.nc")
    bad = _dataset(seed=2)
    bad["u"].values[0, 0, 0, 0] = np.nan
    with pytest.raises(GriddedWindError, match="variable 'u'"):
        save_gridded(bad, path)
    np.testing.assert_array_equal(load_gridded(path).frames[:, 1:, :, :, 0], _arrays(1)["u"])


def _write_raw(ds: xr.Dataset, path: Path) -> Path:
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def _corrupt_nan(ds: xr.Dataset) -> xr.Dataset:
    v = ds["v"].values.copy()
    v[2, 3, 1, 4] = np.nan
    v[3, 0, 0, 0] = np.inf
    v[3, 1, 0, 0] = np.nan
    ds["v"] = (ds["v"].dims, v, ds["v"].attrs)
    return ds


def _corrupt_z(ds: xr.Dataset) -> xr.Dataset:
    z = ds["z"].values.copy()
    z[3], z[4] = z[4], z[3]
    return ds.assign_coords(z=("z", z, {"units": "m"}))


def _corrupt_x(ds: xr.Dataset) -> xr.Dataset:
    x = ds["x"].values.copy()
    x[2] += 0.3
    return ds.assign_coords(x=("x", x, {"units": "m"}))


def _corrupt_units(ds: xr.Dataset) -> xr.Dataset:
    ds["u"].attrs["units"] = "km/h"
    return ds


def _corrupt_dims(ds: xr.Dataset) -> xr.Dataset:
    ds["w"] = ds["w"].transpose("time", "z", "x", "y")
    return ds


def _corrupt_time(ds: xr.Dataset) -> xr.Dataset:
    return ds.assign_coords(time=("time", ds["time"].values + 5.0, {"units": "s"}))


def _corrupt_period(ds: xr.Dataset) -> xr.Dataset:
    ds.attrs["x_period"] = 99.0
    return ds


def _drop_period(ds: xr.Dataset) -> xr.Dataset:
    del ds.attrs["y_period"]
    return ds


@pytest.mark.parametrize(
    ("corrupt", "expected"),
    [
        (_corrupt_nan, r"variable 'v': 3 non-finite values \(first at time=0.4 s, z="),
        (_corrupt_z, "coordinate 'z': not strictly increasing"),
        (_corrupt_x, "coordinate 'x': spacing is not uniform"),
        (lambda ds: ds.drop_vars("w"), "variable 'w' is missing"),
        (_corrupt_units, "variable 'u': units = 'km/h', expected 'm s-1'"),
        (_corrupt_dims, r"variable 'w': dims are \('time', 'z', 'x', 'y'\)"),
        (_corrupt_time, "coordinate 'time': must start at 0 s"),
        (_corrupt_period, "coordinate 'x': spacing 2.5 m does not match x_period"),
        (_drop_period, "attribute 'y_period' is missing"),
    ],
    ids=[
        "nan",
        "z-order",
        "x-spacing",
        "missing-var",
        "units",
        "dims",
        "time-start",
        "period",
        "no-period",
    ],
)
def test_validation_names_file_and_variable(tmp_path: Path, corrupt: object, expected: str) -> None:
    path = _write_raw(corrupt(_dataset()), tmp_path / "flow.nc")  # type: ignore[operator]
    with pytest.raises(GriddedWindError, match=expected) as err:
        load_gridded(path)
    assert "flow.nc:" in str(err.value)


def test_not_netcdf(tmp_path: Path) -> None:
    path = tmp_path / "junk.nc"
    path.write_bytes(b"not a netCDF file")
    with pytest.raises(GriddedWindError, match=r"junk\.nc: cannot be read as netCDF-4"):
        load_gridded(path)
    with pytest.raises(GriddedWindError, match=r"missing\.nc: no such file"):
        load_gridded(tmp_path / "missing.nc")


# ---------------------------------------------------------------- the sampler
@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    t=st.floats(0.0, 3.0 * NT * DT),
    x=st.floats(-500.0, 500.0),
    y=st.floats(-500.0, 500.0),
    z=st.floats(Z[0], Z[-1]),
    linear=st.booleans(),
)
def test_matches_reference_interpolation(
    t: float, x: float, y: float, z: float, linear: bool
) -> None:
    g = _SOURCES["linear" if linear else "hold"]
    got = g.velocity(t, x, y, z)
    for c, name in enumerate(("u", "v", "w")):
        want = _reference(_ARRAYS[name], Z, t, x, y, z, linear=linear)
        assert got[c] == pytest.approx(want, abs=2e-5)


_ARRAYS = _arrays()
_BASE = GriddedWind(
    np.stack([_ARRAYS[c] for c in ("u", "v", "w")], axis=-1), Z,
    x0=X0, dx=DX, y0=Y0, dy=DY, dt_frame=DT, below_first_level="clamp",
)  # fmt: skip
_SOURCES = {"hold": _BASE, "linear": _BASE.with_options(time_interpolation="linear")}

# Both z lookups of the sampler: a uniform axis (computed cell) and a non-uniform one (table),
# each with the ground level the "wall" rule adds (zero velocity at z = 0).
Z_UNIFORM = 2.5 * (1.0 + np.arange(NZ))  # the added ground level keeps it uniform
_FRAMES = np.stack([_ARRAYS[c] for c in ("u", "v", "w")], axis=-1)
_WALL = {
    name: GriddedWind(_FRAMES, zc, x0=X0, dx=DX, y0=Y0, dy=DY, dt_frame=DT)  # "wall" default
    for name, zc in (("uniform", Z_UNIFORM), ("table", Z))
}
_COORD = st.one_of(st.floats(-500.0, 500.0), st.floats(-1e6, 1e6))  # near and far images


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    t=st.floats(0.0, 3.0 * NT * DT),
    x=_COORD,
    y=_COORD,
    z=st.floats(-5.0, Z[-1] + 10.0),
    axis=st.sampled_from(sorted(_WALL)),
    linear=st.booleans(),
)
def test_wall_levels_and_far_images_match_reference(
    t: float, x: float, y: float, z: float, axis: str, linear: bool
) -> None:
    g = _WALL[axis]
    if linear:
        g = g.with_options(time_interpolation="linear")
    zc = np.concatenate([[0.0], Z_UNIFORM if axis == "uniform" else Z])
    assert np.allclose(g.z, zc)
    got = g.velocity(t, x, y, z)
    for c, name in enumerate(("u", "v", "w")):
        comp = np.concatenate([np.zeros((NT, 1, NY, NX), np.float32), _ARRAYS[name]], axis=1)
        want = _reference(comp, zc, t, x, y, z, linear=linear)
        assert got[c] == pytest.approx(want, abs=2e-5)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    steps=st.lists(st.floats(0.02, 20.0), min_size=1, max_size=12),
    uniform=st.booleans(),
    z0=st.floats(0.0, 5.0),
)
def test_height_lookup_on_any_axis(steps: list[float], uniform: bool, z0: float) -> None:
    """The z cell (computed on a uniform axis, from the table otherwise) is the right one: the
    interpolant of a convex profile u = z^2 matches numpy's piecewise-linear interpolation."""
    dz = np.full(len(steps), steps[0]) if uniform else np.asarray(steps)
    zc = z0 + np.concatenate([[0.0], np.cumsum(dz)])
    u = np.broadcast_to((zc**2)[None, :, None, None, None], (1, zc.size, 2, 2, 3))
    g = GriddedWind(u, zc, x0=0.0, dx=1.0, y0=0.0, dy=1.0, dt_frame=1.0, below_first_level="clamp")
    z = np.concatenate([zc, np.linspace(zc[0] - 1.0, zc[-1] + 1.0, 997), zc + 1e-9, zc - 1e-9])
    want = np.interp(z, zc, zc**2)
    got = g.sample(0.0, 0.3, 0.6, z)[:, 0]
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6 * float(zc[-1] ** 2))


def test_negative_coordinates_wrap_periodically() -> None:
    g = _SOURCES["hold"]
    for x, y in [(-0.3, -0.1), (-1e4 + 0.7, 2.3), (3.3, -1e4 - 0.4), (-X0, -Y0)]:
        a = g.velocity(0.1, x, y, 10.0)
        b = g.velocity(0.1, x + 7 * g.x_period, y - 3 * g.y_period, 10.0)
        np.testing.assert_allclose(a, b, atol=1e-5)
    # on grid points the sample is the stored value, also for negative images
    got = g.velocity(0.0, X0 - g.x_period + 2 * DX, Y0 - 2 * g.y_period + DY, Z[3])
    np.testing.assert_allclose(got, [_ARRAYS[c][0, 3, 1, 2] for c in "uvw"], atol=1e-6)


def test_hold_versus_linear_in_time() -> None:
    hold, lin = _SOURCES["hold"], _SOURCES["linear"]
    x, y, z = X0 + DX, Y0 + 2 * DY, Z[2]
    f1 = np.array([_ARRAYS[c][1, 2, 2, 1] for c in "uvw"])
    f2 = np.array([_ARRAYS[c][2, 2, 2, 1] for c in "uvw"])
    np.testing.assert_allclose(hold.velocity(1.3 * DT, x, y, z), f1, atol=1e-6)
    np.testing.assert_allclose(hold.velocity(1.99 * DT, x, y, z), f1, atol=1e-6)
    np.testing.assert_allclose(lin.velocity(1.3 * DT, x, y, z), 0.7 * f1 + 0.3 * f2, atol=1e-6)
    np.testing.assert_allclose(lin.velocity(1.0 * DT, x, y, z), f1, atol=1e-6)


def test_flow_clock_wraps() -> None:
    x, y, z = X0 + 3 * DX, Y0, Z[4]
    for g in _SOURCES.values():
        for t in (0.05, 0.33, NT * DT - 0.01):
            np.testing.assert_allclose(
                g.velocity(t, x, y, z), g.velocity(t + 5 * g.period, x, y, z), atol=1e-5
            )
    last = np.array([_ARRAYS[c][NT - 1, 4, 0, 3] for c in "uvw"])
    first = np.array([_ARRAYS[c][0, 4, 0, 3] for c in "uvw"])
    t = (NT - 0.5) * DT  # halfway between the last frame and (wrapped) the first
    np.testing.assert_allclose(
        _SOURCES["linear"].velocity(t, x, y, z), 0.5 * (last + first), atol=1e-6
    )
    np.testing.assert_allclose(_SOURCES["hold"].velocity(t, x, y, z), last, atol=1e-6)


def test_amplification(flow: Path) -> None:
    base = load_gridded(flow)
    amp = load_gridded(flow, amplification=1.3)
    pts = (0.3, -4.2, 17.0, 12.5)
    np.testing.assert_allclose(amp.velocity(*pts), 1.3 * base.velocity(*pts), rtol=1e-6)
    with pytest.raises(GriddedWindError, match="amplification"):
        load_gridded(flow, amplification=0.0)


def test_z_max_keeps_samples_below_it(flow: Path) -> None:
    full = load_gridded(flow)
    trimmed = load_gridded(flow, z_max=20.0)
    assert trimmed.z[-1] >= 20.0
    assert trimmed.z[-2] < 20.0  # exactly one level beyond z_max
    assert trimmed.resident_bytes < full.resident_bytes
    rng = np.random.default_rng(3)
    n = 500
    pts = [
        rng.uniform(0, 1, n),
        rng.uniform(-50, 50, n),
        rng.uniform(-50, 50, n),
        rng.uniform(0, 20.0, n),
    ]
    np.testing.assert_array_equal(trimmed.sample(*pts), full.sample(*pts))


def test_heights_outside_the_levels() -> None:
    a = _arrays()
    frames = np.stack([a[c] for c in "uvw"], axis=-1)
    wall = GriddedWind(frames, Z, x0=X0, dx=DX, y0=Y0, dy=DY, dt_frame=DT)  # default: wall
    clamp = GriddedWind(
        frames, Z, x0=X0, dx=DX, y0=Y0, dy=DY, dt_frame=DT, below_first_level="clamp"
    )
    x, y = X0 + DX, Y0 + DY
    lowest = np.array([a[c][0, 0, 1, 1] for c in "uvw"])
    top = np.array([a[c][0, NZ - 1, 1, 1] for c in "uvw"])
    np.testing.assert_allclose(
        wall.velocity(0.0, x, y, 0.0), 0.0, atol=1e-7
    )  # no slip at the ground
    np.testing.assert_allclose(wall.velocity(0.0, x, y, -3.0), 0.0, atol=1e-7)
    np.testing.assert_allclose(wall.velocity(0.0, x, y, 0.5 * Z[0]), 0.5 * lowest, atol=1e-6)
    np.testing.assert_allclose(clamp.velocity(0.0, x, y, 0.5 * Z[0]), lowest, atol=1e-6)
    np.testing.assert_allclose(clamp.velocity(0.0, x, y, -3.0), lowest, atol=1e-6)
    for g in (wall, clamp):
        np.testing.assert_allclose(g.velocity(0.0, x, y, Z[-1] + 40.0), top, atol=1e-6)
    assert wall.z[0] == 0.0
    assert wall.resident_bytes > clamp.resident_bytes


def test_z_offset_shifts_the_ground(flow: Path) -> None:
    base = load_gridded(flow, below_first_level="clamp")
    shifted = load_gridded(flow, z_offset=10.0, below_first_level="clamp")
    np.testing.assert_allclose(
        shifted.velocity(0.1, 2.0, 3.0, 15.0), base.velocity(0.1, 2.0, 3.0, 25.0), atol=1e-6
    )


def test_non_finite_positions_do_not_crash() -> None:
    g = _SOURCES["hold"]
    with np.errstate(all="ignore"):  # (numpy warns about NaN compares when NUMBA_DISABLE_JIT=1)
        assert np.all(np.isnan(g.velocity(0.0, math.nan, 0.0, 10.0)))
        assert np.all(np.isnan(g.velocity(0.0, 0.0, 0.0, math.nan)))
        assert g.velocity(0.0, 1e300, -1e300, 1e300).shape == (3,)  # memory-safe, value meaningless


def test_time_offset_range(flow: Path) -> None:
    assert load_gridded(flow).time_offset_range == 0.0
    assert load_gridded(flow, random_time_offset=True).time_offset_range == pytest.approx(NT * DT)


def test_from_config_and_make_wind(flow: Path) -> None:
    cfg = GriddedWindConfig(path=flow, time_interpolation="linear", amplification=1.1, z_max=30.0)
    w = make_wind(cfg)
    assert isinstance(w, GriddedWind)
    assert w.time_interpolation == "linear"
    assert w.amplification == pytest.approx(1.1)
    assert w.z[-1] >= 30.0 > w.z[-2]
    assert w.describe()["source"] == str(flow)


def test_frozen_mean_is_the_mean_profile_everywhere(flow: Path) -> None:
    """``frozen_mean``: at each level the mean over x, y and time of the flow, the same at
    every point and time; between levels the flow's own interpolation of those means."""
    full = make_wind(GriddedWindConfig(path=flow, amplification=1.1))
    mean = make_wind(GriddedWindConfig(path=flow, amplification=1.1, frozen_mean=True))
    assert isinstance(mean, GriddedWind)
    assert mean.n_frames == 1
    assert mean.period == pytest.approx(full.period)
    assert mean.describe()["frozen_mean"]
    assert not full.describe()["frozen_mean"]
    profile = full.frames.astype(np.float64).mean(axis=(0, 2, 3))  # (nz, 3), held levels
    rng = np.random.default_rng(4)
    for k in (1, 3, len(full.z) - 1):
        zk = float(full.z[k] - full.z_offset)
        for _ in range(5):
            t, x, y = rng.uniform(0.0, 50.0), rng.uniform(-100.0, 100.0), rng.uniform(-50.0, 50.0)
            np.testing.assert_allclose(mean.velocity(t, x, y, zk), 1.1 * profile[k], rtol=1e-6)
    z_mid = float(0.5 * (full.z[2] + full.z[3]) - full.z_offset)
    assert np.all(np.isfinite(mean.velocity(0.0, 0.0, 0.0, z_mid)))


def test_info_and_memory(flow: Path) -> None:
    d = info(flow, z_max=20.0)
    assert d["dims"] == {"time": NT, "z": NZ, "y": NY, "x": NX}
    assert not d["z_uniform"]
    assert d["resident_bytes"] == load_gridded(flow, z_max=20.0).resident_bytes
    assert d["full_bytes"] == load_gridded(flow).resident_bytes
    # the paper's record with 300 frames (2 s apart) on 64 x 64 x 33 levels stays well below 1 GB
    assert resident_bytes_estimate(300, 33, 64, 64) < 0.6e9


@pytest.mark.parametrize("z_max", [None, 50.0, 20.0, 3.0])
@pytest.mark.parametrize("below", ["wall", "clamp"])
@pytest.mark.parametrize("which", ["chebyshev", "couette-fixture"])
def test_resident_bytes_estimate_equals_the_loader(
    flow: Path, z_max: float | None, below: str, which: str
) -> None:
    """The estimate (used before loading, e.g. for the Couette presets) cannot drift from what
    the loader allocates: both go through the same level selection and array layout."""
    path = (
        flow
        if which == "chebyshev"
        else Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"
    )
    if not path.is_file():
        pytest.skip(f"{path} is not there")
    g = load_gridded(path, z_max=z_max, below_first_level=below)  # type: ignore[arg-type]
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        z = ds["z"].values
        nt, ny, nx = ds.sizes["time"], ds.sizes["y"], ds.sizes["x"]
    lo, hi = level_range(z, z_max)
    est = resident_bytes_estimate(nt, z[lo : hi + 1], ny, nx, below_first_level=below)  # type: ignore[arg-type]
    assert g.resident_bytes == est
    assert g.resident_bytes >= g.frames.nbytes


def test_cli_info(flow: Path) -> None:
    from typer.testing import CliRunner

    from kitetow.cli import app

    result = CliRunner().invoke(app, ["wind", "info", str(flow)])
    assert result.exit_code == 0, result.output
    assert "resident" in result.output


def test_reads_the_couette_fixture() -> None:
    """The Couette generator's tiny output (tests/data) passes validation and samples sensibly."""
    path = Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"
    if not path.is_file():
        pytest.skip("tests/data/couette_tiny.nc is not there")
    g = load_gridded(path, z_max=50.0)
    assert g.z[0] == 0.0
    assert g.z[-1] >= 50.0
    np.testing.assert_allclose(g.velocity(0.0, 10.0, 5.0, 0.0), 0.0, atol=1e-6)  # no slip
    u = g.velocity(0.5, -123.0, -45.0, 30.0)
    assert 5.0 < u[0] < 25.0
