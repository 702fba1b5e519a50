"""The compiled steps of the vector environments: one call applies the N actions, integrates
the N decisions and restarts the environments that must. Towing (:func:`vector_step`,
:func:`vector_step_batch`): the scalar kernel in parallel or the SIMD batch kernel, with the
kernels of :mod:`kitetow.env`. Pumping (:func:`pump_vector_step`): the single pumping env's
own compiled step and reset (:func:`kitetow.pump_env.pump_env_step`,
:func:`~kitetow.pump_env.pump_env_reset`) for each environment, in parallel.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import prange

from kitetow._jit import njit, njit_callee, njit_parallel
from kitetow.env import (
    reset_result,
    set_controls,
    step_result,
)
from kitetow.physics.batch import BATCH_LANES, integrate_interval_batch
from kitetow.physics.decision import integrate_interval
from kitetow.physics.layout import (
    CRASHED,
    NONFINITE,
    P_N_SUB,
    RUNNING,
    TIME_LIMIT,
)
from kitetow.pump_env import pump_env_reset, pump_env_step
from kitetow.rl.episode import reset_env

#: Environments from which the physics goes through the SIMD batch kernel (as in the trainer:
#: one full chunk of lanes; below it the scalar kernel is as fast and uses every thread).
BATCH_MIN_ENVS = BATCH_LANES

# What the compiled step does with environment i (``modes[i]``).
MODE_STEP = 0  # apply its action and integrate one decision
MODE_RESET = 1  # start a new episode (the next-step autoreset), no decision
MODE_IDLE = 2  # nothing (not used by the step; reserved for partial resets)


# ----------------------------------------------------------------------------- kernels
@njit_callee
def _restart(
    i: int,
    env_s: np.ndarray,
    ctrl: np.ndarray,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    phys: Any,
    task: Any,
    fb: Any,
    feats: np.ndarray,
    res: np.ndarray,
) -> None:
    """Start a new episode in environment ``i`` from its next kernel stream ``next_rng[i]``."""
    for j in range(env_rng.shape[1]):  # element copies: no shape-check code to compile
        env_rng[i, j] = next_rng[i, j]
    s = env_s[i]
    x0, y0 = reset_env(s, phys.p, task.ic, env_rng[i], phys.alpha.shape[0], phys.psi.shape[0])
    reset_result(s, ctrl[i], x0, y0, phys, task, fb, feats[i], res[i])


@njit_callee
def _finish(
    i: int,
    same_step: bool,
    env_s: np.ndarray,
    ctrl: np.ndarray,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    phys: Any,
    task: Any,
    fb: Any,
    outs: np.ndarray,
    status: np.ndarray,
    feats: np.ndarray,
    res: np.ndarray,
    final_feats: np.ndarray,
    final_res: np.ndarray,
) -> None:
    """Reward and observation of environment ``i`` after its decision; with ``same_step`` an
    episode that ended keeps its last results in ``final_*`` and restarts at once."""
    step_result(
        env_s[i], ctrl[i], outs[i], status[i], task, phys.psi.shape[0], fb, feats[i], res[i]
    )
    if same_step and status[i] != RUNNING:
        for j in range(feats.shape[1]):
            final_feats[i, j] = feats[i, j]
        for j in range(res.shape[1]):
            final_res[i, j] = res[i, j]
        _restart(i, env_s, ctrl, env_rng, next_rng, phys, task, fb, feats, res)


@njit_parallel
def vector_step(
    env_s: np.ndarray,
    ctrl: np.ndarray,
    acts: np.ndarray,
    modes: np.ndarray,
    ap: np.ndarray,
    phys: Any,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
    task: Any,
    fb: Any,
    feats: np.ndarray,
    res: np.ndarray,
    same_step: bool,
    final_feats: np.ndarray,
    final_res: np.ndarray,
) -> None:
    """One step of every environment through the scalar decision kernel, in parallel.

    Environment i: ``modes[i]`` = MODE_RESET starts a new episode (status RUNNING), MODE_STEP
    applies ``acts[i]`` (float64[2], :func:`kitetow.env.set_controls`), integrates one decision
    (:func:`~kitetow.physics.decision.integrate_interval`) and fills ``status[i]``, ``res[i]``
    and ``feats[i]`` (:func:`kitetow.env.step_result`). ``phys``, ``task``, ``fb``: the
    physics, task and feature bundles (:class:`~kitetow.physics.params.PhysicsBundle`,
    :class:`~kitetow.rl.bundles.TaskBundle`, :class:`kitetow.env.FeatureBundle`).
    ``prefetch``, ``lane_step`` are unused (the signature of :func:`vector_step_batch`).
    """
    p = phys.p
    n_sub = int(p[P_N_SUB])
    for i in prange(env_s.shape[0]):
        if modes[i] == MODE_RESET:
            _restart(i, env_s, ctrl, env_rng, next_rng, phys, task, fb, feats, res)
            status[i] = RUNNING
        elif modes[i] == MODE_STEP:
            c_l, c_d, ps = set_controls(env_s[i], ctrl[i], acts[i], ap, phys)
            status[i] = integrate_interval(
                env_s[i], p, c_l, c_d, ps, n_sub, step, wind, wdata, env_rng[i], outs[i]
            )
            _finish(i, same_step, env_s, ctrl, env_rng, next_rng, phys, task, fb, outs, status,
                    feats, res, final_feats, final_res)  # fmt: skip


@njit_parallel
def vector_step_batch(
    env_s: np.ndarray,
    ctrl: np.ndarray,
    acts: np.ndarray,
    modes: np.ndarray,
    ap: np.ndarray,
    phys: Any,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
    task: Any,
    fb: Any,
    feats: np.ndarray,
    res: np.ndarray,
    same_step: bool,
    final_feats: np.ndarray,
    final_res: np.ndarray,
) -> None:
    """:func:`vector_step` through the SIMD batch kernel: fixed chunks of ``BATCH_LANES``
    environments (fixed by N, not by the thread count), in parallel over the chunks, with the
    wind hooks ``prefetch``, ``lane_step`` of :func:`~kitetow.physics.batch.batch_mode`."""
    p = phys.p
    n_env = env_s.shape[0]
    n_sub = int(p[P_N_SUB])
    n_chunks = (n_env + BATCH_LANES - 1) // BATCH_LANES
    for c in prange(n_chunks):
        lo = c * BATCH_LANES
        hi = min(n_env, lo + BATCH_LANES)
        rows = np.empty(hi - lo, dtype=np.int64)
        cls = np.empty(hi - lo)
        cds = np.empty(hi - lo)
        psis = np.empty(hi - lo)
        m = 0
        for i in range(lo, hi):
            if modes[i] == MODE_RESET:
                _restart(i, env_s, ctrl, env_rng, next_rng, phys, task, fb, feats, res)
                status[i] = RUNNING
            elif modes[i] == MODE_STEP:
                c_l, c_d, ps = set_controls(env_s[i], ctrl[i], acts[i], ap, phys)
                rows[m] = i
                cls[m] = c_l
                cds[m] = c_d
                psis[m] = ps
                m += 1
        if m > 0:
            integrate_interval_batch(
                env_s, rows[:m], p, cls[:m], cds[:m], psis[:m], n_sub, step, wind, wdata,
                env_rng, prefetch, lane_step, outs, status,
            )  # fmt: skip
            for k in range(m):
                _finish(rows[k], same_step, env_s, ctrl, env_rng, next_rng, phys, task, fb, outs,
                        status, feats, res, final_feats, final_res)  # fmt: skip


# ----------------------------------------------------------------------------- pumping
@njit_callee
def _pump_restart(
    i: int,
    env_s: np.ndarray,
    env_g: np.ndarray,
    pp: Any,
    alpha: np.ndarray,
    psi: np.ndarray,
    start: np.ndarray,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    next_start: np.ndarray,
    outs: np.ndarray,
    gp: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    tk: np.ndarray,
    res: np.ndarray,
) -> None:
    """Start a new episode in pumping environment ``i`` from its pre-drawn start: kernel
    stream ``next_rng[i]``, ``next_start[i]`` = (alpha index, psi index, flow-time offset [s])."""
    for j in range(env_rng.shape[1]):
        env_rng[i, j] = next_rng[i, j]
    pump_env_reset(
        env_s[i], env_g[i], pp, alpha, psi, start, int(next_start[i, 0]),
        int(next_start[i, 1]), next_start[i, 2], outs[i], gp, low, high, tk, res[i],
    )  # fmt: skip


@njit_parallel
def pump_vector_step(
    env_s: np.ndarray,
    env_g: np.ndarray,
    acts: np.ndarray,
    modes: np.ndarray,
    pp: Any,
    cl: np.ndarray,
    cd: np.ndarray,
    alpha: np.ndarray,
    psi: np.ndarray,
    ap: np.ndarray,
    start: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    next_rng: np.ndarray,
    next_start: np.ndarray,
    outs: np.ndarray,
    status: np.ndarray,
    gp: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    tk: np.ndarray,
    res: np.ndarray,
    same_step: bool,
    final_res: np.ndarray,
) -> None:
    """One step of every pumping environment, in parallel over the environments.

    Environment i: ``modes[i]`` = MODE_RESET starts a new episode (status RUNNING), MODE_STEP
    takes the decision ``acts[i]`` (float64[3]: the action 0..26 first, or the Box targets, as
    the action parameters ``ap`` say) through :func:`kitetow.pump_env.pump_env_step` and
    fills ``status[i]`` and ``res[i]`` (``PV_*``); with ``same_step`` an ended episode keeps
    its last results in ``final_res[i]`` and restarts at once. Each environment touches only
    its own rows, so the results do not depend on the number of threads.
    """
    for i in prange(env_s.shape[0]):
        if modes[i] == MODE_RESET:
            _pump_restart(i, env_s, env_g, pp, alpha, psi, start, env_rng, next_rng, next_start,
                          outs, gp, low, high, tk, res)  # fmt: skip
            status[i] = RUNNING
        elif modes[i] == MODE_STEP:
            status[i] = pump_env_step(
                env_s[i], env_g[i], pp, cl, cd, alpha, psi, acts[i], ap, step, wind, wdata,
                env_rng[i], outs[i], gp, low, high, tk, res[i],
            )  # fmt: skip
            if same_step and status[i] != RUNNING:
                for j in range(res.shape[1]):
                    final_res[i, j] = res[i, j]
                _pump_restart(i, env_s, env_g, pp, alpha, psi, start, env_rng, next_rng,
                              next_start, outs, gp, low, high, tk, res)  # fmt: skip


INFO_PRESENT = 0  # an info key of steps and resets: masked to the environments of either
INFO_STEPPED = 1  # of steps only
INFO_STARTED = 2  # of resets only
INFO_DISTANCE = -1  # the column code of the distance: column ``distance_col`` minus ``x0``


@njit_callee
def _info_row(
    i: int,
    res: np.ndarray,
    cols: np.ndarray,
    groups: np.ndarray,
    distance_col: int,
    x0: np.ndarray,
    stepped: bool,
    started: bool,
    vals: np.ndarray,
    masks: np.ndarray,
) -> bool:
    """Column ``i`` of the info blocks ``vals``, ``masks`` (see :func:`info_arrays`); returns
    whether environment ``i`` is present."""
    present = stepped or started
    masks[0, i] = present
    for k in range(cols.shape[0]):
        j = cols[k]
        if not present:
            vals[k, i] = 0.0
        elif j == INFO_DISTANCE:
            vals[k, i] = res[i, distance_col] - x0[i]
        else:
            vals[k, i] = res[i, j]
        g = groups[k]
        masks[k + 1, i] = (
            present if g == INFO_PRESENT else (stepped if g == INFO_STEPPED else started)
        )
    return present


@njit
def info_arrays(
    res: np.ndarray,
    cols: np.ndarray,
    groups: np.ndarray,
    distance_col: int,
    x0: np.ndarray,
    stepped: np.ndarray,
    started: np.ndarray,
    vals: np.ndarray,
    masks: np.ndarray,
) -> int:
    """The arrays of a vector env's info dict in one pass over the result rows ``res``.

    Info key k (row k of ``vals`` (K, N), row k + 1 of ``masks`` (K + 1, N)) is column
    ``cols[k]`` of ``res`` (``INFO_DISTANCE``: column ``distance_col`` minus ``x0``) for the
    environments present (``stepped`` or ``started``), 0 for the absent ones (as
    :class:`gymnasium.vector.SyncVectorEnv` fills them); its mask is the present, stepped or
    started environments by ``groups[k]``. ``masks[0]`` is the present mask (of ``status``).
    Returns the number of environments present.
    """
    n_present = 0
    for i in range(res.shape[0]):
        n_present += _info_row(
            i, res, cols, groups, distance_col, x0, stepped[i], started[i], vals, masks
        )
    return n_present


@njit
def step_arrays(
    res: np.ndarray,
    status: np.ndarray,
    modes: np.ndarray,
    same_step: bool,
    final_res: np.ndarray,
    reward_cols: np.ndarray,
    x0_col: int,
    cols: np.ndarray,
    groups: np.ndarray,
    distance_col: int,
    x0: np.ndarray,
    final_x0: np.ndarray,
    autoreset: np.ndarray,
    streams: np.ndarray,
    stream_pos: np.ndarray,
    next_rng: np.ndarray,
    floats: np.ndarray,
    bools: np.ndarray,
) -> tuple[int, int, int]:
    """What a vector env's ``step`` returns besides the observations, after its step kernel.

    Environment i: ``bools[0, i]`` terminated (crashed or non-finite), ``bools[1, i]``
    truncated (time limit), ``bools[2, i]`` started an episode in this step (``modes[i]`` was
    MODE_RESET; with ``same_step``, it ended and restarted); ``floats[0, i]`` the reward, the
    sum of the result columns ``reward_cols`` (of ``final_res``, the ended episode's last step,
    for a same-step restart). A started environment's start x becomes ``res[i, x0_col]`` (none if
    ``x0_col`` < 0), the old one kept in ``final_x0``; without ``same_step``, ``autoreset[i]``
    = whether the episode ended (restart at the next step). The info blocks of
    :func:`info_arrays` are ``floats[1:]`` and ``bools[3:]``, with the stepped environments
    those not started.

    ``streams`` (N, M, 4): each environment's kernel streams drawn ahead, the next at
    ``stream_pos[i]``; a started environment takes it as its next episode's ``next_rng[i]``
    (with M = 0 nothing is taken: the caller draws the next starts). Returns (number started,
    number ended, number of environments whose drawn-ahead streams are used up).
    """
    reward = floats[0]
    vals = floats[1:]
    flags = bools[:3]
    masks = bools[3:]
    n_ahead = streams.shape[1]
    n_started = 0
    n_ended = 0
    n_used_up = 0
    for i in range(res.shape[0]):
        st = status[i]
        term = (st == CRASHED) | (st == NONFINITE)
        trunc = st == TIME_LIMIT
        ended = term or trunc
        flags[0, i] = term
        flags[1, i] = trunc
        started = ended if same_step else modes[i] == MODE_RESET
        flags[2, i] = started
        src = final_res if same_step and ended else res
        r = src[i, reward_cols[0]]
        for c in range(1, reward_cols.shape[0]):
            r += src[i, reward_cols[c]]
        reward[i] = r
        if not same_step:
            autoreset[i] = ended
        if started:
            n_started += 1
            final_x0[i] = x0[i]
            if x0_col >= 0:
                x0[i] = res[i, x0_col]
            if n_ahead > 0:
                k = stream_pos[i]
                for j in range(next_rng.shape[1]):
                    next_rng[i, j] = streams[i, k, j]
                stream_pos[i] = k + 1
                n_used_up += k + 1 == n_ahead
        n_ended += ended
        _info_row(i, res, cols, groups, distance_col, x0, not started, started, vals, masks)
    return n_started, n_ended, n_used_up
