"""The SIMD batch kernel: up to :data:`BATCH_LANES` environments' decisions at once.

:func:`integrate_interval_batch` is :func:`kitetow.physics.decision.integrate_interval` for a
batch of environments whose state lives in a structure-of-arrays scratch, vectorised over the
lanes by LLVM; :func:`batch_mode` / :func:`batch_wind` choose how it gets the wind (fused,
staged or prefetched, from what the wind source and the integrator say of themselves).
Results equal the scalar kernel's (``docs/physics.md``, "SIMD batch kernel").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kitetow._jit import njit, njit_callee, njit_inline
from kitetow.physics.decision import (
    apply_action,
    finish_interval,
    load_y,
    param_tuple,
    steps_allowed,
)
from kitetow.physics.layout import (
    P_DT,
    P_INV_R,
    P_N_SUB,
    P_Z_CRASH,
    S_AKX,
    S_AKY,
    S_AKZ,
    S_AVX,
    S_AVY,
    S_HELD,
    S_IALPHA,
    S_IPSI,
    S_SINBETA,
    S_STEP,
    S_TENSION,
    S_VX,
    S_VY,
    S_WIND_T0,
)

#: Environments advanced together by :func:`integrate_interval_batch` (the SIMD lanes; LLVM
#: splits them into vectors of its preferred width: 8 doubles per zmm register with AVX-512,
#: 4 per ymm register with AVX2, see ``kitetow._jit``).
BATCH_LANES = 16

# Rows of the batch kernel's structure-of-arrays scratch (one column per lane).
_R_Y = 0  # 10 rows: the kinematic tuple y
_R_AUX = 10  # 8 rows: akx, aky, akz, avx, avy, tension, held, sin_beta of the lane's last step
_R_WORK = 18  # sum of the traction power over the interval's steps
_R_NFB = 19  # steps with the tension fallback
_R_DONE = 20  # steps done
_R_LIM = 21  # steps allowed (-1 after a crash)
_R_CRASH = 22  # 1 after a crash
_R_CL, _R_CD, _R_CPSI, _R_SPSI = 23, 24, 25, 26  # controls of the interval
_R_T0, _R_NF = 27, 28  # flow-time offset and step count at the start (t = t0 + (n + i) h)
_R_U = 29  # 3 rows: the wind at the lane's kite at the start of the step (prefetched winds)
_R_STALE = 32  # staged winds: 1 when the lane's rows must be staged before the next step
_R_STAGE = 33  # STAGE_ROWS rows: the lane's state of a staged wind (its own layout)
#: Rows of a lane's scratch a staged wind may use (:data:`BATCH_STAGED`).
STAGE_ROWS = 80
_N_ROWS = _R_STAGE + STAGE_ROWS


# The three ways the batch kernel gets the wind, each a pair of compiled hooks (prefetch, lane
# step) that the kernel receives as arguments, so the choice is made at compile time:
# * fused: the wind sampler is inlined into the vectorised loop with the step (pure arithmetic
#   winds: constant, linear);
# * staged: a wind with a staged form (gridded fields, see WindSource.staged) keeps what its
#   sample needs in the lane's scratch rows, refreshed by a scalar stage when the check after a
#   step fails, and is evaluated from those rows inside the vectorised loop;
# * prefetched: before each step a scalar loop samples the wind at every live lane's kite into
#   the scratch, each lane drawing from its own random stream, and the vectorised step reads it
#   from there. Any wind works (gathers from a gridded field, a log, random numbers), for
#   integrators that sample the wind once per step at its start (semi-implicit Euler); the
#   inputs of every step are those of the scalar kernel, so results equal it to rounding.
@njit_inline
def _prefetch_none(
    z: np.ndarray, n: int, fi: float, h: float, wind: Any, wdata: Any, env_rng: np.ndarray,
    rows: np.ndarray,
) -> bool:  # fmt: skip
    """Fused mode: nothing to sample before the step (False: the kernel never calls it)."""
    return False


@njit_inline
def _prefetch_wind(
    z: np.ndarray, n: int, fi: float, h: float, wind: Any, wdata: Any, env_rng: np.ndarray,
    rows: np.ndarray,
) -> bool:  # fmt: skip
    """Prefetched mode: the wind at the kite of every lane still running, into ``z[_R_U:]``.

    A lane samples (and draws from its stream ``env_rng[rows[k]]``) only while it runs, as
    the scalar kernel does: one sample per step taken. True: this hook samples."""
    for k in range(n):
        if fi < z[_R_LIM, k]:
            t = z[_R_T0, k] + (z[_R_NF, k] + fi) * h
            u, v, w = wind(wdata, env_rng[rows[k]], t, z[0, k], z[1, k], z[2, k])
            z[_R_U, k] = u
            z[_R_U + 1, k] = v
            z[_R_U + 2, k] = w
    return True


@njit_inline
def _given_wind(
    u: tuple[float, float, float], rng: np.ndarray, t: float, x: float, y: float, z: float
) -> tuple[float, float, float]:
    """A wind "sampler" whose data is the wind itself (the lane's prefetched sample)."""
    return u


@njit_inline
def _lane_step_fused(
    step: Any, pt: Any, y: Any, t: float, tn: float, cl: float, cd: float, cpsi: float,
    spsi: float, wind: Any, wdata: Any, wrng: np.ndarray, z: np.ndarray, k: int,
) -> Any:  # fmt: skip
    """Fused mode: the step with the wind sampler itself (the scratch ``z`` unused).

    Every lane step returns ``(y1, aux, stale)``; ``stale`` is 1.0 when the lane needs the
    ``prefetch`` hook before its next step (at flow time ``tn``): the prefetched mode always,
    the staged mode when the lane's rows no longer hold, the fused mode never."""
    y1, aux = step(pt, y, t, cl, cd, cpsi, spsi, wind, wdata, wrng)
    return y1, aux, 0.0


@njit_inline
def _lane_step_prefetched(
    step: Any, pt: Any, y: Any, t: float, tn: float, cl: float, cd: float, cpsi: float,
    spsi: float, wind: Any, wdata: Any, wrng: np.ndarray, z: np.ndarray, k: int,
) -> Any:  # fmt: skip
    """Prefetched mode: the step with the lane's prefetched wind (scratch rows ``_R_U``)."""
    u = (z[_R_U, k], z[_R_U + 1, k], z[_R_U + 2, k])
    y1, aux = step(pt, y, t, cl, cd, cpsi, spsi, _given_wind, u, wrng)
    return y1, aux, 1.0  # sampled again before every step


@njit_inline
def _prefetch_staged(
    z: np.ndarray, n: int, fi: float, h: float, wind: Any, wdata: Any, env_rng: np.ndarray,
    rows: np.ndarray,
) -> bool:  # fmt: skip
    """Staged mode: the wind's stage (form 1) for every running lane whose rows
    ``z[_R_STAGE:, k]`` no longer hold at its point (see :data:`BATCH_STAGED`)."""
    for k in range(n):
        if fi < z[_R_LIM, k] and z[_R_STALE, k] != 0.0:
            t = z[_R_T0, k] + (z[_R_NF, k] + fi) * h
            wind((wdata, z, _R_STAGE, k), env_rng[rows[k]], t, z[0, k], z[1, k], z[2, k], 1)
    return True


@njit_inline
def _lane_step_staged(
    step: Any, pt: Any, y: Any, t: float, tn: float, cl: float, cd: float, cpsi: float,
    spsi: float, wind: Any, wdata: Any, wrng: np.ndarray, z: np.ndarray, k: int,
) -> Any:  # fmt: skip
    """Staged mode: the step with the staged wind as the sampler of the lane's rows (its data
    ``(wdata, scratch, first row, lane)``, form 0), then the check (form 2) at the new point."""
    lane = (wdata, z, _R_STAGE, k)
    y1, aux = step(pt, y, t, cl, cd, cpsi, spsi, wind, lane, wrng)
    ok, _, _ = wind(lane, wrng, tn, y1[0], y1[1], y1[2], 2)
    return y1, aux, 1.0 - ok


#: ``(prefetch, lane_step)`` hooks of the fused mode.
BATCH_FUSED = (_prefetch_none, _lane_step_fused)
#: ``(prefetch, lane_step)`` hooks of the prefetched mode.
BATCH_PREFETCHED = (_prefetch_wind, _lane_step_prefetched)
#: ``(prefetch, lane_step)`` hooks of the staged mode.
BATCH_STAGED = (_prefetch_staged, _lane_step_staged)


@njit_callee
def integrate_interval_batch(
    env_s: np.ndarray,
    rows: np.ndarray,
    p: np.ndarray,
    cls: np.ndarray,
    cds: np.ndarray,
    psis: np.ndarray,
    n_steps: int,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
) -> None:
    """:func:`integrate_interval` for up to :data:`BATCH_LANES` environments at once (SIMD).

    Environment ``rows[k]`` (a row of ``env_s``, ``outs`` and ``status``) gets the controls
    ``cls[k]``, ``cds[k]``, ``psis[k]``. The lanes live in a structure-of-arrays scratch and
    the loop over lanes runs inside the loop over steps, so LLVM vectorises it: the step
    (the same inlined ``step``/``accelerations``/``project`` as the scalar path) is evaluated
    for all lanes with packed instructions, every branch of the equations computed and chosen
    by selects. A lane that has crashed or reached its time limit is frozen by masking (its
    values are computed and discarded); the loop ends when no lane is running. Results equal
    the scalar kernel's to rounding (tests/physics/test_batch.py).

    ``(prefetch, lane_step)`` is :data:`BATCH_FUSED` (a deterministic arithmetic wind, any
    integrator), :data:`BATCH_STAGED` (a wind with a staged form) or :data:`BATCH_PREFETCHED`
    (any wind); the last two need an integrator that samples the wind once at the start of a
    step. :func:`batch_mode` chooses. ``env_rng`` holds the random streams
    of the environments (rows like ``env_s``): environment ``rows[k]`` draws from
    ``env_rng[rows[k]]`` in the prefetched mode; the fused mode draws nothing.
    """
    n = rows.shape[0]
    z = np.empty((_N_ROWS, BATCH_LANES))
    pt = param_tuple(p)
    h = p[P_DT]
    inv_r = p[P_INV_R]
    z_crash = p[P_Z_CRASH]
    n_max = 0
    for k in range(BATCH_LANES):
        kk = k if k < n else 0  # unused lanes repeat lane 0, frozen (limit 0)
        s = env_s[rows[kk]]
        y = load_y(s)
        z[0, k] = y[0]
        z[1, k] = y[1]
        z[2, k] = y[2]
        z[3, k] = y[3]
        z[4, k] = y[4]
        z[5, k] = y[5]
        z[6, k] = y[6]
        z[7, k] = y[7]
        z[8, k] = y[8]
        z[9, k] = y[9]
        z[_R_AUX + 0, k] = s[S_AKX]
        z[_R_AUX + 1, k] = s[S_AKY]
        z[_R_AUX + 2, k] = s[S_AKZ]
        z[_R_AUX + 3, k] = s[S_AVX]
        z[_R_AUX + 4, k] = s[S_AVY]
        z[_R_AUX + 5, k] = s[S_TENSION]
        z[_R_AUX + 6, k] = s[S_HELD]
        z[_R_AUX + 7, k] = s[S_SINBETA]
        z[_R_WORK, k] = 0.0
        z[_R_NFB, k] = 0.0
        z[_R_DONE, k] = 0.0
        n_lim = steps_allowed(s, p, n_steps) if k < n else 0
        n_max = max(n_max, n_lim)
        z[_R_LIM, k] = float(n_lim)
        z[_R_CRASH, k] = 0.0
        z[_R_CL, k] = cls[kk]
        z[_R_CD, k] = cds[kk]
        z[_R_CPSI, k] = np.cos(psis[kk])
        z[_R_SPSI, k] = np.sin(psis[kk])
        z[_R_T0, k] = s[S_WIND_T0]
        z[_R_NF, k] = s[S_STEP]
        z[_R_U, k] = 0.0
        z[_R_U + 1, k] = 0.0
        z[_R_U + 2, k] = 0.0
        z[_R_STALE, k] = 1.0  # a staged wind stages every lane before the first step
    wrng = env_rng[rows[0]]  # the fused mode draws nothing: any stream
    # the hook says whether it samples (a constant once inlined): the fused mode's no-op call,
    # with its array arguments, leaves the step loop entirely (it cost ~4 ns per lane-step)
    prefetches = prefetch(z, 0, 0.0, h, wind, wdata, env_rng, rows)
    n_stale = 1  # lanes that need the hook before the next step (any, before the first)
    for i in range(n_max):
        fi = float(i)
        if prefetches and n_stale > 0:
            prefetch(z, n, fi, h, wind, wdata, env_rng, rows)
        n_live = 0
        n_stale = 0
        for k in range(BATCH_LANES):  # the vectorised loop
            y = (
                z[0, k], z[1, k], z[2, k], z[3, k], z[4, k],
                z[5, k], z[6, k], z[7, k], z[8, k], z[9, k],
            )  # fmt: skip
            lim = z[_R_LIM, k]
            live = fi < lim
            t = z[_R_T0, k] + (z[_R_NF, k] + fi) * h
            tn = z[_R_T0, k] + (z[_R_NF, k] + (fi + 1.0)) * h  # of the next step (staged winds)
            y1, aux, stale = lane_step(
                step, pt, y, t, tn, z[_R_CL, k], z[_R_CD, k], z[_R_CPSI, k], z[_R_SPSI, k],
                wind, wdata, wrng, z, k,
            )  # fmt: skip
            z[_R_STALE, k] = stale
            n_stale += 1 if stale != 0.0 else 0  # an integer sum vectorises, a float one not
            crash = live and y1[2] <= z_crash
            # every value is loaded unconditionally and chosen by selects (no masked loads)
            a0, a1, a2, a3 = z[_R_AUX, k], z[_R_AUX + 1, k], z[_R_AUX + 2, k], z[_R_AUX + 3, k]
            a4, a5, a6, a7 = z[_R_AUX + 4, k], z[_R_AUX + 5, k], z[_R_AUX + 6, k], z[_R_AUX + 7, k]
            w = z[_R_WORK, k]
            nfb = z[_R_NFB, k]
            done = z[_R_DONE, k]
            crashed = z[_R_CRASH, k]
            z[0, k] = y1[0] if live else y[0]
            z[1, k] = y1[1] if live else y[1]
            z[2, k] = y1[2] if live else y[2]
            z[3, k] = y1[3] if live else y[3]
            z[4, k] = y1[4] if live else y[4]
            z[5, k] = y1[5] if live else y[5]
            z[6, k] = y1[6] if live else y[6]
            z[7, k] = y1[7] if live else y[7]
            z[8, k] = y1[8] if live else y[8]
            z[9, k] = y1[9] if live else y[9]
            power = aux[5] * inv_r * ((y1[0] - y1[6]) * y1[8] + (y1[1] - y1[7]) * y1[9])
            # sums written as "old + (increment or 0)", not "new if live else old": LLVM makes
            # the latter a masked store (vmaskmovpd), slow on this CPU; the numbers are the
            # same (the sums start at +0.0 and never become -0.0)
            z[_R_WORK, k] = w + (power if live else 0.0)
            z[_R_NFB, k] = nfb + (1.0 if live and aux[7] else 0.0)
            z[_R_DONE, k] = done + (1.0 if live else 0.0)
            z[_R_AUX, k] = aux[0] if live else a0
            z[_R_AUX + 1, k] = aux[1] if live else a1
            z[_R_AUX + 2, k] = aux[2] if live else a2
            z[_R_AUX + 3, k] = aux[3] if live else a3
            z[_R_AUX + 4, k] = aux[4] if live else a4
            z[_R_AUX + 5, k] = aux[5] if live else a5
            z[_R_AUX + 6, k] = (1.0 if aux[6] else 0.0) if live else a6
            z[_R_AUX + 7, k] = aux[8] if live else a7
            z[_R_CRASH, k] = 1.0 if crash else crashed
            lim = -1.0 if crash else lim
            z[_R_LIM, k] = lim
            n_live += 1 if fi + 1.0 < lim else 0
        if n_live == 0:
            break
    for k in range(n):
        j = rows[k]
        s = env_s[j]
        y = (
            z[0, k], z[1, k], z[2, k], z[3, k], z[4, k],
            z[5, k], z[6, k], z[7, k], z[8, k], z[9, k],
        )  # fmt: skip
        aux = (
            z[_R_AUX, k], z[_R_AUX + 1, k], z[_R_AUX + 2, k], z[_R_AUX + 3, k],
            z[_R_AUX + 4, k], z[_R_AUX + 5, k], z[_R_AUX + 6, k] != 0.0, False,
            z[_R_AUX + 7, k],
        )  # fmt: skip
        status[j] = finish_interval(
            s, p, y, aux, int(z[_R_DONE, k]), z[_R_CRASH, k] != 0.0, z[_R_WORK, k],
            z[_R_NFB, k], s[S_VX], s[S_VY], outs[j],
        )  # fmt: skip


@njit
def run_decision_batch(
    env_s: np.ndarray,
    rows: np.ndarray,
    p: np.ndarray,
    cl_table: np.ndarray,
    cd_table: np.ndarray,
    psi_table: np.ndarray,
    acts: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
) -> None:
    """:func:`run_decision` for the environments ``rows`` (at most :data:`BATCH_LANES`) with
    actions ``acts[rows[k]]``, through :func:`integrate_interval_batch` (``env_rng``,
    ``prefetch`` and ``lane_step`` as there)."""
    n = rows.shape[0]
    cls = np.empty(n)
    cds = np.empty(n)
    psis = np.empty(n)
    for k in range(n):
        s = env_s[rows[k]]
        apply_action(s, acts[rows[k]], cl_table.shape[0], psi_table.shape[0])
        ia = int(s[S_IALPHA])
        cls[k] = cl_table[ia]
        cds[k] = cd_table[ia]
        psis[k] = psi_table[int(s[S_IPSI])]
    integrate_interval_batch(
        env_s, rows, p, cls, cds, psis, int(p[P_N_SUB]), step, wind, wdata, env_rng, prefetch,
        lane_step, outs, status,
    )  # fmt: skip


def batch_mode(
    wind_at_start: bool, vectorisable: bool, stochastic: bool, staged: bool = False
) -> tuple[Any, Any] | None:
    """The ``(prefetch, lane_step)`` hooks of :func:`integrate_interval_batch`, or None.

    What the wind source says of itself (:class:`kitetow.wind.base.WindSource`):
    ``vectorisable``, its sampler is deterministic arithmetic that can be inlined into the
    vectorised step; ``stochastic``, it draws from the environment's random stream; ``staged``,
    it has a staged form (a scalar stage per lane, a vectorisable evaluation). What the
    integrator says (:data:`kitetow.physics.integrators.WIND_AT_START`): ``wind_at_start``, it
    samples the wind once per step, at the state it starts from. Fused when the wind
    vectorises; else, when the integrator allows it, staged if the wind has the form, otherwise
    prefetched; else None (the scalar kernel).
    """
    if vectorisable and not stochastic:
        return BATCH_FUSED
    if wind_at_start:
        return BATCH_STAGED if staged else BATCH_PREFETCHED
    return None


def batch_wind(wind_at_start: bool, source: Any) -> tuple[tuple[Any, Any], Any] | None:
    """The hooks of :func:`batch_mode` for a wind ``source``, and the compiled function the
    batch kernel receives as its ``wind`` (the source's ``staged`` form in the staged mode,
    its ``kernel`` otherwise); None when the batch kernel does not take the pair.

    ``source`` is read through its attributes only (the physics does not import the wind
    package): ``kernel``, ``vectorisable``, ``stochastic`` and, optionally, ``staged`` (a
    compiled staged form or None) with ``staged_rows`` (the rows it needs, at most
    :data:`STAGE_ROWS`).
    """
    staged = getattr(source, "staged", None)
    use_staged = staged is not None and int(getattr(source, "staged_rows", 0)) <= STAGE_ROWS
    hooks = batch_mode(wind_at_start, source.vectorisable, source.stochastic, use_staged)
    if hooks is None:
        return None
    return hooks, (staged if hooks is BATCH_STAGED else source.kernel)


def batch_wind_data(data: tuple[Any, ...]) -> tuple[Any, ...]:
    """The wind data with each small 1-D float array replaced by a tuple of its values, if
    every array of it is one (the parameter vectors of an arithmetic wind); else unchanged.

    Tuple entries are register values inside the batch kernel: no loads that LLVM must check
    at run time against the scratch stores (a check and a scalar copy of the loop otherwise).
    """

    def small(a: Any) -> bool:
        return isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == np.float64 and a.size <= 16

    if not all(small(a) for a in data):  # only the parameter vectors of an arithmetic wind
        return tuple(data)
    return tuple(tuple(float(v) for v in a) for a in data)
