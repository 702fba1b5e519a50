"""The gridded wind file: netCDF read, validation with clear errors, and the one writer.

File format (netCDF-4, h5netcdf): dims ``(time, z, y, x)``; float32 ``u, v, w`` [m/s]; uniform
``time`` [s] from 0, strictly increasing ``z`` [m], uniform periodic ``y, x`` [m] with the
global attributes ``x_period``, ``y_period`` [m] (the full description: :mod:`kitetow.wind.gridded`
and ``docs/wind.md``). :func:`make_dataset` builds a dataset in the format and
:func:`save_gridded` validates and writes it atomically (every generator writes through it);
:func:`validate_dataset`, :func:`read_frames` and :func:`check_finite` check one and
:func:`info` describes a file without reading its values. Every error is a
:class:`~kitetow.wind.gridded.errors.GriddedWindError` naming the file and the variable.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kitetow._io import atomic_write
from kitetow.wind.cache import param_digest
from kitetow.wind.gridded.errors import GriddedWindError
from kitetow.wind.gridded.layout import level_range, resident_bytes_estimate

if TYPE_CHECKING:  # xarray is imported lazily (it costs about 0.5 s)
    import xarray as xr

#: The velocity variables, in the order of the last axis of the resident array.
COMPONENTS: tuple[str, str, str] = ("u", "v", "w")
DIMS: tuple[str, str, str, str] = ("time", "z", "y", "x")
VELOCITY_UNITS = "m s-1"
_VELOCITY_UNITS_OK = frozenset({"m s-1", "m/s", "m s^-1", "m.s-1", "meter second-1"})
_LENGTH_UNITS_OK = frozenset({"m", "meter", "meters", "metre", "metres"})
_TIME_UNITS_OK = frozenset({"s", "second", "seconds", "sec"})
_COORD_UNITS = {"time": "s", "z": "m", "y": "m", "x": "m"}
_REL_TOL = 1e-5  # uniform-spacing tolerance, relative to the spacing
_CHUNK_BYTES = 64 * 2**20  # read the file in pieces of about this size per variable


def _uniform_spacing(values: NDArray[np.float64], what: str, where: str) -> float:
    """Spacing of a uniform, strictly increasing axis; raises naming ``where`` and ``what``."""
    if values.size < 2:
        raise GriddedWindError(
            f"{where}: coordinate '{what}': needs at least 2 points to define a spacing"
        )
    d = np.diff(values)
    if not np.all(d > 0):
        i = int(np.argmax(~(d > 0)))
        raise GriddedWindError(
            f"{where}: coordinate '{what}': not strictly increasing ({what}[{i}] = {values[i]:g}, {what}[{i + 1}] = {values[i + 1]:g})"
        )
    step = float((values[-1] - values[0]) / (values.size - 1))
    dev = float(np.max(np.abs(d - step)))
    if dev > _REL_TOL * step:
        raise GriddedWindError(
            f"{where}: coordinate '{what}': spacing is not uniform (steps from {d.min():g} to {d.max():g})"
        )
    return step


def _units_ok(attrs: Mapping[str, Any], allowed: frozenset[str]) -> bool:
    return str(attrs.get("units", "")).strip() in allowed


def validate_dataset(ds: xr.Dataset, where: str) -> dict[str, Any]:
    """Check the structure of a dataset in the gridded format; return its geometry.

    Checks the variables, dimensions, coordinates (finite, monotonic, uniform where required),
    units and periods, but not the values of u, v, w (see :func:`check_finite`). Every error
    names ``where`` and the variable. Returns ``x0, dx, y0, dy, dt, z`` (SI).
    """
    for name in COMPONENTS:
        if name not in ds.data_vars:
            raise GriddedWindError(
                f"{where}: variable '{name}' is missing (need u, v, w on {DIMS})"
            )
        var = ds[name]
        if tuple(var.dims) != DIMS:
            raise GriddedWindError(
                f"{where}: variable '{name}': dims are {tuple(var.dims)}, expected {DIMS}"
            )
        if not np.issubdtype(var.dtype, np.floating):
            raise GriddedWindError(
                f"{where}: variable '{name}': dtype {var.dtype} is not floating point"
            )
        if not _units_ok(var.attrs, _VELOCITY_UNITS_OK):
            raise GriddedWindError(
                f"{where}: variable '{name}': units = {var.attrs.get('units')!r}, expected {VELOCITY_UNITS!r}"
            )
    for name in DIMS:
        if name not in ds.coords:
            raise GriddedWindError(f"{where}: coordinate '{name}' is missing")
        if ds[name].ndim != 1:
            raise GriddedWindError(
                f"{where}: coordinate '{name}' must be 1-D, has dims {ds[name].dims}"
            )
        if "units" in ds[name].attrs:
            allowed = _TIME_UNITS_OK if name == "time" else _LENGTH_UNITS_OK
            if not _units_ok(ds[name].attrs, allowed):
                raise GriddedWindError(
                    f"{where}: coordinate '{name}': units = {ds[name].attrs['units']!r}, expected {_COORD_UNITS[name]!r}"
                )
    if any(ds.sizes[d] < 1 for d in DIMS):
        raise GriddedWindError(f"{where}: variable 'u': empty dimension in {dict(ds.sizes)}")
    coords: dict[str, NDArray[np.float64]] = {}
    for name in DIMS:
        vals = np.asarray(ds[name].values)
        if not np.issubdtype(vals.dtype, np.number):
            raise GriddedWindError(
                f"{where}: coordinate '{name}': dtype {vals.dtype} is not numeric (write it in {_COORD_UNITS[name]})"
            )
        vals = vals.astype(np.float64)
        if not np.all(np.isfinite(vals)):
            raise GriddedWindError(f"{where}: coordinate '{name}': non-finite values")
        coords[name] = vals
    z = coords["z"]
    if z.size >= 2 and not np.all(np.diff(z) > 0):
        i = int(np.argmax(~(np.diff(z) > 0)))
        raise GriddedWindError(
            f"{where}: coordinate 'z': not strictly increasing (z[{i}] = {z[i]:g} m, z[{i + 1}] = {z[i + 1]:g} m)"
        )
    t = coords["time"]
    if abs(t[0]) > 1e-9 * max(1.0, abs(t[-1])):
        raise GriddedWindError(
            f"{where}: coordinate 'time': must start at 0 s, starts at {t[0]:g} s"
        )
    if t.size >= 2:
        dt = _uniform_spacing(t, "time", where)
    else:
        dt = float(ds.attrs.get("dt_frame", 0.0))
        if not dt > 0:
            raise GriddedWindError(
                f"{where}: coordinate 'time': one frame and no positive 'dt_frame' attribute"
            )
    geom: dict[str, Any] = {"dt": dt, "z": z}
    for name in ("x", "y"):
        vals = coords[name]
        key = f"{name}_period"
        if key not in ds.attrs:
            raise GriddedWindError(
                f"{where}: attribute '{key}' is missing (period of the '{name}' axis [m])"
            )
        try:
            period = float(ds.attrs[key])
        except (TypeError, ValueError):
            raise GriddedWindError(
                f"{where}: attribute '{key}' = {ds.attrs[key]!r} is not a number"
            ) from None
        n = vals.size
        step = period / n
        if not (math.isfinite(period) and period > 0):
            raise GriddedWindError(
                f"{where}: attribute '{key}' = {period!r} must be finite and > 0 m"
            )
        if n >= 2:
            d = _uniform_spacing(vals, name, where)
            if abs(d - step) > _REL_TOL * step:
                raise GriddedWindError(
                    f"{where}: coordinate '{name}': spacing {d:g} m does not match {key} / n{name} = {period:g} / {n} = {step:g} m"
                )
        geom[f"{name}0"] = float(vals[0])
        geom[f"d{name}"] = step
    return geom


def _chunk_frames(ds: xr.Dataset, nz: int) -> int:
    frame = nz * ds.sizes["y"] * ds.sizes["x"] * 4
    return max(1, _CHUNK_BYTES // max(frame, 1))


def read_frames(
    ds: xr.Dataset, zsel: slice, where: str, out: NDArray[np.float32] | None = None
) -> NDArray[np.float32] | None:
    """Read u, v, w (levels ``zsel``) into ``out[t, z, y, x, c]`` in pieces, checking values.

    With ``out = None`` the values are only checked. Raises :class:`GriddedWindError` naming
    the variable, the count of non-finite values and the first place of one.
    """
    nt = ds.sizes["time"]
    nz = len(range(ds.sizes["z"])[zsel])
    step = _chunk_frames(ds, nz)
    for c, name in enumerate(COMPONENTS):
        n_bad = 0
        first: tuple[int, ...] | None = None
        for a in range(0, nt, step):
            b = min(nt, a + step)
            block = np.asarray(ds[name].isel(time=slice(a, b), z=zsel).values)
            bad = ~np.isfinite(block)
            nb = int(np.count_nonzero(bad))
            if nb:
                if first is None:
                    idx = np.unravel_index(int(np.argmax(bad)), bad.shape)
                    first = (
                        int(idx[0]) + a,
                        int(idx[1]) + (zsel.start or 0),
                        int(idx[2]),
                        int(idx[3]),
                    )
                n_bad += nb
            if out is not None:
                out[a:b, :, :, :, c] = block
        if n_bad:
            assert first is not None
            raise GriddedWindError(
                f"{where}: variable '{name}': {n_bad} non-finite values ({_at(ds, first)})"
            )
    return out


def _at(ds: xr.Dataset, idx: tuple[int, ...]) -> str:
    vals = [float(ds[d].values[i]) for d, i in zip(DIMS, idx, strict=True)]
    return "first at time={:g} s, z={:g} m, y={:g} m, x={:g} m".format(*vals)


def check_finite(ds: xr.Dataset, where: str) -> None:
    """Raise :class:`GriddedWindError` naming the variable if u, v or w has a non-finite value."""
    read_frames(ds, slice(0, ds.sizes["z"]), where)


def open_gridded(path: str | Path) -> xr.Dataset:
    """Open a gridded wind file lazily (h5netcdf engine, times left as seconds)."""
    import xarray as xr

    p = Path(path)
    if not p.is_file():
        raise GriddedWindError(f"{p}: no such file")
    try:
        return xr.open_dataset(p, engine="h5netcdf", decode_times=False, decode_timedelta=False)
    except Exception as err:  # h5netcdf/h5py raise many types for a file that is not netCDF-4
        raise GriddedWindError(f"{p}: cannot be read as netCDF-4 (h5netcdf): {err}") from None


def _version() -> str:
    try:
        return metadata.version("kitetow")
    except metadata.PackageNotFoundError:
        return "unknown"


def _long_name(names: Mapping[str, str], name: str) -> dict[str, str]:
    return {"long_name": names[name]} if name in names else {}


def make_dataset(
    u: ArrayLike,
    v: ArrayLike,
    w: ArrayLike,
    *,
    time: ArrayLike,
    z: ArrayLike,
    y: ArrayLike,
    x: ArrayLike,
    x_period: float | None = None,
    y_period: float | None = None,
    kind: str = "unknown",
    params: Mapping[str, Any] | None = None,
    attrs: Mapping[str, Any] | None = None,
    long_names: Mapping[str, str] | None = None,
) -> xr.Dataset:
    """Build a dataset in the gridded format from arrays ``(time, z, y, x)`` [m/s] and axes [s, m].

    ``x_period`` and ``y_period`` default to n dx of the (uniform) axes; ``params`` is stored
    as JSON with its hash (:func:`kitetow.wind.cache.param_digest`); ``attrs`` are added.
    ``long_names`` gives the ``long_name`` attribute of variables and coordinates by name
    (default: "u velocity component" etc. for u, v, w; none for the coordinates).
    """
    import xarray as xr

    axes = {
        name: np.asarray(val, dtype=np.float64)
        for name, val in (("time", time), ("z", z), ("y", y), ("x", x))
    }
    periods = {"x": x_period, "y": y_period}
    for name in ("x", "y"):
        if periods[name] is None:
            vals = axes[name]
            if vals.size < 2:
                raise GriddedWindError(
                    f"<arrays>: coordinate '{name}': give {name}_period for a single point"
                )
            periods[name] = float(vals.size * (vals[-1] - vals[0]) / (vals.size - 1))
    params_dict = dict(params or {})
    names = dict(long_names or {})
    data_vars = {}
    for name, arr in (("u", u), ("v", v), ("w", w)):
        a = np.asarray(arr, dtype=np.float32)
        expect = tuple(axes[d].size for d in DIMS)
        if a.shape != expect:
            raise GriddedWindError(
                f"<arrays>: variable '{name}': shape {a.shape}, expected {expect} from the axes {DIMS}"
            )
        data_vars[name] = (
            DIMS,
            a,
            {"units": VELOCITY_UNITS, "long_name": names.get(name, f"{name} velocity component")},
        )
    coords = {
        name: (name, axes[name], {"units": _COORD_UNITS[name]} | _long_name(names, name))
        for name in DIMS
    }  # fmt: skip
    global_attrs: dict[str, Any] = {
        "x_period": float(periods["x"]),  # type: ignore[arg-type]
        "y_period": float(periods["y"]),  # type: ignore[arg-type]
        "kind": kind,
        "params": json.dumps(params_dict, sort_keys=True, default=str),
        "param_hash": param_digest(params_dict),
        "kitetow_version": _version(),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    global_attrs.update(dict(attrs or {}))
    return xr.Dataset(data_vars, coords=coords, attrs=global_attrs)


def save_gridded(data: xr.Dataset | Mapping[str, Any], path: str | Path) -> Path:
    """Validate and write a gridded wind file atomically (temporary file, fsync, rename).

    ``data`` is a dataset in the format, or a mapping with the keyword arguments of
    :func:`make_dataset` (``u, v, w, time, z, y, x`` and optional ``x_period, y_period, kind,
    params, attrs``). Returns the path written.
    """
    import xarray as xr

    p = Path(path)
    ds = data if isinstance(data, xr.Dataset) else make_dataset(**dict(data))
    validate_dataset(ds, str(p))
    check_finite(ds, str(p))
    encoding: dict[str, dict[str, Any]] = {
        name: {"dtype": "float32", "_FillValue": None} for name in COMPONENTS
    }
    encoding.update({name: {"dtype": "float64", "_FillValue": None} for name in DIMS})
    atomic_write(p, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding))
    return p


def info(path: str | Path, *, z_max: float | None = None) -> dict[str, Any]:
    """Dims, coordinate ranges, attributes and memory of a gridded wind file (no values read).

    ``resident_bytes`` is about what :func:`load_gridded` would hold with ``z_max`` [m] (and the
    defaults ``z_offset = 0``, ``below_first_level = "wall"``); ``full_bytes`` with every level.
    """
    p = Path(path)
    with open_gridded(p) as ds:
        geom = validate_dataset(ds, str(p))
        z = geom["z"]
        lo, hi = level_range(z, z_max)
        nt, ny, nx = ds.sizes["time"], ds.sizes["y"], ds.sizes["x"]
        dz = np.diff(z)
        return {
            "path": str(p),
            "file_bytes": p.stat().st_size,
            "dims": {d: int(ds.sizes[d]) for d in DIMS},
            "time": [0.0, float(nt * geom["dt"])],
            "dt_frame": geom["dt"],
            "z": [float(z[0]), float(z[-1])],
            "z_uniform": bool(z.size < 3 or np.ptp(dz) <= _REL_TOL * float(np.mean(dz))),
            "x_period": float(nx * geom["dx"]),
            "y_period": float(ny * geom["dy"]),
            "attrs": {
                k: (v.item() if isinstance(v, np.generic) else v) for k, v in ds.attrs.items()
            },
            "resident_bytes": resident_bytes_estimate(nt, z[lo : hi + 1], ny, nx),
            "full_bytes": resident_bytes_estimate(nt, z, ny, nx),
        }
