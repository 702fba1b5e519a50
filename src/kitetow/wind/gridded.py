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

Memory: the frames are held as one float32 array ``(time, z, y, x, 3)`` (the three components
of a grid point are adjacent, so one trilinear sample reads 4 short runs of memory per frame),
restricted to the heights the kite can reach (``z_max``). :attr:`GriddedWind.resident_bytes`
reports the size.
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
from typing import TYPE_CHECKING, Any, Literal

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
# The kernel's data is ONE float32 array (a tuple of one array, like the constant wind): the
# physics step calls the sampler as a real function (it is an argument, so it is not inlined),
# and the generated code increments and decrements the reference count of every array in the
# tuple around each call (atomic operations, once per 1 ms step). Its layout:
#   [0, 2 N_G)            the parameters G_*, each as a (hi, lo) float32 pair, value = hi + lo
#                         (about 48 significant bits); the kernels read the lo part only where
#                         float32 is not enough (_HI_LO), to keep the instruction count low
#   [O_ROWS, +3 (nz+1))   the z rows (top, A, B), see _z_tables
#   [G_O_LUT, +G_NL)      the z lookup table (row numbers, exact in float32)
#   [G_O_FRAMES, ...)     the padded frames (t, z, y + 1, x + 1, 3), C order
# A periodic coordinate q maps to s = q inv_d + c, with c = BIAS n - q0 inv_d, so that s >= 0
# and the cell is trunc(s) mod n without a floor or an integer division (see _wrap).
G_INV_DX, G_CX, G_NX, G_INV_NX = 0, 1, 2, 3  # 1/dx [1/m], offset [-], nx [-], 1/nx [-]
G_INV_DY, G_CY, G_NY, G_INV_NY = 4, 5, 6, 7
G_INV_DT, G_CT, G_NT, G_INV_NT = 8, 9, 10, 11  # 1/dt_frame [1/s], offset, n_frames, 1/n_frames
G_LUT_INV, G_LUT_C = 12, 13  # z lookup table: bin = trunc(z * G_LUT_INV + G_LUT_C) [1/m, -]
G_AMP = 14  # amplification [-]
G_ST_T, G_ST_Z, G_ST_Y = 15, 16, 17  # element strides of a frame, a level and a row [-]
G_KZ_MAX = 18  # index of the highest cell, nz - 2 [-]
G_B_MAX = 19  # largest valid index of a sample's first corner (memory safety) [-]
G_O_LUT, G_NL, G_O_FRAMES = 20, 21, 22  # offset and length of the table, offset of the frames
N_G = 23
O_ROWS = 2 * N_G
#: Parameters read as hi + lo; the others are read as float32 (integers below 2**24, checked).
_HI_LO = (G_INV_DX, G_CX, G_INV_DY, G_CY, G_INV_DT, G_CT, G_ST_T, G_B_MAX)
_F32_INT_LIMIT = 2**24
#: Multiples of the period added to x and y cells (exact for |x| < 4e6 cells) and to frames.
_BIAS_XY = float(2**22)
_BIAS_T = float(2**10)
_S_LIMIT = 1.0e15  # |s| beyond this is clamped before the conversion to an integer


class GriddedWindError(ValueError):
    """A gridded wind file or array is invalid; the message names the file and the variable."""


# ============================================================================ compiled kernels
@njit_inline
def _wrap(q: float, inv_d: float, c: float, n: int, inv_n: float) -> tuple[int, float]:
    """Periodic cell index in [0, n) and fraction in the cell of coordinate ``q``.

    ``s = q inv_d + c`` is positive for every coordinate in range, so truncation is the floor;
    ``trunc(s / n)`` computed in floating point may be off by one next to a multiple of n,
    which the two corrections fix.
    """
    s = q * inv_d + c
    sc = s if s > -_S_LIMIT else -_S_LIMIT  # a non-finite or absurd coordinate still gives a
    sc = sc if sc < _S_LIMIT else _S_LIMIT  # valid index (its fraction stays NaN / meaningless)
    i = int(sc)
    m = int(sc * inv_n)
    i0 = i - m * n
    if i0 >= n:
        i0 -= n
    if i0 < 0:
        i0 += n
    i0 = 0 if i0 < 0 else i0
    i0 = n - 1 if i0 >= n else i0
    return i0, s - float(i)


@njit_inline
def gridded_hold_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """Trilinear in space, zero-order hold in time (the paper's rule).

    ``data = (blob,)``, one float32 array holding parameters, z tables and padded frames
    (layout: the comment above :data:`G_INV_DX`). Inlined into the physics step at numba-IR
    level (``njit_inline``), like every sampler.
    """
    a = data[0]
    # height: table bin -> row (below / cell / above), then the affine fraction of that row
    nl = int(np.float64(a[2 * G_NL]))
    o_lut = int(np.float64(a[2 * G_O_LUT]))
    lut_inv = np.float64(a[2 * G_LUT_INV])
    lut_c = np.float64(a[2 * G_LUT_C])
    zb: float = z * lut_inv + lut_c
    zb = zb if zb > -1.0 else -1.0  # also maps NaN to the "below" row (fz stays NaN)
    zb = zb if zb < _S_LIMIT else _S_LIMIT
    b = int(zb)
    b = 0 if b < 0 else b
    b = nl - 1 if b > nl - 1 else b
    r = int(a[o_lut + b])
    # rarely a step: the bins are no wider than a cell; the last row starts at +inf
    while z >= np.float64(a[O_ROWS + 3 * r]):
        r += 1
    fz = z * np.float64(a[O_ROWS + 3 * r + 1]) + np.float64(a[O_ROWS + 3 * r + 2])
    kz = r - 1
    kz = 0 if kz < 0 else kz
    kmax = int(np.float64(a[2 * G_KZ_MAX]))
    kz = kmax if kz > kmax else kz
    j0, fy = _wrap(
        y,
        np.float64(a[2 * G_INV_DY]) + np.float64(a[2 * G_INV_DY + 1]),
        np.float64(a[2 * G_CY]) + np.float64(a[2 * G_CY + 1]),
        int(np.float64(a[2 * G_NY])),
        np.float64(a[2 * G_INV_NY]),
    )
    i0, fx = _wrap(
        x,
        np.float64(a[2 * G_INV_DX]) + np.float64(a[2 * G_INV_DX + 1]),
        np.float64(a[2 * G_CX]) + np.float64(a[2 * G_CX + 1]),
        int(np.float64(a[2 * G_NX])),
        np.float64(a[2 * G_INV_NX]),
    )
    k, _ = _wrap(
        t,
        np.float64(a[2 * G_INV_DT]) + np.float64(a[2 * G_INV_DT + 1]),
        np.float64(a[2 * G_CT]) + np.float64(a[2 * G_CT + 1]),
        int(np.float64(a[2 * G_NT])),
        np.float64(a[2 * G_INV_NT]),
    )
    st_t = int(np.float64(a[2 * G_ST_T]) + np.float64(a[2 * G_ST_T + 1]))
    sz = int(np.float64(a[2 * G_ST_Z]))
    sy = int(np.float64(a[2 * G_ST_Y]))
    o_frames = int(np.float64(a[2 * G_O_FRAMES]))
    pmax = np.uint64(int(np.float64(a[2 * G_B_MAX]) + np.float64(a[2 * G_B_MAX + 1])))
    p = np.uint64(o_frames + k * st_t + kz * sz + j0 * sy + i0 * 3)
    p = pmax if p > pmax else p  # only a non-finite position gets here; keeps reads in bounds
    p01 = p + np.uint64(sy)
    p10 = p + np.uint64(sz)
    p11 = p10 + np.uint64(sy)
    amp = np.float64(a[2 * G_AMP])
    gz = amp * (1.0 - fz)
    fz = amp * fz
    gy = 1.0 - fy
    gx = 1.0 - fx
    w00 = gz * gy
    w01 = gz * fy
    w10 = fz * gy
    w11 = fz * fy
    c000 = w00 * gx
    c001 = w00 * fx
    c010 = w01 * gx
    c011 = w01 * fx
    c100 = w10 * gx
    c101 = w10 * fx
    c110 = w11 * gx
    c111 = w11 * fx
    o = np.uint64(3)
    one = np.uint64(1)
    u = ((c000 * a[p] + c001 * a[p + o]) + (c010 * a[p01] + c011 * a[p01 + o])) + (
        (c100 * a[p10] + c101 * a[p10 + o]) + (c110 * a[p11] + c111 * a[p11 + o])
    )
    p += one
    p01 += one
    p10 += one
    p11 += one
    v = ((c000 * a[p] + c001 * a[p + o]) + (c010 * a[p01] + c011 * a[p01 + o])) + (
        (c100 * a[p10] + c101 * a[p10 + o]) + (c110 * a[p11] + c111 * a[p11 + o])
    )
    p += one
    p01 += one
    p10 += one
    p11 += one
    w = ((c000 * a[p] + c001 * a[p + o]) + (c010 * a[p01] + c011 * a[p01 + o])) + (
        (c100 * a[p10] + c101 * a[p10 + o]) + (c110 * a[p11] + c111 * a[p11 + o])
    )
    return u, v, w


@njit_inline
def gridded_linear_kernel(
    data: Any, rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """Trilinear in space, linear in time between frames k and k + 1 (mod n_frames).

    ``data`` as for :func:`gridded_hold_kernel`; 16 corners instead of 8.
    """
    a = data[0]
    nl = int(np.float64(a[2 * G_NL]))
    o_lut = int(np.float64(a[2 * G_O_LUT]))
    lut_inv = np.float64(a[2 * G_LUT_INV])
    lut_c = np.float64(a[2 * G_LUT_C])
    zb: float = z * lut_inv + lut_c
    zb = zb if zb > -1.0 else -1.0  # also maps NaN to the "below" row (fz stays NaN)
    zb = zb if zb < _S_LIMIT else _S_LIMIT
    b = int(zb)
    b = 0 if b < 0 else b
    b = nl - 1 if b > nl - 1 else b
    r = int(a[o_lut + b])
    while z >= np.float64(a[O_ROWS + 3 * r]):
        r += 1
    fz = z * np.float64(a[O_ROWS + 3 * r + 1]) + np.float64(a[O_ROWS + 3 * r + 2])
    kz = r - 1
    kz = 0 if kz < 0 else kz
    kmax = int(np.float64(a[2 * G_KZ_MAX]))
    kz = kmax if kz > kmax else kz
    j0, fy = _wrap(
        y,
        np.float64(a[2 * G_INV_DY]) + np.float64(a[2 * G_INV_DY + 1]),
        np.float64(a[2 * G_CY]) + np.float64(a[2 * G_CY + 1]),
        int(np.float64(a[2 * G_NY])),
        np.float64(a[2 * G_INV_NY]),
    )
    i0, fx = _wrap(
        x,
        np.float64(a[2 * G_INV_DX]) + np.float64(a[2 * G_INV_DX + 1]),
        np.float64(a[2 * G_CX]) + np.float64(a[2 * G_CX + 1]),
        int(np.float64(a[2 * G_NX])),
        np.float64(a[2 * G_INV_NX]),
    )
    nt = int(np.float64(a[2 * G_NT]))
    k, ft = _wrap(
        t,
        np.float64(a[2 * G_INV_DT]) + np.float64(a[2 * G_INV_DT + 1]),
        np.float64(a[2 * G_CT]) + np.float64(a[2 * G_CT + 1]),
        nt,
        np.float64(a[2 * G_INV_NT]),
    )
    k1 = k + 1
    k1 = 0 if k1 == nt else k1
    st_t = int(np.float64(a[2 * G_ST_T]) + np.float64(a[2 * G_ST_T + 1]))
    sz = int(np.float64(a[2 * G_ST_Z]))
    sy = int(np.float64(a[2 * G_ST_Y]))
    o_frames = int(np.float64(a[2 * G_O_FRAMES]))
    pmax = np.uint64(int(np.float64(a[2 * G_B_MAX]) + np.float64(a[2 * G_B_MAX + 1])))
    cell = o_frames + kz * sz + j0 * sy + i0 * 3
    p = np.uint64(cell + k * st_t)
    p = pmax if p > pmax else p
    q = np.uint64(cell + k1 * st_t)
    q = pmax if q > pmax else q
    p01 = p + np.uint64(sy)
    p10 = p + np.uint64(sz)
    p11 = p10 + np.uint64(sy)
    q01 = q + np.uint64(sy)
    q10 = q + np.uint64(sz)
    q11 = q10 + np.uint64(sy)
    amp = np.float64(a[2 * G_AMP])
    gt = amp * (1.0 - ft)
    ft = amp * ft
    gz = 1.0 - fz
    gy = 1.0 - fy
    gx = 1.0 - fx
    w00 = gz * gy
    w01 = gz * fy
    w10 = fz * gy
    w11 = fz * fy
    c000 = w00 * gx
    c001 = w00 * fx
    c010 = w01 * gx
    c011 = w01 * fx
    c100 = w10 * gx
    c101 = w10 * fx
    c110 = w11 * gx
    c111 = w11 * fx
    o = np.uint64(3)
    one = np.uint64(1)
    res0 = 0.0
    res1 = 0.0
    res2 = 0.0
    for c in range(3):
        s0 = ((c000 * a[p] + c001 * a[p + o]) + (c010 * a[p01] + c011 * a[p01 + o])) + (
            (c100 * a[p10] + c101 * a[p10 + o]) + (c110 * a[p11] + c111 * a[p11 + o])
        )
        s1 = ((c000 * a[q] + c001 * a[q + o]) + (c010 * a[q01] + c011 * a[q01 + o])) + (
            (c100 * a[q10] + c101 * a[q10 + o]) + (c110 * a[q11] + c111 * a[q11 + o])
        )
        val = gt * s0 + ft * s1
        if c == 0:
            res0 = val
        elif c == 1:
            res1 = val
        else:
            res2 = val
        p += one
        p01 += one
        p10 += one
        p11 += one
        q += one
        q01 += one
        q10 += one
        q11 += one
    return res0, res1, res2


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


def _z_tables(
    zk: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """Rows and lookup table for levels ``zk`` (heights above the ground, kite coordinate).

    Row 0 is "below the lowest level" (fraction 0 of cell 0), rows 1..nz-1 are the cells
    (fraction = z A + B), row nz is "above the highest level" (fraction 1 of the last cell);
    each row also holds the height where the next row starts (+inf for the last). The table
    maps a uniform bin of height, no wider than the thinnest cell, to the row at its bottom.
    Returns ``(rows (nz+1, 3), table, bins per metre, bin offset)``.
    """
    nz = zk.size
    rows = np.zeros((nz + 1, 3))
    rows[0] = (zk[0], 0.0, 0.0)
    dz = np.diff(zk)
    rows[1:nz, 0] = zk[1:]
    rows[1:nz, 1] = 1.0 / dz
    rows[1:nz, 2] = -zk[:-1] / dz
    rows[nz] = (np.inf, 0.0, 1.0)
    span = float(zk[-1] - zk[0])
    n_bins = int(min(max(math.ceil(span / float(np.min(dz))) + 1, 2), 1 << 20))
    inv = n_bins / span
    edges = zk[0] + np.arange(n_bins) / inv
    cells = np.clip(np.searchsorted(zk, edges, side="right") - 1, 0, nz - 2)
    lut = np.concatenate([[0], cells + 1, [nz]]).astype(np.float64)
    return rows, lut, inv, 1.0 - float(zk[0]) * inv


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
        if below_first_level not in ("wall", "clamp"):
            raise GriddedWindError(
                f"{source}: below_first_level = {below_first_level!r}; valid: wall, clamp"
            )
        if not math.isfinite(z_offset):
            raise GriddedWindError(f"{source}: z_offset = {z_offset!r} must be finite")
        zc = np.asarray(z, dtype=np.float64)
        if (
            zc.ndim != 1
            or zc.size < 1
            or not np.all(np.isfinite(zc))
            or not np.all(np.diff(zc) > 0)
        ):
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
        rows, lut, lut_inv, lut_c = _z_tables(zc - z_offset)
        nz = zc.size
        o_lut = O_ROWS + rows.size
        o_frames = -(-(o_lut + lut.size) // 16) * 16  # 64-byte aligned start of the frames
        n_frames_el = nt * nz * (ny + 1) * (nx + 1) * 3
        blob = np.zeros(o_frames + n_frames_el, dtype=np.float32)
        blob[O_ROWS:o_lut] = rows.reshape(-1).astype(np.float32)
        blob[o_lut : o_lut + lut.size] = lut.astype(np.float32)
        self._blob = blob
        self._z = zc
        self._wall = wall
        self._tables = (lut_inv, lut_c, o_lut, int(lut.size), o_frames)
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
        lut_inv, lut_c, o_lut, n_lut, o_frames = self._tables
        st_y = nx1 * 3
        st_z = ny1 * st_y
        par = np.zeros(N_G)
        par[G_INV_DX], par[G_CX], par[G_NX], par[G_INV_NX] = (
            1.0 / dx,
            _BIAS_XY * nx - x0 / dx,
            nx,
            1.0 / nx,
        )
        par[G_INV_DY], par[G_CY], par[G_NY], par[G_INV_NY] = (
            1.0 / dy,
            _BIAS_XY * ny - y0 / dy,
            ny,
            1.0 / ny,
        )
        par[G_INV_DT], par[G_CT], par[G_NT], par[G_INV_NT] = (
            1.0 / dt_frame,
            _BIAS_T * nt,
            nt,
            1.0 / nt,
        )
        par[G_LUT_INV], par[G_LUT_C] = lut_inv, lut_c
        par[G_AMP] = amplification
        par[G_ST_T], par[G_ST_Z], par[G_ST_Y] = nz * st_z, st_z, st_y
        par[G_KZ_MAX] = nz - 2
        par[G_B_MAX] = self._blob.size - 1 - (st_z + st_y + 3 + 2)
        par[G_O_LUT], par[G_NL], par[G_O_FRAMES] = o_lut, n_lut, o_frames
        for g in (G_NX, G_NY, G_NT, G_ST_Z, G_ST_Y, G_KZ_MAX, G_O_LUT, G_NL, G_O_FRAMES):
            if par[g] >= _F32_INT_LIMIT:
                raise GriddedWindError(
                    f"{where}: grid too large for the sampler (nz, ny, nx) = {(nz, ny, nx)}"
                )
        self._blob[:O_ROWS] = _hi_lo(par)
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
            z_max=cfg.z_max,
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
    if ds.sizes["time"] < 1 or ds.sizes["y"] < 1 or ds.sizes["x"] < 1:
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


def resident_bytes_estimate(nt: int, nz: int, ny: int, nx: int) -> int:
    """Bytes the sampler holds for ``nt`` frames of ``nz`` levels on an ``ny`` x ``nx`` grid [B]."""
    return int(nt * nz * (ny + 1) * (nx + 1) * 3 * 4)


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
        nz = hi - lo + 1 + (1 if z[lo] > 0 else 0)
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
            "resident_bytes": resident_bytes_estimate(nt, nz, ny, nx),
            "full_bytes": resident_bytes_estimate(nt, z.size + (1 if z[0] > 0 else 0), ny, nx),
        }
