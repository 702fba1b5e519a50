"""Gridded wind: frames of a flow on a (time, z, y, x) grid, sampled by a compiled kernel.

File format (netCDF, written by :func:`save_gridded` and by the Couette generator)
------------------------------------------------------------------------------------
* dims ``(time, z, y, x)``; float32 variables ``u``, ``v``, ``w`` [m/s], attribute
  ``units = "m s-1"`` (x streamwise, y spanwise, z up);
* coordinates ``time`` [s], uniform, starting at 0; ``z`` [m], height above the ground, strictly
  increasing, possibly non-uniform (e.g. Chebyshev); ``y``, ``x`` [m], uniform and periodic
  (x_i = x[0] + i dx for i < nx, the periodic image is not stored);
* global attributes ``x_period``, ``y_period`` [m] (= nx dx, ny dy), ``kind``, ``params`` (JSON),
  ``param_hash``, ``kitetow_version``, ``created`` and solver details where relevant.

Sampling rules (``docs/wind.md``)
---------------------------------
* **Space**: trilinear. x and y are periodic with the file's periods, for any real coordinate
  (negative ones included: the original code's truncation toward zero is not reproduced).
* **Height**: the kite's height z maps to ``z + z_offset`` in the file (ground = bottom wall by
  default). Above the highest held level the values of that level are used (the kite cannot
  climb above the tether length, and the loader keeps one level beyond ``z_max``). Below the
  lowest level, ``below_first_level = "wall"`` interpolates linearly to zero at the ground (a
  zero level is added at the ground when the file has none: no slip), ``"clamp"`` uses the
  lowest level. Below the ground the ground value is used (the kite crashes at 1 m anyway).
  The cell of a non-uniform z axis is found with a uniform lookup table (one table read and at
  most a step or two, no search).
* **Time**: frame k = floor(t / dt_frame) mod n_frames, held constant over each frame
  (``"hold"``, the paper's zero-order hold), or linear between frame k and k + 1
  (``"linear"``; after the last frame it blends into frame 0). The flow clock wraps after
  n_frames dt_frame seconds.
* Every component is multiplied by ``amplification``.

Memory: the frames are held as one float32 array ``(time, z, y + 1, x + 1, 3)`` (the three
components of a grid point are adjacent and the periodic images of the first row and column are
stored, so one trilinear sample reads 4 runs of 6 floats per frame and never wraps between its
corners), restricted to the heights the kite can reach (``z_max``).
:attr:`GriddedWind.resident_bytes` reports the size (:func:`resident_bytes_estimate` before
loading).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import uuid
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kitetow._jit import njit, njit_inline
from kitetow._rng import seed_states
from kitetow.wind.base import WindSource
from kitetow.wind.cache import param_digest

if TYPE_CHECKING:  # xarray is imported lazily (it costs about 0.5 s)
    import xarray as xr

    from kitetow.config import GriddedWindConfig

TimeInterpolation = Literal["hold", "linear"]
BelowFirstLevel = Literal["wall", "clamp"]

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

# ----------------------------------------------------------------------------- the data blob
# The kernel's data is ONE float32 array (a tuple of one array, like the constant wind), laid
# out as
#   [0, 2 N_G)              the parameters G_*, each as a (hi, lo) float32 pair, value = hi + lo
#                           (about 48 significant bits); the kernels read the lo part only where
#                           float32 is not enough (_HI_LO)
#   [G_O_LUT, +_REC G_NL)  the z lookup table of a non-uniform z axis (empty for a uniform one):
#                           one record of _REC floats per bin, see _z_tables
#   [G_O_FRAMES, ...)       the padded frames (t, z, y + 1, x + 1, 3), C order, 64-byte aligned
# A periodic coordinate q maps to s = q inv_d + c (c = -q0 inv_d, cells from the first point);
# inside the box (0 <= s < n) the cell is trunc(s), otherwise the biased s_b = q inv_d + c_b,
# c_b = c + BIAS n, is positive and the cell is trunc(s_b) mod n without a floor or an integer
# division (see _periodic).
G_INV_DX, G_CX, G_CBX, G_NX, G_INV_NX = 0, 1, 2, 3, 4  # 1/dx [1/m], offsets [-], nx, 1/nx [-]
G_INV_DY, G_CY, G_CBY, G_NY, G_INV_NY = 5, 6, 7, 8, 9
G_INV_DT, G_CT, G_CBT, G_NT, G_INV_NT = 10, 11, 12, 13, 14  # 1/dt_frame [1/s], ..., n_frames
G_Z_UNIFORM = 15  # 1: uniform levels, the cell is computed; 0: the lookup table is used [-]
G_INV_DZ, G_CZ, G_Z_TOP = 16, 17, 18  # uniform z: 1/dz [1/m], -z_0/dz [-], nz - 1 [-]
G_LUT_INV, G_LUT_C, G_NL, G_O_LUT = 19, 20, 21, 22  # table: bin = trunc(z G_LUT_INV + G_LUT_C)
G_AMP = 23  # amplification [-]
G_ST_T, G_ST_Z, G_ST_Y = 24, 25, 26  # element strides of a frame, a level and a row [-]
G_KZ_MAX = 27  # index of the highest cell, nz - 2 [-]
G_B_MAX = 28  # largest valid index of a sample's first corner (memory safety) [-]
G_O_FRAMES = 29  # offset of the frames [-]
N_G = 30
#: Parameters read as hi + lo; the others are read as float32 (integers below 2**24, checked).
_HI_LO = (
    G_INV_DX, G_CX, G_CBX, G_INV_DY, G_CY, G_CBY, G_INV_DT, G_CT, G_CBT,
    G_INV_DZ, G_CZ, G_LUT_INV, G_LUT_C, G_AMP, G_ST_T, G_B_MAX,
)  # fmt: skip
_F32_INT_LIMIT = 2**24
_REC = 8  # floats per table record: top, (A, B, k) below it, (A, B, dk) from it up, padding
#: Multiples of the period added to x and y cells (exact for |x| < 4e6 cells) and to frames.
_BIAS_XY = float(2**22)
_BIAS_T = float(2**10)
_S_LIMIT = 1.0e15  # |s| beyond this is clamped before the conversion to an integer
_UNIFORM_RTOL = 1e-9  # a z axis is uniform when its spacings agree to this (relative)


class GriddedWindError(ValueError):
    """A gridded wind file or array is invalid; the message names the file and the variable."""


# ============================================================================ compiled kernels
# The samplers are inlined into the physics step (kitetow._jit.njit_inline). What a sample costs
# there is mostly the latency from the kite position to the velocity, which the next step waits
# for: the helpers keep that chain short (no division, no floor, no search; the cell inside the
# box without a modulo; x and y blended before z, so that the height fraction, which needs a
# table read on a non-uniform axis, enters last). Indices are unsigned (no negative-index code).


@njit_inline
def _hl(a: np.ndarray, g: int) -> float:
    """Parameter ``g`` of the blob ``a`` as hi + lo (float64)."""
    return np.float64(a[2 * g]) + np.float64(a[2 * g + 1])


@njit_inline
def _periodic(
    q: float, inv_d: float, c: float, cb: float, n: int, nf: float, inv_n: float
) -> tuple[int, float]:
    """Periodic cell index in [0, n) and fraction in the cell of coordinate ``q``.

    ``s = q inv_d + c`` counts cells from the first grid point; inside the box the cell is
    trunc(s). Elsewhere ``s_b = q inv_d + cb`` is positive for every coordinate in range, so
    truncation is the floor; ``trunc(s_b / n)`` computed in floating point may be off by one
    next to a multiple of n, which the two corrections fix. A non-finite or absurd coordinate
    still gives a valid index (its fraction stays NaN / meaningless).
    """
    s = q * inv_d + c
    if s >= 0.0 and s < nf:
        i = int(s)
        return i, s - float(i)
    sb = q * inv_d + cb
    sc = sb if sb > -_S_LIMIT else -_S_LIMIT
    sc = sc if sc < _S_LIMIT else _S_LIMIT
    i = int(sc)
    i0 = i - int(sc * inv_n) * n
    if i0 >= n:
        i0 -= n
    if i0 < 0:
        i0 += n
    i0 = 0 if i0 < 0 else i0  # only for an absurd coordinate
    i0 = n - 1 if i0 >= n else i0
    return i0, sb - float(i)


@njit_inline
def _level(a: np.ndarray, z: float) -> tuple[int, float]:
    """Cell index (lower level, in [0, nz - 2]) and fraction in the cell of height ``z``.

    Below the lowest level the fraction is 0, above the highest 1 (the values of those levels).
    Uniform levels: computed. Otherwise one read of the table record of z's bin (the bins are
    narrower than the thinnest cell, so a record holds at most one level: a compare selects the
    cell below or above it). A NaN height gives a valid index and a NaN fraction.
    """
    if a[2 * G_Z_UNIFORM] != 0.0:
        u = z * _hl(a, G_INV_DZ) + _hl(a, G_CZ)
        top = np.float64(a[2 * G_Z_TOP])
        f = top if u > top else u  # NaN stays NaN
        f = 0.0 if f < 0.0 else f
        b = f if f > 0.0 else 0.0  # NaN -> 0
        k = int(b)
        kmax = int(a[2 * G_KZ_MAX])
        k = kmax if k > kmax else k
        return k, f - float(k)
    last = np.float64(a[2 * G_NL]) - 1.0
    zb = z * _hl(a, G_LUT_INV) + _hl(a, G_LUT_C)
    zb = zb if zb > 0.0 else 0.0  # NaN -> bin 0, the "below" record (the fraction stays NaN)
    zb = zb if zb < last else last
    r = np.uint64(int(a[2 * G_O_LUT])) + np.uint64(_REC) * np.uint64(int(zb))
    # both candidates are computed and the result selected (a load from a selected address
    # would put a second memory read on the chain)
    f0 = z * np.float64(a[r + np.uint64(1)]) + np.float64(a[r + np.uint64(2)])
    f1 = z * np.float64(a[r + np.uint64(4)]) + np.float64(a[r + np.uint64(5)])
    k = int(a[r + np.uint64(3)])
    dk = int(a[r + np.uint64(6)])
    if z >= np.float64(a[r]):
        return k + dk, f1
    return k, f0


@njit_inline
def _cell(
    a: np.ndarray, x: float, y: float, z: float
) -> tuple[int, float, float, float, float, float]:
    """Offset of the first corner of the cell of (x, y, z) in frame 0, and the weights.

    Returns ``(offset, gx, fx, gy, fy, fz)``: x weights (1 - f, f) times the amplification, y
    weights, z fraction.
    """
    kz, fz = _level(a, z)
    j0, fy = _periodic(
        y, _hl(a, G_INV_DY), _hl(a, G_CY), _hl(a, G_CBY),
        int(a[2 * G_NY]), np.float64(a[2 * G_NY]), np.float64(a[2 * G_INV_NY]),
    )  # fmt: skip
    i0, fx = _periodic(
        x, _hl(a, G_INV_DX), _hl(a, G_CX), _hl(a, G_CBX),
        int(a[2 * G_NX]), np.float64(a[2 * G_NX]), np.float64(a[2 * G_INV_NX]),
    )  # fmt: skip
    sz = int(a[2 * G_ST_Z])
    sy = int(a[2 * G_ST_Y])
    off = int(a[2 * G_O_FRAMES]) + kz * sz + j0 * sy + i0 * 3
    amp = _hl(a, G_AMP)
    return off, amp * (1.0 - fx), amp * fx, 1.0 - fy, fy, fz


@njit_inline
def _frame(a: np.ndarray, t: float) -> tuple[int, int, float]:
    """Frame k of flow time ``t``, the next frame k + 1 (mod n_frames) and the fraction [-]."""
    nt = int(a[2 * G_NT])
    k, ft = _periodic(
        t, _hl(a, G_INV_DT), _hl(a, G_CT), _hl(a, G_CBT),
        nt, np.float64(a[2 * G_NT]), np.float64(a[2 * G_INV_NT]),
    )  # fmt: skip
    k1 = k + 1
    k1 = 0 if k1 >= nt else k1
    return k, k1, ft


@njit_inline
def _start(a: np.ndarray, off: int, k: int) -> np.uint64:
    """Blob index of the first corner in frame ``k``, clamped into the blob (memory safety:
    only a non-finite or absurd position gets clamped)."""
    st_t = int(_hl(a, G_ST_T))
    pmax = np.uint64(int(_hl(a, G_B_MAX)))
    p = np.uint64(off + k * st_t)
    return pmax if p > pmax else p


@njit_inline
def _bilinear(
    a: np.ndarray, p: np.uint64, sy: np.uint64, gx: float, fx: float, gy: float, fy: float
) -> tuple[float, float, float]:
    """The three components blended over the 4 corners of one level, first corner at ``p``."""
    o = np.uint64(3)
    q = p + sy
    p1 = p + np.uint64(1)
    p2 = p + np.uint64(2)
    q1 = q + np.uint64(1)
    q2 = q + np.uint64(2)
    u = gy * (gx * a[p] + fx * a[p + o]) + fy * (gx * a[q] + fx * a[q + o])
    v = gy * (gx * a[p1] + fx * a[p1 + o]) + fy * (gx * a[q1] + fx * a[q1 + o])
    w = gy * (gx * a[p2] + fx * a[p2 + o]) + fy * (gx * a[q2] + fx * a[q2 + o])
    return u, v, w


@njit_inline
def gridded_hold_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """Trilinear in space, zero-order hold in time (the paper's rule).

    ``data = (blob,)``, one float32 array holding parameters, z table and padded frames
    (layout: the comment above :data:`G_INV_DX`). Inlined into the physics step by LLVM
    (``njit_inline``), like every sampler.
    """
    a = data[0]
    off, gx, fx, gy, fy, fz = _cell(a, x, y, z)
    k, _, _ = _frame(a, t)
    p = _start(a, off, k)
    sy = np.uint64(int(a[2 * G_ST_Y]))
    sz = np.uint64(int(a[2 * G_ST_Z]))
    u0, v0, w0 = _bilinear(a, p, sy, gx, fx, gy, fy)
    u1, v1, w1 = _bilinear(a, p + sz, sy, gx, fx, gy, fy)
    gz = 1.0 - fz
    return gz * u0 + fz * u1, gz * v0 + fz * v1, gz * w0 + fz * w1


@njit_inline
def gridded_linear_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """Trilinear in space, linear in time between frames k and k + 1 (mod n_frames).

    ``data`` as for :func:`gridded_hold_kernel`; 16 corners instead of 8.
    """
    a = data[0]
    off, gx, fx, gy, fy, fz = _cell(a, x, y, z)
    k, k1, ft = _frame(a, t)
    p = _start(a, off, k)
    q = _start(a, off, k1)
    sy = np.uint64(int(a[2 * G_ST_Y]))
    sz = np.uint64(int(a[2 * G_ST_Z]))
    gt = 1.0 - ft
    u0, v0, w0 = _bilinear(a, p, sy, gx, fx, gy, fy)
    u1, v1, w1 = _bilinear(a, q, sy, gx, fx, gy, fy)
    u2, v2, w2 = _bilinear(a, p + sz, sy, gx, fx, gy, fy)
    u3, v3, w3 = _bilinear(a, q + sz, sy, gx, fx, gy, fy)
    lu, lv, lw = gt * u0 + ft * u1, gt * v0 + ft * v1, gt * w0 + ft * w1  # lower level
    hu, hv, hw = gt * u2 + ft * u3, gt * v2 + ft * v3, gt * w2 + ft * w3  # upper level
    gz = 1.0 - fz
    return gz * lu + fz * hu, gz * lv + fz * hv, gz * lw + fz * hw


@njit
def sample_points(
    kernel: Any,
    data: Any,
    rng: np.ndarray,
    t: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    out: np.ndarray,
) -> None:
    """Evaluate ``kernel`` at the points ``(t[i], x[i], y[i], z[i])`` into ``out[i, :]`` [m/s]."""
    for i in range(t.shape[0]):
        u, v, w = kernel(data, rng, t[i], x[i], y[i], z[i])
        out[i, 0] = u
        out[i, 1] = v
        out[i, 2] = w


KERNELS: dict[str, Callable[..., tuple[float, float, float]]] = {
    "hold": gridded_hold_kernel,
    "linear": gridded_linear_kernel,
}


# ============================================================================ the wind source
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


class _ZAxis(NamedTuple):
    """How the sampler finds the cell of a height (see :func:`_z_tables`)."""

    uniform: bool
    inv_dz: float  # uniform: 1 / spacing [1/m]
    c: float  # uniform: -z_0 / spacing [-]
    table: NDArray[np.float32]  # non-uniform: (bins, _REC) records, else empty
    lut_inv: float  # non-uniform: bins per metre [1/m]
    lut_c: float  # non-uniform: bin offset [-]


def _z_tables(zk: NDArray[np.float64]) -> _ZAxis:
    """Cell lookup for levels ``zk`` (heights above the ground, kite coordinate, >= 2 levels).

    A uniform axis needs no table: cell and fraction follow from (z - z_0) / dz. Otherwise the
    heights are cut into uniform bins (bin 0 below ``zk[0]``, the last one from ``zk[-1]`` up)
    narrower than the thinnest cell, so that a bin contains at most one level. A bin's record is
    ``(top, A0, B0, k0, A1, B1, dk, 0)``: below ``top`` (the level inside the bin as float32, as
    the kernel compares it; +inf if none) the fraction is z A0 + B0 in cell k0, from it up z A1 +
    B1 in cell k0 + dk. The rows are: below the lowest level fraction 0 of cell 0, in cell k the
    affine map of the cell, above the highest level fraction 1 of the last cell.
    """
    nz = zk.size
    dz = np.diff(zk)
    span = float(zk[-1] - zk[0])
    step = span / (nz - 1)
    empty = np.zeros((0, _REC), dtype=np.float32)
    if float(np.max(np.abs(dz - step))) <= _UNIFORM_RTOL * step:
        return _ZAxis(True, 1.0 / step, -float(zk[0]) / step, empty, 0.0, 0.0)
    rows = np.zeros((nz + 1, 3))  # (A, B, k) of row r: r = 0 below, r = nz above
    rows[1:nz, 0] = 1.0 / dz
    rows[1:nz, 1] = -zk[:-1] / dz
    rows[1:nz, 2] = np.arange(nz - 1)
    rows[nz] = (0.0, 1.0, nz - 2)
    tops = zk.astype(np.float32).astype(np.float64)  # the row r + 1 starts at tops[r]
    n_bins = math.ceil(span / float(np.min(dz)) * (1.0 + 1e-3)) + 1
    while True:
        inv = n_bins / span
        edges = zk[0] + np.arange(n_bins + 1) / inv
        lo = np.searchsorted(tops, np.concatenate([[-np.inf], edges]), side="right")
        hi = np.searchsorted(tops, np.concatenate([edges, [np.inf]]), side="left")
        if int(np.max(hi - lo)) <= 1:
            break
        if n_bins >= 1 << 20:
            raise GriddedWindError(
                f"coordinate 'z': levels too close for the sampler's table (thinnest cell {float(np.min(dz)):g} m)"
            )
        n_bins = min(2 * n_bins, 1 << 20)
    table = np.zeros((n_bins + 2, _REC))
    table[:, 0] = np.where(hi > lo, tops[np.minimum(lo, nz - 1)], np.inf)
    table[:, 1:4] = rows[lo]
    table[:, 4:6] = rows[hi, :2]
    table[:, 6] = rows[hi, 2] - rows[lo, 2]  # the cell above the level, relative
    return _ZAxis(False, 0.0, 0.0, table.astype(np.float32), inv, 1.0 - float(zk[0]) * inv)


def _blob_layout(
    nt: int, zk: NDArray[np.float64], ny: int, nx: int
) -> tuple[_ZAxis, int, int, int]:
    """``(z axis, table offset, frames offset, blob length)`` for ``nt`` frames on levels ``zk``
    (heights above the ground, ground level included) of an ``ny`` x ``nx`` grid [elements]."""
    zt = _z_tables(zk)
    o_lut = -(-2 * N_G // _REC) * _REC  # table records aligned to 32 bytes
    o_frames = -(-(o_lut + zt.table.size) // 16) * 16  # frames aligned to 64 bytes
    return zt, o_lut, o_frames, o_frames + nt * zk.size * (ny + 1) * (nx + 1) * 3


def _held_levels(
    z: ArrayLike, z_offset: float, below_first_level: BelowFirstLevel, source: str
) -> tuple[NDArray[np.float64], bool]:
    """The levels the sampler holds (file coordinate) and whether a ground level was added."""
    if below_first_level not in ("wall", "clamp"):
        raise GriddedWindError(
            f"{source}: below_first_level = {below_first_level!r}; valid: wall, clamp"
        )
    if not math.isfinite(z_offset):
        raise GriddedWindError(f"{source}: z_offset = {z_offset!r} must be finite")
    zc = np.asarray(z, dtype=np.float64)
    if zc.ndim != 1 or zc.size < 1 or not np.all(np.isfinite(zc)) or not np.all(np.diff(zc) > 0):
        raise GriddedWindError(
            f"{source}: coordinate 'z' must be finite and strictly increasing, got {zc}"
        )
    wall = below_first_level == "wall" and zc[0] > z_offset
    if wall:
        zc = np.concatenate([[float(z_offset)], zc])
    if zc.size < 2:
        raise GriddedWindError(
            f"{source}: coordinate 'z': at least 2 levels are needed, got {zc.size}"
        )
    return zc, bool(wall)


def _hi_lo(values: NDArray[np.float64]) -> NDArray[np.float32]:
    """Each value as a (hi, lo) float32 pair with hi + lo = value to about 48 bits."""
    hi = values.astype(np.float32)
    lo = (values - hi.astype(np.float64)).astype(np.float32)
    return np.stack([hi, lo], axis=1).reshape(-1)


def _pad_periodic(a: NDArray[np.float32]) -> None:
    """Fill the periodic images (last y row and x column) of a padded frame array in place."""
    a[:, :, -1, :-1, :] = a[:, :, 0, :-1, :]
    a[:, :, :, -1, :] = a[:, :, :, 0, :]


class GriddedWind(WindSource):
    """Wind sampled from frames held in memory (see the module docstring for the rules).

    Parameters
    ----------
    frames
        Velocities, shape ``(n_frames, nz, ny, nx, 3)`` [m/s]; copied to float32.
    z
        Heights of the levels in the file's coordinate, strictly increasing, ``(nz,)`` [m].
    x0, dx, y0, dy
        First coordinate and spacing of the periodic x and y axes [m].
    dt_frame
        Time between frames [s].
    time_interpolation
        ``"hold"`` (zero-order hold, the paper) or ``"linear"``.
    amplification
        Factor on every component [-].
    random_time_offset
        If true, :attr:`time_offset_range` is the length of the series [s].
    z_offset
        Height of the ground in the file's z coordinate [m].
    below_first_level
        ``"wall"``: add a zero level at the ground if the lowest level is above it (no slip);
        ``"clamp"``: constant below the lowest level.
    source
        Where the frames came from (file name), for messages and :meth:`describe`.
    attrs
        Global attributes of the file (kept for :meth:`describe`).

    Notes
    -----
    The kernel's ``data`` is a tuple of one float32 array (the layout is described above
    :data:`G_INV_DX`): parameters, z tables and the frames ``(n_frames, nz, ny + 1, nx + 1,
    3)``, in which the periodic images of the first row and column are stored (about 3 %
    more memory) so that a sample never wraps between its corners.
    """

    kind = "gridded"

    def __init__(
        self,
        frames: ArrayLike,
        z: ArrayLike,
        *,
        x0: float,
        dx: float,
        y0: float,
        dy: float,
        dt_frame: float,
        time_interpolation: TimeInterpolation = "hold",
        amplification: float = 1.0,
        random_time_offset: bool = False,
        z_offset: float = 0.0,
        below_first_level: BelowFirstLevel = "wall",
        source: str = "<memory>",
        attrs: Mapping[str, Any] | None = None,
    ) -> None:
        arr = np.asarray(frames)
        if arr.ndim != 5 or arr.shape[4] != 3 or min(arr.shape[:4]) < 1:
            raise GriddedWindError(
                f"{source}: frames must have shape (time, z, y, x, 3), got {arr.shape}"
            )
        interior = self._allocate(
            arr.shape[0], z, arr.shape[2], arr.shape[3], z_offset, below_first_level, source
        )
        interior[...] = arr
        self._finish(
            x0=x0, dx=dx, y0=y0, dy=dy, dt_frame=dt_frame, time_interpolation=time_interpolation,
            amplification=amplification, random_time_offset=random_time_offset, z_offset=z_offset,
            below_first_level=below_first_level, source=source, attrs=attrs,
        )  # fmt: skip

    def _allocate(
        self,
        nt: int,
        z: ArrayLike,
        ny: int,
        nx: int,
        z_offset: float,
        below_first_level: BelowFirstLevel,
        source: str,
    ) -> NDArray[np.float32]:
        """Allocate the blob for ``nt`` frames on levels ``z``; return the view to fill.

        The view is ``(nt, nz, ny, nx, 3)``, the levels of the file (the added ground level,
        if any, is zero already).
        """
        zc, wall = _held_levels(z, z_offset, below_first_level, source)
        try:
            zt, o_lut, o_frames, size = _blob_layout(nt, zc - z_offset, ny, nx)
        except GriddedWindError as err:
            raise GriddedWindError(f"{source}: {err}") from None
        nz = zc.size
        blob = np.zeros(size, dtype=np.float32)
        blob[o_lut : o_lut + zt.table.size] = zt.table.reshape(-1)
        self._blob = blob
        self._z = zc
        self._wall = wall
        self._tables = (zt, o_lut)
        self._padded = blob[o_frames:].reshape(nt, nz, ny + 1, nx + 1, 3)
        return self._padded[:, int(wall) :, :ny, :nx, :]

    def _finish(
        self,
        *,
        x0: float,
        dx: float,
        y0: float,
        dy: float,
        dt_frame: float,
        time_interpolation: TimeInterpolation,
        amplification: float,
        random_time_offset: bool,
        z_offset: float,
        below_first_level: BelowFirstLevel,
        source: str,
        attrs: Mapping[str, Any] | None,
    ) -> None:
        """Check the options, fill the periodic images and the parameter header."""
        where = source
        if time_interpolation not in KERNELS:
            raise GriddedWindError(
                f"{where}: time_interpolation = {time_interpolation!r}; valid: {', '.join(KERNELS)}"
            )
        for name, val in (
            ("dx", dx),
            ("dy", dy),
            ("dt_frame", dt_frame),
            ("amplification", amplification),
        ):
            if not (math.isfinite(val) and val > 0):
                raise GriddedWindError(f"{where}: {name} = {val!r} must be finite and > 0")
        for name, val in (("x0", x0), ("y0", y0)):
            if not math.isfinite(val):
                raise GriddedWindError(f"{where}: {name} = {val!r} must be finite")
        padded = self._padded
        _pad_periodic(padded)
        nt, nz, ny1, nx1, _ = padded.shape
        ny, nx = ny1 - 1, nx1 - 1
        zt, o_lut = self._tables
        o_frames = self._blob.size - padded.size
        st_y = nx1 * 3
        st_z = ny1 * st_y
        par = np.zeros(N_G)
        for (g_inv, g_c, g_cb, g_n, g_inv_n), n, d, q0, bias in (
            ((G_INV_DX, G_CX, G_CBX, G_NX, G_INV_NX), nx, dx, x0, _BIAS_XY),
            ((G_INV_DY, G_CY, G_CBY, G_NY, G_INV_NY), ny, dy, y0, _BIAS_XY),
            ((G_INV_DT, G_CT, G_CBT, G_NT, G_INV_NT), nt, dt_frame, 0.0, _BIAS_T),
        ):
            par[g_inv], par[g_c], par[g_cb] = 1.0 / d, -q0 / d, bias * n - q0 / d
            par[g_n], par[g_inv_n] = n, 1.0 / n
        par[G_Z_UNIFORM], par[G_INV_DZ], par[G_CZ] = float(zt.uniform), zt.inv_dz, zt.c
        par[G_Z_TOP] = nz - 1
        par[G_LUT_INV], par[G_LUT_C] = zt.lut_inv, zt.lut_c
        par[G_NL], par[G_O_LUT] = zt.table.shape[0], o_lut
        par[G_AMP] = amplification
        par[G_ST_T], par[G_ST_Z], par[G_ST_Y] = nz * st_z, st_z, st_y
        par[G_KZ_MAX] = nz - 2
        par[G_B_MAX] = self._blob.size - 1 - (st_z + st_y + 3 + 2)
        par[G_O_FRAMES] = o_frames
        for g in (G_NX, G_NY, G_NT, G_ST_Z, G_ST_Y, G_Z_TOP, G_NL, G_O_LUT, G_O_FRAMES):
            if par[g] >= _F32_INT_LIMIT:
                raise GriddedWindError(
                    f"{where}: grid too large for the sampler (nz, ny, nx) = {(nz, ny, nx)}"
                )
        self._blob[: 2 * N_G] = _hi_lo(par)
        self._data: tuple[Any, ...] = (self._blob,)
        self._dx, self._dy, self._dt = float(dx), float(dy), float(dt_frame)
        self._x0, self._y0 = float(x0), float(y0)
        self.time_interpolation: TimeInterpolation = time_interpolation
        self.amplification = float(amplification)
        self.random_time_offset = bool(random_time_offset)
        self.z_offset = float(z_offset)
        self.below_first_level: BelowFirstLevel = below_first_level
        self.source = source
        self.attrs: dict[str, Any] = dict(attrs or {})

    # ------------------------------------------------------------------ WindSource interface
    @property
    def kernel(self) -> Callable[..., tuple[float, float, float]]:
        return KERNELS[self.time_interpolation]

    @property
    def data(self) -> tuple[Any, ...]:
        return self._data

    @property
    def time_offset_range(self) -> float:
        """The series length n_frames dt_frame [s] with ``random_time_offset``, else 0."""
        return self.period if self.random_time_offset else 0.0

    def describe(self) -> dict[str, Any]:
        nt, nz, ny, nx, _ = self.frames.shape
        return {
            "kind": self.kind,
            "source": self.source,
            "param_hash": str(self.attrs.get("param_hash", "")),
            "field_kind": str(self.attrs.get("kind", "")),
            "shape_tzyx": [int(nt), int(nz), int(ny), int(nx)],
            "dt_frame": self._dt,
            "x_period": self.x_period,
            "y_period": self.y_period,
            "z_levels": [float(self._z[0]), float(self._z[-1])],
            "time_interpolation": self.time_interpolation,
            "amplification": self.amplification,
            "random_time_offset": self.random_time_offset,
            "z_offset": self.z_offset,
            "below_first_level": self.below_first_level,
        }

    def with_options(
        self,
        *,
        time_interpolation: TimeInterpolation | None = None,
        random_time_offset: bool | None = None,
    ) -> GriddedWind:
        """A source sharing these frames (no copy) with another time rule or offset option.

        (The amplification lives in the shared data; build a new source to change it.)
        """
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        if time_interpolation is not None:
            if time_interpolation not in KERNELS:
                raise GriddedWindError(
                    f"{self.source}: time_interpolation = {time_interpolation!r}; valid: {', '.join(KERNELS)}"
                )
            new.time_interpolation = time_interpolation
        if random_time_offset is not None:
            new.random_time_offset = bool(random_time_offset)
        return new

    # ------------------------------------------------------------------ properties
    @property
    def frames(self) -> NDArray[np.float32]:
        """The held frames ``(n_frames, nz, ny, nx, 3)`` [m/s], a view without the periodic images."""
        return self._padded[:, :, :-1, :-1, :]

    @property
    def z(self) -> NDArray[np.float64]:
        """Held levels in the file's z coordinate [m] (with the added ground level, if any)."""
        return self._z

    @property
    def n_frames(self) -> int:
        """Number of frames [-]."""
        return int(self._padded.shape[0])

    @property
    def dt_frame(self) -> float:
        """Time between frames [s]."""
        return self._dt

    @property
    def period(self) -> float:
        """Length of the series, after which the flow clock wraps [s]."""
        return self.n_frames * self._dt

    @property
    def x_period(self) -> float:
        """Streamwise period of the box [m]."""
        return (int(self._padded.shape[3]) - 1) * self._dx

    @property
    def y_period(self) -> float:
        """Spanwise period of the box [m]."""
        return (int(self._padded.shape[2]) - 1) * self._dy

    @property
    def resident_bytes(self) -> int:
        """Bytes held in memory by the sampler's data (frames and tables) [B]."""
        return int(self._blob.nbytes)

    # ------------------------------------------------------------------ helpers
    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
        """Wind at many points (broadcast together) through the compiled kernel, ``(..., 3)`` [m/s].

        ``z`` is the height above the ground [m], as the physics passes it.
        """
        tb, xb, yb, zb = np.broadcast_arrays(
            *(np.asarray(q, dtype=np.float64) for q in (t, x, y, z))
        )
        shape = tb.shape
        out = np.empty((tb.size, 3))
        rng = seed_states(0, 1)[0]
        sample_points(
            self.kernel, self._data, rng,
            np.ascontiguousarray(tb.ravel()), np.ascontiguousarray(xb.ravel()),
            np.ascontiguousarray(yb.ravel()), np.ascontiguousarray(zb.ravel()), out,
        )  # fmt: skip
        return out.reshape((*shape, 3))

    @classmethod
    def from_dataset(
        cls,
        ds: xr.Dataset,
        *,
        z_max: float | None = None,
        time_interpolation: TimeInterpolation = "hold",
        amplification: float = 1.0,
        random_time_offset: bool = False,
        z_offset: float = 0.0,
        below_first_level: BelowFirstLevel = "wall",
        source: str = "<dataset>",
    ) -> GriddedWind:
        """Validate a dataset in the file format and hold the levels the kite can reach.

        ``z_max`` is the highest height above the ground the kite can reach [m] (normally the
        tether length); levels up to the first one at or above it are kept (one cell beyond),
        together with the highest level at or below the ground. ``None`` keeps every level.
        The values are read in pieces straight into the resident array (peak memory is the
        resident array plus about 64 MB).
        """
        geom = validate_dataset(ds, source)
        z_all = geom["z"]
        lo, hi = level_range(z_all, z_max, z_offset)
        obj = object.__new__(cls)
        interior = obj._allocate(
            ds.sizes["time"], z_all[lo : hi + 1], ds.sizes["y"], ds.sizes["x"], z_offset,
            below_first_level, source,
        )  # fmt: skip
        _read_frames(ds, slice(lo, hi + 1), source, interior)
        obj._finish(
            x0=geom["x0"], dx=geom["dx"], y0=geom["y0"], dy=geom["dy"], dt_frame=geom["dt"],
            time_interpolation=time_interpolation, amplification=amplification,
            random_time_offset=random_time_offset, z_offset=z_offset,
            below_first_level=below_first_level, source=source, attrs=dict(ds.attrs),
        )  # fmt: skip
        return obj

    @classmethod
    def from_config(cls, cfg: GriddedWindConfig) -> GriddedWind:
        """Load the file named by a ``kind = "gridded"`` configuration section."""
        return load_gridded(
            cfg.path,
            z_max=cfg.z_max_m,
            time_interpolation=cfg.time_interpolation,
            amplification=cfg.amplification,
            random_time_offset=cfg.random_time_offset,
            z_offset=cfg.z_offset,
            below_first_level=cfg.below_first_level,
        )


# ============================================================================ validation and IO
def level_range(
    z: NDArray[np.float64], z_max: float | None, z_offset: float = 0.0
) -> tuple[int, int]:
    """First and last index of the levels to hold for heights in [0, ``z_max``] above ground [m].

    Keeps the highest level at or below the ground and the lowest level at or above ``z_max``
    (one cell beyond each end), and at least two levels when there are two.
    """
    lo = 0
    below = np.nonzero(z <= z_offset)[0]
    if below.size:
        lo = int(below[-1])
    hi = z.size - 1
    if z_max is not None:
        above = np.nonzero(z >= z_max + z_offset)[0]
        if above.size:
            hi = int(above[0])
    if z.size > 1:
        hi = max(hi, lo + 1)
        lo = min(lo, hi - 1)
    return lo, hi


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


def _read_frames(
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
    _read_frames(ds, slice(0, ds.sizes["z"]), where)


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


def load_gridded(
    path: str | Path,
    *,
    z_max: float | None = None,
    time_interpolation: TimeInterpolation = "hold",
    amplification: float = 1.0,
    random_time_offset: bool = False,
    z_offset: float = 0.0,
    below_first_level: BelowFirstLevel = "wall",
) -> GriddedWind:
    """Read, validate and hold a gridded wind file (see :meth:`GriddedWind.from_dataset`).

    Raises :class:`GriddedWindError` naming the file and the variable for a missing variable,
    wrong dims or units, a non-monotonic or non-uniform axis, a period that does not match the
    spacing, or non-finite velocities in the levels that are held.
    """
    p = Path(path)
    with open_gridded(p) as ds:
        return GriddedWind.from_dataset(
            ds,
            z_max=z_max,
            time_interpolation=time_interpolation,
            amplification=amplification,
            random_time_offset=random_time_offset,
            z_offset=z_offset,
            below_first_level=below_first_level,
            source=str(p),
        )


def _version() -> str:
    try:
        return metadata.version("kitetow")
    except metadata.PackageNotFoundError:
        return "unknown"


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
) -> xr.Dataset:
    """Build a dataset in the gridded format from arrays ``(time, z, y, x)`` [m/s] and axes [s, m].

    ``x_period`` and ``y_period`` default to n dx of the (uniform) axes; ``params`` is stored
    as JSON with its hash (:func:`kitetow.wind.cache.param_digest`); ``attrs`` are added.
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
            {"units": VELOCITY_UNITS, "long_name": f"{name} velocity component"},
        )
    coords = {
        name: (name, axes[name], {"units": _COORD_UNITS[name]})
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
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    with contextlib.suppress(OSError):  # make the rename durable (not supported everywhere)
        dir_fd = os.open(p.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return p


def resident_bytes_estimate(
    nt: int,
    z: int | ArrayLike,
    ny: int,
    nx: int,
    *,
    z_offset: float = 0.0,
    below_first_level: BelowFirstLevel = "wall",
) -> int:
    """Bytes the sampler holds for ``nt`` frames on an ``ny`` x ``nx`` grid [B].

    ``z`` is the file's levels that are held (:func:`level_range`) [m], or their number for a
    uniform axis starting at the ground. Computed by the functions that lay out the loader's
    array, so it equals :attr:`GriddedWind.resident_bytes` of that data.
    """
    levels = np.arange(float(z)) if np.ndim(z) == 0 else np.asarray(z, dtype=np.float64)  # type: ignore[arg-type]
    zc, _ = _held_levels(levels, z_offset, below_first_level, "<estimate>")
    return 4 * _blob_layout(int(nt), zc - z_offset, int(ny), int(nx))[3]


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
