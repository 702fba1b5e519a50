"""The compiled pieces of a step and a reset, shared by :class:`~kitetow.env.KiteTowEnv`,
the vector environment and the deep-RL evaluation: Box features, the controls of an action
(a Discrete(9) grid move or a rate-limited Box command), the reward and observation of a
decision.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee
from kitetow.env.spaces import (
    AP_BOX,
    AP_MAX_DALPHA,
    AP_MAX_DPSI,
    C_ALPHA,
    C_PSI,
    F_ALPHA,
    F_BETA,
    F_KITE_HEIGHT,
    F_KITE_VX,
    F_KITE_VY,
    F_KITE_VZ,
    F_KITE_X_REL,
    F_KITE_Y_REL,
    F_PSI,
    F_VEHICLE_VX,
    F_VEHICLE_VY,
    V_ALPHA,
    V_BETA,
    V_DX,
    V_DY,
    V_KZ,
    V_N_STEPS,
    V_OBS,
    V_PENALTY,
    V_POWER,
    V_PSI,
    V_REWARD,
    V_TIME,
    V_VVX,
    V_VVY,
    V_VX,
    V_VY,
    V_WIND_T0,
    V_X0,
    V_Y0,
)
from kitetow.physics.decision import apply_action, continuous_controls, integrate_interval
from kitetow.physics.layout import (
    CRASHED,
    NONFINITE,
    O_BETA,
    O_DX,
    O_DY,
    O_KZ,
    O_MEAN_POWER,
    O_N_STEPS,
    O_VVX,
    O_VVY,
    P_N_SUB,
    S_IALPHA,
    S_IPSI,
    S_KVX,
    S_KVY,
    S_KVZ,
    S_KX,
    S_KY,
    S_KZ,
    S_SINBETA,
    S_T,
    S_VVX,
    S_VVY,
    S_VX,
    S_VY,
    S_WIND_T0,
)
from kitetow.rl.rewards import crash_penalty, decision_reward
from kitetow.rl.spaces import observe_beta, observe_state


class FeatureBundle(NamedTuple):
    """The Box observation's features, as one value for the compiled kernels (empty arrays for
    the discrete observation).

    Attributes:
        codes: feature codes (``F_*`` of :mod:`kitetow.env.spaces`), int64.
        low, high: their bounds [SI units of each feature].
    """

    codes: NDArray[np.int64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]


@njit_callee
def box_features(
    s: np.ndarray,
    beta: float,
    ctrl: np.ndarray,
    codes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feat: np.ndarray,
) -> None:
    """Write the features ``codes`` (``F_*``) of state ``s`` into ``feat``, clipped to [low, high].

    ``beta`` [rad] is the relative-wind angle of the last physics step; a non-finite value (only
    possible when the episode ends as non-finite) is written as 0 clipped into the bounds.
    ``ctrl`` holds the applied attack and bank angles (``C_ALPHA``, ``C_PSI``) [rad].
    """
    for j in range(codes.shape[0]):
        c = codes[j]
        if c == F_ALPHA:
            v = ctrl[C_ALPHA]
        elif c == F_PSI:
            v = ctrl[C_PSI]
        elif c == F_BETA:
            v = beta
        elif c == F_KITE_HEIGHT:
            v = s[S_KZ]
        elif c == F_KITE_X_REL:
            v = s[S_KX] - s[S_VX]
        elif c == F_KITE_Y_REL:
            v = s[S_KY] - s[S_VY]
        elif c == F_KITE_VX:
            v = s[S_KVX]
        elif c == F_KITE_VY:
            v = s[S_KVY]
        elif c == F_KITE_VZ:
            v = s[S_KVZ]
        elif c == F_VEHICLE_VX:
            v = s[S_VVX]
        elif c == F_VEHICLE_VY:
            v = s[S_VVY]
        else:
            v = s[S_T]
        if not np.isfinite(v):
            v = 0.0
        feat[j] = min(max(v, low[j]), high[j])


@njit_callee
def box_controls(
    s: np.ndarray,
    ctrl: np.ndarray,
    alpha_cmd: float,
    psi_cmd: float,
    ap: np.ndarray,
    alpha_tab: np.ndarray,
    cl_tab: np.ndarray,
    cd_tab: np.ndarray,
    psi_tab: np.ndarray,
) -> tuple[float, float, float]:
    """The controls (cl, cd, psi) of a continuous command; updates ``ctrl`` and the indices.

    The targets ``alpha_cmd``, ``psi_cmd`` [rad] are clipped to the grids' ranges
    [alpha_min, alpha_max] x [psi_min, psi_max], then to at most ``ap[AP_MAX_DALPHA]``,
    ``ap[AP_MAX_DPSI]`` [rad] from the angles applied so far (``ctrl``), which they replace
    (:func:`~kitetow.physics.decision.continuous_controls`: CL and CD interpolated linearly in
    alpha; the state's indices ``S_IALPHA``, ``S_IPSI`` become the nearest grid points, for
    the discrete observation).
    """
    a, ps, cl, cd = continuous_controls(
        s, alpha_cmd, psi_cmd, ctrl[C_ALPHA], ctrl[C_PSI], ap[AP_MAX_DALPHA], ap[AP_MAX_DPSI],
        alpha_tab, cl_tab, cd_tab, psi_tab,
    )  # fmt: skip
    ctrl[C_ALPHA] = a
    ctrl[C_PSI] = ps
    return cl, cd, ps


@njit_callee
def set_controls(
    s: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    ap: np.ndarray,
    phys: Any,
) -> tuple[float, float, float]:
    """Apply the action ``act`` (float64[2]) and return the interval's controls (cl, cd, psi).

    Discrete (``ap[AP_BOX] == 0``): ``act[0]`` is the action index, applied by
    :func:`~kitetow.physics.decision.apply_action` and the tables exactly as
    :func:`~kitetow.physics.decision.run_decision` does. Box: ``act`` = (alpha, psi) targets
    [rad], through :func:`box_controls`. ``ctrl`` receives the applied angles either way.
    ``phys`` is the :class:`~kitetow.physics.params.PhysicsBundle` (its tables).
    """
    alpha_tab, cl_tab, cd_tab, psi_tab = phys.alpha, phys.cl, phys.cd, phys.psi
    if ap[AP_BOX] != 0.0:
        return box_controls(s, ctrl, act[0], act[1], ap, alpha_tab, cl_tab, cd_tab, psi_tab)
    apply_action(s, int(act[0]), cl_tab.shape[0], psi_tab.shape[0])
    ia = int(s[S_IALPHA])
    ip = int(s[S_IPSI])
    ctrl[C_ALPHA] = alpha_tab[ia]
    ctrl[C_PSI] = psi_tab[ip]
    return cl_tab[ia], cd_tab[ia], psi_tab[ip]


@njit_callee
def step_result(
    s: np.ndarray,
    ctrl: np.ndarray,
    out: np.ndarray,
    status: int,
    task: Any,
    n_psi: int,
    fb: Any,
    feat: np.ndarray,
    res: np.ndarray,
) -> None:
    """Reward, penalty, observation and diagnostics of a decision that ended with ``status``.

    :func:`~kitetow.rl.rewards.decision_reward`, :func:`~kitetow.rl.rewards.crash_penalty` (on
    a crash or a non-finite state) and :func:`~kitetow.rl.spaces.observe_beta`, exactly as the
    trainer's chunk kernel does, with the task bundle ``task``
    (:class:`~kitetow.rl.bundles.TaskBundle`); fills ``res`` (``V_*``) and, when the
    :class:`FeatureBundle` ``fb`` has features, the Box features ``feat``.
    """
    rp, edges = task.rp, task.edges
    codes, low, high = fb
    res[V_REWARD] = decision_reward(out, rp)
    if status in (CRASHED, NONFINITE):
        res[V_PENALTY] = crash_penalty(s[S_T], rp)
    else:
        res[V_PENALTY] = 0.0
    res[V_OBS] = observe_beta(s, out[O_BETA], edges, n_psi)
    if codes.shape[0] > 0:
        box_features(s, out[O_BETA], ctrl, codes, low, high, feat)
    res[V_TIME] = s[S_T]
    res[V_VX] = s[S_VX]
    res[V_VY] = s[S_VY]
    res[V_DX] = out[O_DX]
    res[V_DY] = out[O_DY]
    res[V_VVX] = out[O_VVX]
    res[V_VVY] = out[O_VVY]
    res[V_KZ] = out[O_KZ]
    res[V_BETA] = out[O_BETA]
    res[V_POWER] = out[O_MEAN_POWER]
    res[V_ALPHA] = ctrl[C_ALPHA]
    res[V_PSI] = ctrl[C_PSI]
    res[V_N_STEPS] = out[O_N_STEPS]
    res[V_X0] = 0.0  # reset-only entries
    res[V_Y0] = 0.0
    res[V_WIND_T0] = 0.0


@njit
def reset_result(
    s: np.ndarray,
    ctrl: np.ndarray,
    x0: float,
    y0: float,
    phys: Any,
    task: Any,
    fb: Any,
    feat: np.ndarray,
    res: np.ndarray,
) -> None:
    """Controls, observation and diagnostics of an episode just started in ``s`` at (x0, y0).

    The applied angles ``ctrl`` become the grid values of the start indices; the observation is
    :func:`~kitetow.rl.spaces.observe_state` (beta of the stored sin beta, 0 at rest).
    ``phys``, ``task``, ``fb``: the physics, task and feature bundles.
    """
    alpha_tab, psi_tab, edges = phys.alpha, phys.psi, task.edges
    codes, low, high = fb
    ctrl[C_ALPHA] = alpha_tab[int(s[S_IALPHA])]
    ctrl[C_PSI] = psi_tab[int(s[S_IPSI])]
    res[:] = 0.0
    res[V_OBS] = observe_state(s, edges, psi_tab.shape[0])
    if codes.shape[0] > 0:
        beta = np.arcsin(min(1.0, max(-1.0, s[S_SINBETA])))
        box_features(s, beta, ctrl, codes, low, high, feat)
    res[V_VX] = x0
    res[V_VY] = y0
    res[V_VVX] = s[S_VVX]
    res[V_VVY] = s[S_VVY]
    res[V_KZ] = s[S_KZ]
    res[V_ALPHA] = ctrl[C_ALPHA]
    res[V_PSI] = ctrl[C_PSI]
    res[V_X0] = x0
    res[V_Y0] = y0
    res[V_WIND_T0] = s[S_WIND_T0]


@njit
def env_step(
    s: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    ap: np.ndarray,
    phys: Any,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
    task: Any,
    fb: Any,
    feat: np.ndarray,
    res: np.ndarray,
) -> int:
    """One environment step: controls, decision, reward, penalty and observation in one call.

    :func:`set_controls` (for a discrete action the same operations as
    :func:`~kitetow.physics.decision.run_decision`), then
    :func:`~kitetow.physics.decision.integrate_interval` for one decision interval
    (``P_N_SUB`` physics steps) and :func:`step_result`. Returns the status code.

    ``phys``: :class:`~kitetow.physics.params.PhysicsBundle`; ``task``:
    :class:`~kitetow.rl.bundles.TaskBundle`; ``fb``: :class:`FeatureBundle`.
    """
    p = phys.p
    c_l, c_d, ps = set_controls(s, ctrl, act, ap, phys)
    status = integrate_interval(s, p, c_l, c_d, ps, int(p[P_N_SUB]), step, wind, wdata, wrng, out)
    step_result(s, ctrl, out, status, task, phys.psi.shape[0], fb, feat, res)
    return status
