"""The compiled episode loop of every fixed-policy evaluation: the policy codes, the action
of a policy in an observation, one recorded decision, one episode, a batch of episodes in
parallel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import prange

from kitetow._jit import njit, njit_callee, njit_parallel
from kitetow.physics.decision import N_ACTIONS, apply_action, integrate_interval, run_decision
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    O_BETA,
    O_DX,
    O_DY,
    O_KZ,
    O_MEAN_POWER,
    O_N_STEPS,
    P_N_SUB,
    RUNNING,
    S_IALPHA,
    S_IPSI,
    S_KX,
    S_KY,
    S_KZ,
    S_N_FALLBACK,
    S_T,
    S_TENSION,
    S_VX,
    S_VY,
    S_WIND_T0,
    S_WORK,
)
from kitetow.rl.episode import random_index, reset_env
from kitetow.rl.evaluate.records import (
    DF_BETA,
    DF_REWARD,
    EF_CRASH_T,
    EF_DIST,
    EF_DUR,
    EF_HEIGHT,
    EF_PATH,
    EF_POWER,
    EF_RET,
    EF_T0,
    EF_X,
    EF_X0,
    EF_Y,
    EF_Y0,
    EI_ALPHA0,
    EI_CRASHED,
    EI_FALLBACK,
    EI_LEN,
    EI_NONFINITE,
    EI_PSI0,
    TR_ALPHA,
    TR_BETA,
    TR_KX,
    TR_KY,
    TR_KZ,
    TR_POWER,
    TR_PSI,
    TR_T,
    TR_TENSION,
    TR_VX,
    TR_VY,
)
from kitetow.rl.rewards import crash_penalty, decision_reward
from kitetow.rl.sarsa import greedy
from kitetow.rl.spaces import beta_bin, flat_index

POLICY_GREEDY = 0
POLICY_RULE = 1
POLICY_MIXED = 2
POLICY_RANDOM = 3
POLICY_CONSTANT = 4


@dataclass(frozen=True)
class PolicyKind:
    """One registered kind of fixed policy.

    Attributes:
        name: the kind's name (:attr:`kitetow.rl.evaluate.Policy.kind`).
        code: the compiled episode loop's code (``POLICY_*``).
        needs_q: True if the policy reads a Q table.
        needs_psi_target: True if the policy follows a rule table (bank-angle targets).
    """

    name: str
    code: int
    needs_q: bool
    needs_psi_target: bool


#: The registry: kind -> :class:`PolicyKind`.
POLICY_REGISTRY: dict[str, PolicyKind] = {
    e.name: e
    for e in (
        PolicyKind("greedy", POLICY_GREEDY, needs_q=True, needs_psi_target=False),
        PolicyKind("rule", POLICY_RULE, needs_q=False, needs_psi_target=True),
        PolicyKind("mixed", POLICY_MIXED, needs_q=True, needs_psi_target=True),
        PolicyKind("random", POLICY_RANDOM, needs_q=False, needs_psi_target=False),
        PolicyKind("constant", POLICY_CONSTANT, needs_q=False, needs_psi_target=False),
    )
}
#: Policy kinds -> kernel codes (a view of :data:`POLICY_REGISTRY`).
POLICY_KINDS: dict[str, int] = {n: e.code for n, e in POLICY_REGISTRY.items()}


# ----------------------------------------------------------------------------- compiled kernels
#: Policy parameter vector (int64) of the kernels: kind, attack-angle target of a rule (-1 hold),
#: first decision of the rule in a mixed policy, action of a constant policy.
PI_KIND, PI_ALPHA_TARGET, PI_SWITCH, PI_ACTION = range(4)
N_PI = 4


@njit_callee
def rule_action(
    i_alpha: int, i_psi: int, i_beta: int, psi_target: np.ndarray, alpha_target: int
) -> int:
    """Action of a rule table: one index step towards the targets (0 where already there).

    ``psi_target[i_beta]`` is the target bank-angle index; ``alpha_target`` the target
    attack-angle index, or -1 to hold the current one.
    """
    da = 0
    if alpha_target >= 0:
        if i_alpha < alpha_target:
            da = 1
        elif i_alpha > alpha_target:
            da = -1
    tp = psi_target[i_beta]
    dp = 0
    if i_psi < tp:
        dp = 1
    elif i_psi > tp:
        dp = -1
    return 3 * (da + 1) + (dp + 1)


@njit_callee
def choose_action(
    pol: np.ndarray,
    q: np.ndarray,
    psi_target: np.ndarray,
    k: int,
    i_alpha: int,
    i_psi: int,
    i_beta: int,
    n_psi: int,
    n_beta: int,
    prng: np.ndarray,
) -> int:
    """Action of the policy ``pol`` (``PI_*`` vector, kind ``POLICY_*``) at decision ``k``."""
    kind = pol[PI_KIND]
    if kind == POLICY_RANDOM:
        return random_index(prng, N_ACTIONS)
    if kind == POLICY_CONSTANT:
        return pol[PI_ACTION]
    if kind == POLICY_RULE or (kind == POLICY_MIXED and k >= pol[PI_SWITCH]):
        return rule_action(i_alpha, i_psi, i_beta, psi_target, pol[PI_ALPHA_TARGET])
    return greedy(q, flat_index(i_alpha, i_psi, i_beta, n_psi, n_beta))


@njit_callee
def _sample(tr: np.ndarray, s: np.ndarray, alpha: np.ndarray, psi: np.ndarray, beta: float,
            power: float) -> None:  # fmt: skip
    tr[TR_T] = s[S_T]
    tr[TR_KX] = s[S_KX]
    tr[TR_KY] = s[S_KY]
    tr[TR_KZ] = s[S_KZ]
    tr[TR_VX] = s[S_VX]
    tr[TR_VY] = s[S_VY]
    tr[TR_ALPHA] = alpha[int(s[S_IALPHA])]
    tr[TR_PSI] = psi[int(s[S_IPSI])]
    tr[TR_BETA] = beta
    tr[TR_TENSION] = s[S_TENSION]
    tr[TR_POWER] = power


@njit_callee
def sampled_decision(
    s: np.ndarray,
    p: np.ndarray,
    cl: np.ndarray,
    cd: np.ndarray,
    alpha: np.ndarray,
    psi: np.ndarray,
    action: int,
    n_samples: int,
    step: Any,
    wind: Any,
    wdata: Any,
    rng: np.ndarray,
    out: np.ndarray,
    traj: np.ndarray,
    rec: int,
) -> tuple[int, int]:
    """:func:`~kitetow.physics.decision.run_decision`, recording ``n_samples`` trajectory
    samples into ``traj[rec:]`` along the interval; returns (status, next free row).

    The interval's ``P_N_SUB`` physics steps are integrated by the same
    :func:`~kitetow.physics.decision.integrate_interval` in ``n_samples`` pieces (as even as
    the step count allows, ``1 <= n_samples <= P_N_SUB``); the state only passes through the
    state array between pieces, so the flight is bit for bit the one of ``run_decision``.
    ``out`` then describes the whole interval; its mean power (and the episode's work) is
    summed per piece, so it may differ from ``run_decision``'s in the last bits. A non-finite
    state is detected at the end of a piece instead of the end of the interval.
    """
    apply_action(s, action, cl.shape[0], psi.shape[0])
    ia = int(s[S_IALPHA])
    ip = int(s[S_IPSI])
    n_sub = int(p[P_N_SUB])
    x_start = s[S_VX]
    y_start = s[S_VY]
    done = 0
    work = 0.0
    status = RUNNING
    j = 0
    while status == RUNNING and done < n_sub:
        j += 1
        n = (j * n_sub) // n_samples - done
        status = integrate_interval(s, p, cl[ia], cd[ia], psi[ip], n, step, wind, wdata, rng, out)
        n_done = int(out[O_N_STEPS])
        done += n_done
        work += out[O_MEAN_POWER] * n_done
        if rec < traj.shape[0]:
            _sample(traj[rec], s, alpha, psi, out[O_BETA], out[O_MEAN_POWER])
            rec += 1
    out[O_N_STEPS] = done
    out[O_DX] = s[S_VX] - x_start
    out[O_DY] = s[S_VY] - y_start
    out[O_MEAN_POWER] = work / done if done > 0 else 0.0
    return status, rec


@njit
def play_episode(
    pol: np.ndarray,
    q: np.ndarray,
    psi_target: np.ndarray,
    phys: Any,
    task: Any,
    step: Any,
    wind: Any,
    wdata: Any,
    rng: np.ndarray,
    prng: np.ndarray,
    every: int,
    fine: int,
    ef: np.ndarray,
    ei: np.ndarray,
    dec_i: np.ndarray,
    dec_f: np.ndarray,
    traj: np.ndarray,
) -> None:
    """One episode of a fixed policy: the only rollout loop of the package's evaluations.

    ``phys``: the :class:`~kitetow.physics.params.PhysicsBundle`; ``task``: the
    :class:`~kitetow.rl.bundles.TaskBundle` (beta edges, reward and initial-condition
    parameters of the test episodes).
    Fills the episode's rows of the per-episode (``ef``, ``ei``) and per-decision (``dec_i``,
    ``dec_f``; as many decisions as they have rows) records and the trajectory ``traj``:
    sample 0 at t = 0, then, with ``fine = 0``, every ``every`` decisions and the final state,
    or, with ``fine > 0``, ``fine`` samples per decision interval (:func:`sampled_decision`).
    ``rng`` is the environment's stream (initial state, wind noise), ``prng`` the policy's
    (random actions; may be the same array).
    """
    p, cl, cd, alpha, psi = phys
    edges, rp, ic = task.edges, task.rp, task.ic
    n_alpha = cl.shape[0]
    n_psi = psi.shape[0]
    n_beta = edges.shape[0] - 1
    n_dec = dec_i.shape[0]
    n_rec = traj.shape[0]
    s = np.zeros(N_STATE)
    out = np.zeros(N_OUT)
    x0, y0 = reset_env(s, p, ic, rng, n_alpha, n_psi)
    ei[EI_ALPHA0] = int(s[S_IALPHA])
    ei[EI_PSI0] = int(s[S_IPSI])
    ef[EF_X0] = x0
    ef[EF_Y0] = y0
    ef[EF_T0] = s[S_WIND_T0]
    beta = 0.0  # at rest no step has run: sin(beta) = 0 (see kitetow.rl.spaces)
    rec = 0
    if n_rec > 0:
        _sample(traj[0], s, alpha, psi, beta, 0.0)
        rec = 1
    ret = 0.0
    path = 0.0
    zsum = 0.0
    k = 0
    status = RUNNING
    while status == RUNNING:
        ia = int(s[S_IALPHA])
        ip = int(s[S_IPSI])
        ib = beta_bin(beta, edges)
        a = choose_action(pol, q, psi_target, k, ia, ip, ib, n_psi, n_beta, prng)
        if fine > 0:
            status, rec = sampled_decision(
                s, p, cl, cd, alpha, psi, a, fine, step, wind, wdata, rng, out, traj, rec
            )
        else:
            status = run_decision(s, p, cl, cd, psi, a, step, wind, wdata, rng, out)
        r = decision_reward(out, rp)
        if k < n_dec:
            dec_i[k, 0] = ia
            dec_i[k, 1] = ip
            dec_i[k, 2] = ib
            dec_i[k, 3] = a
            dec_f[k, DF_BETA] = beta
            dec_f[k, DF_REWARD] = r
        ret += r
        path += np.sqrt(out[O_DX] ** 2 + out[O_DY] ** 2)
        zsum += out[O_KZ]
        beta = out[O_BETA]
        k += 1
        if fine == 0 and (k % every == 0 or status != RUNNING) and rec < n_rec:
            _sample(traj[rec], s, alpha, psi, beta, out[O_MEAN_POWER])
            rec += 1
    t_end = s[S_T]
    if status in (CRASHED, NONFINITE):
        ret += crash_penalty(t_end, rp)
    ef[EF_DIST] = s[S_VX] - x0
    ef[EF_PATH] = path
    ef[EF_RET] = ret
    ef[EF_DUR] = t_end
    ef[EF_CRASH_T] = t_end if status == CRASHED else np.nan
    ef[EF_POWER] = s[S_WORK] / t_end if t_end > 0.0 else 0.0
    ef[EF_HEIGHT] = zsum / k
    ef[EF_X] = s[S_VX]
    ef[EF_Y] = s[S_VY]
    ei[EI_LEN] = k
    ei[EI_CRASHED] = 1 if status == CRASHED else 0
    ei[EI_NONFINITE] = 1 if status == NONFINITE else 0
    ei[EI_FALLBACK] = int(s[S_N_FALLBACK])


@njit_parallel
def play_batch(
    pol: np.ndarray,
    q: np.ndarray,
    psi_target: np.ndarray,
    phys: Any,
    task: Any,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    pol_rng: np.ndarray,
    every: int,
    fine: int,
    ef: np.ndarray,
    ei: np.ndarray,
    dec_i: np.ndarray,
    dec_f: np.ndarray,
    traj: np.ndarray,
) -> None:
    """:func:`play_episode` for each row of ``env_rng`` (and of every record array), in
    parallel over the cores (numba ``prange``)."""
    for i in prange(env_rng.shape[0]):
        play_episode(
            pol, q, psi_target, phys, task, step, wind, wdata, env_rng[i], pol_rng[i], every,
            fine, ef[i], ei[i], dec_i[i], dec_f[i], traj[i],
        )  # fmt: skip
