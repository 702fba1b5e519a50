"""The sampler's data blob: one float32 array of parameters, z lookup table and padded frames.

Everything here is plain numpy, run once when a source is built: which levels are held
(:func:`level_range`, :func:`held_levels`), the cell lookup of the z axis (:func:`z_tables`),
where each part of the blob starts (:func:`blob_layout`), the parameter header the compiled
samplers read (:func:`header`) and the memory it all takes (:func:`resident_bytes_estimate`).
The samplers (:mod:`kitetow.wind.gridded.samplers`) read the blob through the ``G_*`` indices.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kitetow.wind.gridded.errors import GriddedWindError

if TYPE_CHECKING:
    from kitetow.wind.gridded.samplers import BelowFirstLevel

# ----------------------------------------------------------------------------- the data blob
# The kernel's data is ONE float32 array (a tuple of one array, like the constant wind), laid
# out as
#   [0, 2 N_G)              the parameters G_*, each as a (hi, lo) float32 pair, value = hi + lo
#                           (about 48 significant bits); the kernels read the lo part only where
#                           float32 is not enough (_HI_LO)
#   [G_O_LUT, +REC G_NL)  the z lookup table of a non-uniform z axis (empty for a uniform one):
#                           one record of REC floats per bin, see z_tables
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
REC = 8  # floats per table record: top, (A, B, k) below it, (A, B, dk) from it up, padding
#: Multiples of the period added to x and y cells (exact for |x| < 4e6 cells) and to frames.
_BIAS_XY = float(2**22)
_BIAS_T = float(2**10)
_UNIFORM_RTOL = 1e-9  # a z axis is uniform when its spacings agree to this (relative)


class ZAxis(NamedTuple):
    """How the sampler finds the cell of a height (see :func:`z_tables`)."""

    uniform: bool
    inv_dz: float  # uniform: 1 / spacing [1/m]
    c: float  # uniform: -z_0 / spacing [-]
    table: NDArray[np.float32]  # non-uniform: (bins, REC) records, else empty
    lut_inv: float  # non-uniform: bins per metre [1/m]
    lut_c: float  # non-uniform: bin offset [-]


def z_tables(zk: NDArray[np.float64]) -> ZAxis:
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
    empty = np.zeros((0, REC), dtype=np.float32)
    if float(np.max(np.abs(dz - step))) <= _UNIFORM_RTOL * step:
        return ZAxis(True, 1.0 / step, -float(zk[0]) / step, empty, 0.0, 0.0)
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
    table = np.zeros((n_bins + 2, REC))
    table[:, 0] = np.where(hi > lo, tops[np.minimum(lo, nz - 1)], np.inf)
    table[:, 1:4] = rows[lo]
    table[:, 4:6] = rows[hi, :2]
    table[:, 6] = rows[hi, 2] - rows[lo, 2]  # the cell above the level, relative
    return ZAxis(False, 0.0, 0.0, table.astype(np.float32), inv, 1.0 - float(zk[0]) * inv)


def blob_layout(nt: int, zk: NDArray[np.float64], ny: int, nx: int) -> tuple[ZAxis, int, int, int]:
    """``(z axis, table offset, frames offset, blob length)`` for ``nt`` frames on levels ``zk``
    (heights above the ground, ground level included) of an ``ny`` x ``nx`` grid [elements]."""
    zt = z_tables(zk)
    o_lut = -(-2 * N_G // REC) * REC  # table records aligned to 32 bytes
    o_frames = -(-(o_lut + zt.table.size) // 16) * 16  # frames aligned to 64 bytes
    return zt, o_lut, o_frames, o_frames + nt * zk.size * (ny + 1) * (nx + 1) * 3


def held_levels(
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


def hi_lo(values: NDArray[np.float64]) -> NDArray[np.float32]:
    """Each value as a (hi, lo) float32 pair with hi + lo = value to about 48 bits."""
    hi = values.astype(np.float32)
    lo = (values - hi.astype(np.float64)).astype(np.float32)
    return np.stack([hi, lo], axis=1).reshape(-1)


def pad_periodic(a: NDArray[np.float32]) -> None:
    """Fill the periodic images (last y row and x column) of a padded frame array in place."""
    a[:, :, -1, :-1, :] = a[:, :, 0, :-1, :]
    a[:, :, :, -1, :] = a[:, :, :, 0, :]


def header(
    blob_size: int,
    padded_shape: tuple[int, ...],
    zt: ZAxis,
    o_lut: int,
    *,
    x0: float,
    dx: float,
    y0: float,
    dy: float,
    dt_frame: float,
    amplification: float,
    where: str,
) -> NDArray[np.float32]:
    """The parameter header ``[0, 2 N_G)`` of a blob of ``blob_size`` elements, as hi/lo pairs.

    ``padded_shape`` is ``(nt, nz, ny + 1, nx + 1, 3)``, the frames at the end of the blob;
    ``zt`` and ``o_lut`` are the z axis and table offset of :func:`blob_layout`; ``x0, dx, y0,
    dy`` [m], ``dt_frame`` [s] and ``amplification`` [-] are checked by the caller. Raises
    :class:`GriddedWindError` (naming ``where``) for a grid too large for float32 indices.
    """
    nt, nz, ny1, nx1, _ = padded_shape
    ny, nx = ny1 - 1, nx1 - 1
    o_frames = blob_size - int(np.prod(padded_shape))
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
    par[G_B_MAX] = blob_size - 1 - (st_z + st_y + 3 + 2)
    par[G_O_FRAMES] = o_frames
    for g in (G_NX, G_NY, G_NT, G_ST_Z, G_ST_Y, G_Z_TOP, G_NL, G_O_LUT, G_O_FRAMES):
        if par[g] >= _F32_INT_LIMIT:
            raise GriddedWindError(
                f"{where}: grid too large for the sampler (nz, ny, nx) = {(nz, ny, nx)}"
            )
    return hi_lo(par)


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
    zc, _ = held_levels(levels, z_offset, below_first_level, "<estimate>")
    return 4 * blob_layout(int(nt), zc - z_offset, int(ny), int(nx))[3]
