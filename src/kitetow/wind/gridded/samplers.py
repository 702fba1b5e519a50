"""The compiled gridded-wind samplers and the options that choose and shape them.

:func:`gridded_hold_kernel` and :func:`gridded_linear_kernel` are the samplers
``kernel(data, rng, t, x, y, z) -> (u, v, w)`` of :class:`~kitetow.wind.gridded.GriddedWind`;
``data = (blob,)`` is laid out by :mod:`kitetow.wind.gridded.layout`. :class:`SamplingOptions`
is the one record of how a source samples its frames (time rule, amplification, time offset,
ground height, rule below the first level); :data:`KERNELS` maps the time rule to its sampler.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, NamedTuple, TypedDict

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_inline, prefetch
from kitetow.wind.gridded.errors import GriddedWindError
from kitetow.wind.gridded.layout import (
    G_AMP,
    G_B_MAX,
    G_CBT,
    G_CBX,
    G_CBY,
    G_CT,
    G_CX,
    G_CY,
    G_CZ,
    G_INV_DT,
    G_INV_DX,
    G_INV_DY,
    G_INV_DZ,
    G_INV_NT,
    G_INV_NX,
    G_INV_NY,
    G_KZ_MAX,
    G_LUT_C,
    G_LUT_INV,
    G_NL,
    G_NT,
    G_NX,
    G_NY,
    G_O_FRAMES,
    G_O_LUT,
    G_ST_T,
    G_ST_Y,
    G_ST_Z,
    G_Z_TOP,
    G_Z_UNIFORM,
    REC,
)

if TYPE_CHECKING:
    from kitetow.config import GriddedWindConfig

TimeInterpolation = Literal["hold", "linear"]
BelowFirstLevel = Literal["wall", "clamp"]

_S_LIMIT = 1.0e15  # |s| beyond this is clamped before the conversion to an integer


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
    r = np.uint64(int(a[2 * G_O_LUT])) + np.uint64(REC) * np.uint64(int(zb))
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
    return k, _next_frame(a, k), ft


@njit_inline
def _next_frame(a: np.ndarray, k: int) -> int:
    """Frame k + 1, wrapped to 0 after the last (the frame series is periodic)."""
    k1 = k + 1
    return 0 if k1 >= int(a[2 * G_NT]) else k1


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


# ------------------------------------------------------------------- staged (SIMD batch) form
# The batch kernel's staged mode (kitetow.physics.batch.BATCH_STAGED) takes a sample apart:
# * the *stage* (scalar, for one lane, only when the lane left its cell or frame): finds cell
#   and frame with _cell/_frame above, copies the cell's corner values into the lane's rows of
#   the kernel's scratch and writes, per axis, the affine map from the coordinate to the
#   fraction that the scalar sampler uses there, with the interval in which that map holds;
# * the *evaluation* (vectorised, every step): the fractions from those maps and the blend of
#   the corners, the arithmetic of the samplers above in the same order (the same numbers);
# * the *check* (vectorised, after every step): whether the lane's next point is still inside
#   the intervals; if not, the next step stages the lane again.
# Periodic axes x, y, t: the scalar sampler computes s = q inv_d + c (inside the box, 0 <= s <
# n) or s_b = q inv_d + c_b (outside it) and the fraction s' - trunc(s'); the rows keep c' (c or
# c_b), trunc(s') and whether the point was inside. The z axis: the fraction is (z A + B) - C
# (uniform levels: A = 1/dz, B = -z_0/dz, C = the cell; table: the record's A, B and C = 0;
# below / above the levels: A = 0 and B = 0 / 1), valid while v = clamp(z P + Q, lo, hi) (the
# uniform u, or the table's bin coordinate) stays in [V0, V1) and z in [Z0, Z1) (the side of
# the bin's level). A non-finite or absurd coordinate fails every check (staged each step).
# Everything the evaluation and the check read is in the lane's rows, the field's constants too
# (no load from the blob inside the vectorised loop: it would need run-time alias checks
# against the scratch), and every value is read unconditionally (selects, no branches).
_W_C = 0  # 48 rows: corners, 12 per level and frame: component c at 4 c + (p, p+x, p+y, p+x+y)
_W_X, _W_Y, _W_T = 48, 54, 60  # per periodic axis: c', trunc(s'), inside (1/0), 1/d, c, n
_W_ZA, _W_ZB, _W_ZC, _W_ZP, _W_ZQ, _W_ZLO, _W_ZHI = 66, 67, 68, 69, 70, 71, 72
_W_V0, _W_V1, _W_Z0, _W_Z1 = 73, 74, 75, 76
_W_AMP = 77
STAGED_ROWS = 78
_INF = np.inf


@njit_inline
def _prefetch_corners(a: np.ndarray, p: np.uint64, sy: np.uint64) -> None:
    """Prefetch the cache lines of the 12 corner values of one level (first corner ``p``):
    the first and last value of each of the two rows."""
    five = np.uint64(5)
    prefetch(a, p)
    prefetch(a, p + five)
    prefetch(a, p + sy)
    prefetch(a, p + sy + five)


@njit_inline
def _fill(a: np.ndarray, zs: np.ndarray, r: int, k: int, p: np.uint64, sy: np.uint64) -> None:
    """The 12 corner values of one level of one frame (first corner ``p``) into rows ``r``."""
    o = np.uint64(3)
    q = p + sy
    for c in range(3):
        uc = np.uint64(c)
        zs[r + 4 * c, k] = a[p + uc]
        zs[r + 4 * c + 1, k] = a[p + o + uc]
        zs[r + 4 * c + 2, k] = a[q + uc]
        zs[r + 4 * c + 3, k] = a[q + o + uc]


@njit_inline
def _axis_map(
    zs: np.ndarray, r: int, k: int, q: float, inv_d: float, c: float, cb: float, nf: float
) -> None:
    """Rows ``r``..``r + 5`` of a periodic axis: c', trunc(s'), inside, 1/d, c, n (above)."""
    s = q * inv_d + c
    inside = s >= 0.0 and s < nf
    cu = c if inside else cb
    su = q * inv_d + cu
    ok = su > -_S_LIMIT and su < _S_LIMIT  # else NaN: the check fails, the stage runs again
    zs[r, k] = cu
    zs[r + 1, k] = float(int(su)) if ok else np.nan
    zs[r + 2, k] = 1.0 if inside else 0.0
    zs[r + 3, k] = inv_d
    zs[r + 4, k] = c
    zs[r + 5, k] = nf


@njit_inline
def _axis_ok(zs: np.ndarray, r: int, k: int, q: float) -> bool:
    """The check of a periodic axis at coordinate ``q``."""
    cu, i, was_inside = zs[r, k], zs[r + 1, k], zs[r + 2, k]
    inv_d, c, nf = zs[r + 3, k], zs[r + 4, k], zs[r + 5, k]
    s = q * inv_d + c
    inside = (s >= 0.0) & (s < nf)
    su = q * inv_d + cu
    return (inside == (was_inside != 0.0)) & (su >= i) & (su < i + 1.0)


@njit_inline
def _axis_fraction(zs: np.ndarray, r: int, k: int, q: float) -> float:
    """The fraction of a periodic axis at coordinate ``q`` (as ``_periodic``)."""
    return (q * zs[r + 3, k] + zs[r, k]) - zs[r + 1, k]


@njit_inline
def _z_row(a: np.ndarray, z: float) -> tuple[int, float, float]:
    """Row of the z table's map at height ``z`` (0 below the levels, k + 1 in cell k, nz
    above) with its (A, B): the record selection of ``_level``, the same arithmetic."""
    last = np.float64(a[2 * G_NL]) - 1.0
    zb = z * _hl(a, G_LUT_INV) + _hl(a, G_LUT_C)
    zb = zb if zb > 0.0 else 0.0
    zb = zb if zb < last else last
    rec = np.uint64(int(a[2 * G_O_LUT])) + np.uint64(REC) * np.uint64(int(zb))
    k = int(a[rec + np.uint64(3)])
    if z >= np.float64(a[rec]):
        za, zb_ = np.float64(a[rec + np.uint64(4)]), np.float64(a[rec + np.uint64(5)])
        k += int(a[rec + np.uint64(6)])
    else:
        za, zb_ = np.float64(a[rec + np.uint64(1)]), np.float64(a[rec + np.uint64(2)])
    if za == 0.0:
        return (0 if zb_ == 0.0 else int(a[2 * G_KZ_MAX]) + 2), za, zb_
    return k + 1, za, zb_


@njit
def _z_rows(a: np.ndarray, z: np.ndarray, out: np.ndarray) -> None:
    """:func:`_z_row` of every height ``z[i]`` into ``out[i]``."""
    for i in range(z.shape[0]):
        out[i] = _z_row(a, z[i])[0]


def z_row_starts(blob: np.ndarray) -> NDArray[np.float64]:
    """The lowest height of each row of a non-uniform z table, exactly (float64), as the
    compiled lookup decides it: ``starts[r]`` for rows r = 0 .. nz, ``starts[nz + 1] = inf``
    (the staged sampler's z interval; a bisection on the ordered float64 values)."""
    nz = int(blob[2 * G_KZ_MAX]) + 2
    rows = np.arange(1, nz + 1)
    lo = _ordered(np.full(nz, -1e300))
    hi = _ordered(np.full(nz, 1e300))
    got = np.empty(nz, dtype=np.int64)
    while np.any(hi > lo + 1):
        mid = (lo >> 1) + (hi >> 1) + (lo & hi & 1)  # the floor of the mean, no overflow
        _z_rows(blob, _unordered(mid), got)
        above = got >= rows
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return np.concatenate([[-np.inf], _unordered(hi), [np.inf]])


_SIGN = np.int64(-(2**63))


def _ordered(x: NDArray[np.float64]) -> NDArray[np.int64]:
    """float64 values as int64 in the same order (-0.0 and 0.0 both map to 0)."""
    b = x.view(np.int64)
    return np.where(b >= 0, b, -(b & ~_SIGN))


def _unordered(o: NDArray[np.int64]) -> NDArray[np.float64]:
    """The inverse of :func:`_ordered`."""
    return np.where(o >= 0, o, (-o) | _SIGN).astype(np.int64).view(np.float64)


@njit_inline
def _z_map(a: np.ndarray, data_starts: np.ndarray, zs: np.ndarray, r: int, k: int,
           z: float) -> None:  # fmt: skip
    """The z rows (from ``r``) of lane ``k`` at height ``z``: the cases of ``_level``."""
    if a[2 * G_Z_UNIFORM] != 0.0:
        p, q = _hl(a, G_INV_DZ), _hl(a, G_CZ)
        top = np.float64(a[2 * G_Z_TOP])
        kmax = float(int(a[2 * G_KZ_MAX]))
        u = z * p + q
        za, zb, zc, v0, v1 = p, q, 0.0, np.nan, np.nan  # NaN: no interval holds
        if u < 0.0:  # below the lowest level: fraction 0 of cell 0
            za, zb, v0, v1 = 0.0, 0.0, -_INF, 0.0
        elif u > top:  # above the highest: fraction 1 of the top cell
            za, zb, v0, v1 = 0.0, 1.0, np.nextafter(top, _INF), _INF
        elif u >= 0.0:
            kc = min(float(int(u)), kmax)
            zc, v0 = kc, kc
            v1 = kc + 1.0 if kc < kmax else np.nextafter(top, _INF)
        lo, hi, z0, z1 = -_INF, _INF, -_INF, _INF
    else:  # the table: the interval of heights of the row (z_row_starts), fraction z A + B
        row, za, zb = _z_row(a, z)
        zst = data_starts
        p, q, zc, lo, hi, v0, v1 = 0.0, 0.0, 0.0, -_INF, _INF, -_INF, _INF
        z0, z1 = zst[row], zst[row + 1]
    zs[r + _W_ZA, k], zs[r + _W_ZB, k], zs[r + _W_ZC, k] = za, zb, zc
    zs[r + _W_ZP, k], zs[r + _W_ZQ, k] = p, q
    zs[r + _W_ZLO, k], zs[r + _W_ZHI, k] = lo, hi
    zs[r + _W_V0, k], zs[r + _W_V1, k] = v0, v1
    zs[r + _W_Z0, k], zs[r + _W_Z1, k] = z0, z1


@njit_inline
def _z_ok(zs: np.ndarray, r: int, k: int, z: float) -> bool:
    """The check of the z rows (from ``r``) at height ``z``."""
    v = z * zs[r + _W_ZP, k] + zs[r + _W_ZQ, k]
    lo, hi = zs[r + _W_ZLO, k], zs[r + _W_ZHI, k]
    v0, v1, z0, z1 = zs[r + _W_V0, k], zs[r + _W_V1, k], zs[r + _W_Z0, k], zs[r + _W_Z1, k]
    v = v if v > lo else lo
    v = v if v < hi else hi
    return (v >= v0) & (v < v1) & (z >= z0) & (z < z1)


@njit_inline
def _stage(a: np.ndarray, starts: np.ndarray, zs: np.ndarray, r: int, k: int, t: float,
           x: float, y: float, z: float, two_frames: bool) -> None:  # fmt: skip
    """The stage of lane ``k`` (rows from ``r``): the maps of the axes, the cell's corners."""
    off, _, _, _, _, _ = _cell(a, x, y, z)
    kf, k1, _ = _frame(a, t)
    nx, ny, nt = np.float64(a[2 * G_NX]), np.float64(a[2 * G_NY]), np.float64(a[2 * G_NT])
    _axis_map(zs, r + _W_X, k, x, _hl(a, G_INV_DX), _hl(a, G_CX), _hl(a, G_CBX), nx)
    _axis_map(zs, r + _W_Y, k, y, _hl(a, G_INV_DY), _hl(a, G_CY), _hl(a, G_CBY), ny)
    _axis_map(zs, r + _W_T, k, t, _hl(a, G_INV_DT), _hl(a, G_CT), _hl(a, G_CBT), nt)
    _z_map(a, starts, zs, r, k, z)
    zs[r + _W_AMP, k] = _hl(a, G_AMP)
    sy = np.uint64(int(a[2 * G_ST_Y]))
    sz = np.uint64(int(a[2 * G_ST_Z]))
    p = _start(a, off, kf)
    _fill(a, zs, r + _W_C, k, p, sy)
    _fill(a, zs, r + _W_C + 12, k, p + sz, sy)
    if two_frames:
        q = _start(a, off, k1)
        _fill(a, zs, r + _W_C + 24, k, q, sy)
        _fill(a, zs, r + _W_C + 36, k, q + sz, sy)
        k1 = _next_frame(a, k1)
    # the next frame's corners of this cell: the lane's next stage is often a new frame in
    # the same cell, and the cache miss it would take is most of a stage's cost
    p = _start(a, off, k1)
    _prefetch_corners(a, p, sy)
    _prefetch_corners(a, p + sz, sy)


@njit_inline
def _ok(a: np.ndarray, zs: np.ndarray, r: int, k: int, t: float, x: float, y: float,
        z: float) -> bool:  # fmt: skip
    """The check of lane ``k`` (rows from ``r``) at the point, all four axes."""
    ox = _axis_ok(zs, r + _W_X, k, x)
    oy = _axis_ok(zs, r + _W_Y, k, y)
    ot = _axis_ok(zs, r + _W_T, k, t)
    return ox & oy & ot & _z_ok(zs, r, k, z)


@njit_inline
def _weights(
    a: np.ndarray, zs: np.ndarray, r: int, k: int, t: float, x: float, y: float, z: float
) -> tuple[float, float, float, float, float, float]:
    """``(gx, fx, gy, fy, fz, ft)`` of lane ``k`` at the point, as ``_cell`` and ``_frame``."""
    fx = _axis_fraction(zs, r + _W_X, k, x)
    fy = _axis_fraction(zs, r + _W_Y, k, y)
    ft = _axis_fraction(zs, r + _W_T, k, t)
    fz = (z * zs[r + _W_ZA, k] + zs[r + _W_ZB, k]) - zs[r + _W_ZC, k]
    amp = zs[r + _W_AMP, k]
    return amp * (1.0 - fx), amp * fx, 1.0 - fy, fy, fz, ft


@njit_inline
def _blend(zs: np.ndarray, r: int, k: int, gx: float, fx: float, gy: float,
           fy: float) -> tuple[float, float, float]:  # fmt: skip
    """:func:`_bilinear` of the 12 corner rows from ``r``."""
    u = gy * (gx * zs[r, k] + fx * zs[r + 1, k]) + fy * (gx * zs[r + 2, k] + fx * zs[r + 3, k])
    v = gy * (gx * zs[r + 4, k] + fx * zs[r + 5, k]) + fy * (gx * zs[r + 6, k] + fx * zs[r + 7, k])
    w = gy * (gx * zs[r + 8, k] + fx * zs[r + 9, k]) + fy * (
        gx * zs[r + 10, k] + fx * zs[r + 11, k]
    )
    return u, v, w


@njit_inline
def gridded_hold_staged(
    lane: Any, rng: np.ndarray, t: float, x: float, y: float, z: float, form: int = 0
) -> tuple[float, float, float]:
    """:func:`gridded_hold_kernel` in the staged form (see above and
    :attr:`kitetow.wind.base.WindSource.staged`): ``lane = (data, zs, r, k)``, the source's
    data and the scratch ``zs`` whose rows from ``r`` in column ``k`` belong to the lane.
    ``form``: 0 the evaluation, 1 the stage, 2 the check (1.0 if the rows hold at the point;
    a constant at each call site, so the inlined code keeps one form)."""
    data, s, r, k = lane
    a = data[0]
    if form == 1:
        _stage(a, data[1], s, r, k, t, x, y, z, False)
        return 0.0, 0.0, 0.0
    if form == 2:
        return (1.0 if _ok(a, s, r, k, t, x, y, z) else 0.0), 0.0, 0.0
    gx, fx, gy, fy, fz, _ = _weights(a, s, r, k, t, x, y, z)
    u0, v0, w0 = _blend(s, r + _W_C, k, gx, fx, gy, fy)
    u1, v1, w1 = _blend(s, r + _W_C + 12, k, gx, fx, gy, fy)
    gz = 1.0 - fz
    return gz * u0 + fz * u1, gz * v0 + fz * v1, gz * w0 + fz * w1


@njit_inline
def gridded_linear_staged(
    lane: Any, rng: np.ndarray, t: float, x: float, y: float, z: float, form: int = 0
) -> tuple[float, float, float]:
    """:func:`gridded_linear_kernel` in the staged form (as :func:`gridded_hold_staged`)."""
    data, s, r, k = lane
    a = data[0]
    if form == 1:
        _stage(a, data[1], s, r, k, t, x, y, z, True)
        return 0.0, 0.0, 0.0
    if form == 2:
        return (1.0 if _ok(a, s, r, k, t, x, y, z) else 0.0), 0.0, 0.0
    gx, fx, gy, fy, fz, ft = _weights(a, s, r, k, t, x, y, z)
    gt = 1.0 - ft
    u0, v0, w0 = _blend(s, r + _W_C, k, gx, fx, gy, fy)
    u1, v1, w1 = _blend(s, r + _W_C + 24, k, gx, fx, gy, fy)
    u2, v2, w2 = _blend(s, r + _W_C + 12, k, gx, fx, gy, fy)
    u3, v3, w3 = _blend(s, r + _W_C + 36, k, gx, fx, gy, fy)
    lu, lv, lw = gt * u0 + ft * u1, gt * v0 + ft * v1, gt * w0 + ft * w1  # lower level
    hu, hv, hw = gt * u2 + ft * u3, gt * v2 + ft * v3, gt * w2 + ft * w3  # upper level
    gz = 1.0 - fz
    return gz * lu + fz * hu, gz * lv + fz * hv, gz * lw + fz * hw


#: The staged form of each time rule (the batch kernel's staged mode).
STAGED_KERNELS: dict[str, Callable[..., tuple[float, float, float]]] = {
    "hold": gridded_hold_staged,
    "linear": gridded_linear_staged,
}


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


# ============================================================================ the options
class SamplingOptions(NamedTuple):
    """How a gridded source samples its frames (the rules: ``docs/wind.md``).

    The keyword arguments of :class:`~kitetow.wind.gridded.GriddedWind`,
    :meth:`~kitetow.wind.gridded.GriddedWind.from_dataset` and
    :func:`~kitetow.wind.gridded.load_gridded` are these fields (:class:`SamplingKeywords`).
    """

    #: ``"hold"`` (zero-order hold, the paper) or ``"linear"`` between frames.
    time_interpolation: TimeInterpolation = "hold"
    #: Factor on every component [-].
    amplification: float = 1.0
    #: If true, a source's ``time_offset_range`` is the length of the series [s].
    random_time_offset: bool = False
    #: Height of the ground in the file's z coordinate [m].
    z_offset: float = 0.0
    #: ``"wall"``: a zero level at the ground below the lowest level (no slip); ``"clamp"``:
    #: constant below the lowest level.
    below_first_level: BelowFirstLevel = "wall"

    def checked_time_interpolation(self, where: str) -> SamplingOptions:
        """``self``, or :class:`GriddedWindError` naming ``where`` for an unknown time rule."""
        if self.time_interpolation not in KERNELS:
            raise GriddedWindError(
                f"{where}: time_interpolation = {self.time_interpolation!r}; valid: {', '.join(KERNELS)}"
            )
        return self

    def normalised(self) -> SamplingOptions:
        """The numbers as ``float`` and the flag as ``bool`` (after the checks)."""
        return self._replace(
            amplification=float(self.amplification),
            random_time_offset=bool(self.random_time_offset),
            z_offset=float(self.z_offset),
        )

    @classmethod
    def from_config(cls, cfg: GriddedWindConfig) -> SamplingOptions:
        """The options of a ``kind = "gridded"`` configuration section."""
        return cls(
            time_interpolation=cfg.time_interpolation,
            amplification=cfg.amplification,
            random_time_offset=cfg.random_time_offset,
            z_offset=cfg.z_offset,
            below_first_level=cfg.below_first_level,
        )


class SamplingKeywords(TypedDict, total=False):
    """:class:`SamplingOptions` as keyword arguments (``**options``); every field optional."""

    time_interpolation: TimeInterpolation
    amplification: float
    random_time_offset: bool
    z_offset: float
    below_first_level: BelowFirstLevel


assert tuple(SamplingKeywords.__annotations__) == SamplingOptions._fields
