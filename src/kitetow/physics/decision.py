"""Compiled kernels above the single step: episode reset, one decision, fixed-control rollouts.

These are what the trainer, the evaluator and the Gymnasium environment call; each receives the
integrator step and the wind sampler as compiled functions (numba specialises the kernel for
each pair, so the calls inline and no wind or scheme is chosen inside the hot loop).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kitetow._jit import fixed_tuple, njit, njit_callee
from kitetow.physics.layout import (
    CRASHED,
    N_PARAM,
    NONFINITE,
    O_BETA,
    O_DX,
    O_DY,
    O_KZ,
    O_MEAN_POWER,
    O_N_STEPS,
    O_T,
    O_VVX,
    O_VVY,
    P_DT,
    P_INV_R,
    P_N_MAX,
    P_N_SUB,
    P_R,
    P_Z_CRASH,
    RUNNING,
    S_AKX,
    S_AKY,
    S_AKZ,
    S_AVX,
    S_AVY,
    S_HELD,
    S_IALPHA,
    S_IPSI,
    S_KVX,
    S_KVY,
    S_KVZ,
    S_KX,
    S_KY,
    S_KZ,
    S_N_FALLBACK,
    S_SINBETA,
    S_STEP,
    S_T,
    S_TENSION,
    S_VVX,
    S_VVY,
    S_VX,
    S_VY,
    S_WIND_T0,
    S_WORK,
    TIME_LIMIT,
)

#: Number of actions: (A_alpha, A_psi) in {-1, 0, 1}^2, index a = 3 (A_alpha + 1) + (A_psi + 1).
N_ACTIONS = 9


@njit
def reset_state(
    s: np.ndarray,
    p: np.ndarray,
    x0: float,
    y0: float,
    theta0: float,
    phi0: float,
    i_alpha: int,
    i_psi: int,
    wind_t0: float,
) -> None:
    """Put the system at rest with the vehicle at (x0, y0, 0) and the tether at (theta0, phi0).

    ``theta0`` is the polar angle from the vertical [rad], ``phi0`` the azimuth from +x [rad].
    """
    s[:] = 0.0
    r = p[P_R]
    s[S_VX] = x0
    s[S_VY] = y0
    s[S_KX] = x0 + r * np.sin(theta0) * np.cos(phi0)
    s[S_KY] = y0 + r * np.sin(theta0) * np.sin(phi0)
    s[S_KZ] = r * np.cos(theta0)
    s[S_IALPHA] = float(i_alpha)
    s[S_IPSI] = float(i_psi)
    s[S_WIND_T0] = wind_t0


@njit_callee
def apply_action(s: np.ndarray, action: int, n_alpha: int, n_psi: int) -> None:
    """Move the (alpha, psi) indices by the action, clamping at the ends of the grids."""
    ia = int(s[S_IALPHA]) + action // 3 - 1
    ip = int(s[S_IPSI]) + action % 3 - 1
    s[S_IALPHA] = float(min(max(ia, 0), n_alpha - 1))
    s[S_IPSI] = float(min(max(ip, 0), n_psi - 1))


def max_spacing(grid: np.ndarray) -> float:
    """The largest step between neighbours of ``grid`` (0 for a single value): the rate limit
    of one grid step per decision of the environments' Box actions."""
    return float(np.max(np.diff(grid))) if grid.shape[0] > 1 else 0.0


@njit_callee
def rate_limited(target: float, current: float, lo: float, hi: float, max_step: float) -> float:
    """``target`` clipped to [lo, hi], then to within ``max_step`` of ``current`` (the target
    itself, unchanged, whenever it is within reach)."""
    v = min(max(target, lo), hi)
    if v - current > max_step:
        v = current + max_step
    elif current - v > max_step:
        v = current - max_step
    return v


@njit_callee
def grid_interval(grid: np.ndarray, v: float) -> int:
    """The largest j <= n - 2 with grid[j] <= v (0 for a grid of one value)."""
    j = 0
    while j < grid.shape[0] - 2 and grid[j + 1] <= v:
        j += 1
    return j


@njit_callee
def nearest_index(grid: np.ndarray, v: float, j: int) -> int:
    """The index of the grid value nearest to ``v`` among j and j + 1 (the lower on a tie)."""
    if j + 1 < grid.shape[0] and grid[j + 1] - v < v - grid[j]:
        return j + 1
    return j


@njit_callee
def continuous_controls(
    s: np.ndarray,
    alpha_cmd: float,
    psi_cmd: float,
    alpha_now: float,
    psi_now: float,
    max_dalpha: float,
    max_dpsi: float,
    alpha_tab: np.ndarray,
    cl_tab: np.ndarray,
    cd_tab: np.ndarray,
    psi_tab: np.ndarray,
) -> tuple[float, float, float, float]:
    """The applied angles and aerodynamic coefficients (alpha, psi, cl, cd) of a continuous
    command; sets the state's grid indices (``S_IALPHA``, ``S_IPSI``) to the nearest points.

    The targets ``alpha_cmd``, ``psi_cmd`` [rad] are clipped to the grids' ranges, then to
    within ``max_dalpha``, ``max_dpsi`` [rad] of the angles applied so far (``alpha_now``,
    ``psi_now``). CL and CD are interpolated linearly in alpha between the table's points,
    (1 - w) c_j + w c_(j+1), so a command on a grid value gives the table's value exactly.
    The towing environment's Box actions and the pumping environment's share this function.
    """
    a = rate_limited(alpha_cmd, alpha_now, alpha_tab[0], alpha_tab[-1], max_dalpha)
    ps = rate_limited(psi_cmd, psi_now, psi_tab[0], psi_tab[-1], max_dpsi)
    j = grid_interval(alpha_tab, a)
    if alpha_tab.shape[0] > 1:
        w = (a - alpha_tab[j]) / (alpha_tab[j + 1] - alpha_tab[j])
        w = min(max(w, 0.0), 1.0)
        cl = (1.0 - w) * cl_tab[j] + w * cl_tab[j + 1]
        cd = (1.0 - w) * cd_tab[j] + w * cd_tab[j + 1]
    else:
        cl = cl_tab[0]
        cd = cd_tab[0]
    s[S_IALPHA] = float(nearest_index(alpha_tab, a, j))
    s[S_IPSI] = float(nearest_index(psi_tab, ps, grid_interval(psi_tab, ps)))
    return a, ps, cl, cd


@njit_callee
def is_finite_state(s: np.ndarray) -> bool:
    """True when every position and velocity is finite."""
    acc = (
        s[S_KX] + s[S_KY] + s[S_KZ] + s[S_KVX] + s[S_KVY] + s[S_KVZ]
        + s[S_VX] + s[S_VY] + s[S_VVX] + s[S_VVY]
    )  # fmt: skip
    return np.isfinite(acc)


@njit_callee
def load_y(s: np.ndarray) -> Any:
    """The kinematic 10-tuple of the state array ``s`` (see :mod:`kitetow.physics.integrators`)."""
    return (
        s[S_KX], s[S_KY], s[S_KZ], s[S_KVX], s[S_KVY], s[S_KVZ],
        s[S_VX], s[S_VY], s[S_VVX], s[S_VVY],
    )  # fmt: skip


@njit_callee
def store(s: np.ndarray, y: Any, aux: Any, n_step: int, h: float) -> None:
    """Write the kinematic tuple ``y``, the step's diagnostics ``aux`` and the clock into ``s``."""
    s[S_KX], s[S_KY], s[S_KZ] = y[0], y[1], y[2]
    s[S_KVX], s[S_KVY], s[S_KVZ] = y[3], y[4], y[5]
    s[S_VX], s[S_VY], s[S_VVX], s[S_VVY] = y[6], y[7], y[8], y[9]
    s[S_AKX], s[S_AKY], s[S_AKZ], s[S_AVX], s[S_AVY] = aux[0], aux[1], aux[2], aux[3], aux[4]
    s[S_TENSION] = aux[5]
    s[S_HELD] = 1.0 if aux[6] else 0.0
    s[S_SINBETA] = aux[8]
    s[S_STEP] = float(n_step)
    s[S_T] = n_step * h


@njit_callee
def param_tuple(p: np.ndarray) -> Any:
    """The parameter vector as a tuple (register values in the batch kernel: no loads that
    could alias its scratch stores, so nothing blocks vectorisation)."""
    return fixed_tuple(p, N_PARAM)


@njit_callee
def load_aux(s: np.ndarray) -> Any:
    """The step diagnostics stored in ``s``, as the ``aux`` tuple of the integrators."""
    return (
        s[S_AKX], s[S_AKY], s[S_AKZ], s[S_AVX], s[S_AVY], s[S_TENSION],
        s[S_HELD] != 0.0, False, s[S_SINBETA],
    )  # fmt: skip


@njit_callee
def finish_interval(
    s: np.ndarray,
    p: np.ndarray,
    y: Any,
    aux: Any,
    n_done: int,
    crashed: bool,
    work: float,
    n_fallback: float,
    x_start: float,
    y_start: float,
    out: np.ndarray,
) -> int:
    """Store the end of an interval of ``n_done`` steps into ``s`` and ``out``; the status.

    Shared by :func:`integrate_interval` and :func:`integrate_interval_batch`.
    """
    h = p[P_DT]
    n = int(s[S_STEP]) + n_done
    status = RUNNING
    if crashed:
        status = CRASHED
    elif n_done > 0 and n >= int(p[P_N_MAX]) + 1:
        status = TIME_LIMIT
    store(s, y, aux, n, h)
    s[S_N_FALLBACK] += n_fallback
    s[S_WORK] += work * h
    if not is_finite_state(s):
        status = NONFINITE
    out[O_N_STEPS] = n_done
    out[O_DX] = y[6] - x_start
    out[O_DY] = y[7] - y_start
    out[O_VVX] = y[8]
    out[O_VVY] = y[9]
    out[O_KZ] = y[2]
    out[O_BETA] = np.arcsin(min(1.0, max(-1.0, aux[8])))
    out[O_T] = s[S_T]
    out[O_MEAN_POWER] = work / n_done if n_done > 0 else 0.0
    return status


@njit_callee
def steps_allowed(s: np.ndarray, p: np.ndarray, n_steps: int) -> int:
    """Steps an interval of ``n_steps`` may take before the time limit (at least 1 if
    ``n_steps`` >= 1: the limit is checked after a step, as the original code)."""
    if n_steps <= 0:
        return 0
    return max(1, min(n_steps, int(p[P_N_MAX]) + 1 - int(s[S_STEP])))


@njit
def integrate_interval(
    s: np.ndarray,
    p: np.ndarray,
    cl: float,
    cd: float,
    psi: float,
    n_steps: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
) -> int:
    """Integrate up to ``n_steps`` physics steps with fixed controls; stop on crash or time limit.

    Writes the interval's diagnostics into ``out`` (``O_*`` indices) and returns the status.
    The time limit fires once the episode has done ``N_MAX + 1`` steps, so a full episode has
    T/dt_dec + 1 decisions, the last of one physics step (as the original code, spec 3.4).

    The loop carries only the kinematic tuple, the work, the fallback count and the clock: the
    step's diagnostics ``aux`` are needed only after the last step, and the loop is written
    with its exits after the step so that they are not loop-carried (fewer registers, no
    spills); the time limit is folded into the trip count.
    """
    cpsi = np.cos(psi)
    spsi = np.sin(psi)
    h = p[P_DT]
    inv_r = p[P_INV_R]
    z_crash = p[P_Z_CRASH]
    t0 = s[S_WIND_T0]
    y = load_y(s)
    x_start = y[6]
    y_start = y[7]
    n_run = steps_allowed(s, p, n_steps)
    pt = param_tuple(p)  # parameters as values: no reference counting of p inside the loop
    work = 0.0
    n_fallback = 0.0
    n_done = 0
    crashed = False
    if n_run == 0:
        aux = load_aux(s)
    else:
        nf = s[S_STEP]  # the step count as a float (exact): t = t0 + n h as before
        while True:
            y, aux = step(pt, y, t0 + nf * h, cl, cd, cpsi, spsi, wind, wdata, wrng)
            nf += 1.0
            n_done += 1
            # traction power T e_r,h . v_v, with the step's tension and the new vehicle velocity
            work += aux[5] * inv_r * ((y[0] - y[6]) * y[8] + (y[1] - y[7]) * y[9])
            n_fallback += 1.0 if aux[7] else 0.0
            if y[2] <= z_crash:
                crashed = True
                break
            if n_done >= n_run:
                break
    return finish_interval(s, p, y, aux, n_done, crashed, work, n_fallback, x_start, y_start, out)


@njit
def run_decision(
    s: np.ndarray,
    p: np.ndarray,
    cl_table: np.ndarray,
    cd_table: np.ndarray,
    psi_table: np.ndarray,
    action: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
) -> int:
    """Apply ``action`` to the control indices and integrate one decision interval.

    The interval is ``P_N_SUB`` physics steps (0.25 s at 1 ms), shorter on a crash or at the
    time limit. Returns the status (``kitetow.physics.layout``); diagnostics go to ``out``.
    """
    apply_action(s, action, cl_table.shape[0], psi_table.shape[0])
    ia = int(s[S_IALPHA])
    ip = int(s[S_IPSI])
    return integrate_interval(
        s,
        p,
        cl_table[ia],
        cd_table[ia],
        psi_table[ip],
        int(p[P_N_SUB]),
        step,
        wind,
        wdata,
        wrng,
        out,
    )


@njit
def rollout_fixed(
    s: np.ndarray,
    p: np.ndarray,
    cl: float,
    cd: float,
    psi: float,
    n_steps: int,
    record_every: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    traj: np.ndarray,
) -> int:
    """Integrate ``n_steps`` with fixed controls, storing the state every ``record_every`` steps.

    ``traj`` has shape ``(n_steps // record_every + 1, N_STATE)``; row 0 is the initial state.
    Crash and time limit are ignored (for physics tests; the state keeps the step count).
    Returns the number of rows written.
    """
    cpsi = np.cos(psi)
    spsi = np.sin(psi)
    h = p[P_DT]
    t0 = s[S_WIND_T0]
    n = int(s[S_STEP])
    y = load_y(s)
    aux = load_aux(s)
    pt = param_tuple(p)
    traj[0, :] = s
    rows = 1
    for i in range(n_steps):
        y, aux = step(pt, y, t0 + n * h, cl, cd, cpsi, spsi, wind, wdata, wrng)
        n += 1
        if aux[7]:
            s[S_N_FALLBACK] += 1.0
        if (i + 1) % record_every == 0 and rows < traj.shape[0]:
            store(s, y, aux, n, h)
            traj[rows, :] = s
            rows += 1
    store(s, y, aux, n, h)
    return rows
