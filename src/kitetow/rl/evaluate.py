"""Compiled batch evaluation of fixed policies on test episodes, recorded for analysis.

A policy (:class:`Policy`) is one of

* ``greedy``: argmax of a Q table in the current observation, ties to the lowest index (the
  learned policy, spec 4.1: epsilon = 0);
* ``rule``: a rule table (:mod:`kitetow.rl.distill`): the attack-angle index moves one step per
  decision towards a target (or is held), the bank-angle index one step towards a target that
  depends on the observed beta bin (the distilled policy of the paper, Fig. 4b; a constant target
  gives the fixed-control baseline);
* ``mixed``: greedy for the decisions that start before ``switch_time``, the rule afterwards
  (spec 4.1: decision k uses the first policy while k < floor(switch_time / dt_dec) + 1, i.e.
  401 decisions for 100 s);
* ``random``: a uniform action at every decision;
* ``constant``: the same action at every decision (:mod:`kitetow.rl.policies`' ``fixed``).

**One rollout.** Every evaluation of a fixed policy in the package (:func:`evaluate`,
:func:`flight_episode`, :func:`kitetow.rl.policies.rollout`) runs the one compiled episode
loop :func:`play_episode` through :func:`run_episodes`.

**Test episodes** differ from training (:func:`evaluate`): the vehicle start is drawn from
``config.initial`` ranges, alpha0 and psi0 are uniformly random grid values, and with
``protocol="random"`` (the default) the flow clock starts at a random time in the flow's period
(winds with a period, i.e. gridded/synthetic frames). ``protocol="paper"`` starts every episode at
flow time 0 (spec 4.1: the flow restarted at frame 1000 for each of the 166 episodes).

**Streams.** ``numpy.random.SeedSequence([seed, EVAL_STREAM_KEY])`` spawns two sets of one
xoshiro stream per episode: the environment streams (initial conditions, flow-time offset, wind
noise) and the policy streams (random actions). Episode i of two evaluations with the same seed
therefore starts from the same state whatever the policy, and results do not depend on the
number of threads or on how the episodes are split into chunks.

**Records** (per episode, per decision and a decimated trajectory) are written by the compiled
kernel into preallocated arrays; :func:`evaluate` returns them as one :class:`xarray.Dataset`
(saved as netCDF by :func:`save_evaluation`). :func:`flight_episode` re-flies one test episode
with its trajectory sampled inside the decisions (every 0.025 s by default), for figures and
animations. All quantities SI (m, s, rad, N, W).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal
from typing import Protocol as TypingProtocol

import numpy as np
import xarray as xr
from numba import prange
from numpy.typing import NDArray

from kitetow import __version__
from kitetow._jit import njit, njit_callee, njit_parallel
from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS, apply_action, integrate_interval, run_decision
from kitetow.physics.integrators import get_integrator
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
from kitetow.physics.params import pack
from kitetow.rl.episode import initial_params, random_index, reset_env
from kitetow.rl.rewards import crash_penalty, decision_reward, reward_params
from kitetow.rl.sarsa import greedy
from kitetow.rl.spaces import ObservationSpace, beta_bin, flat_index

#: Second word of the evaluation seed sequence, so evaluation streams never equal training ones.
EVAL_STREAM_KEY = 0x5EED_E7A1

POLICY_GREEDY = 0
POLICY_RULE = 1
POLICY_MIXED = 2
POLICY_RANDOM = 3
POLICY_CONSTANT = 4
#: Policy kinds -> kernel codes.
POLICY_KINDS: dict[str, int] = {
    "greedy": POLICY_GREEDY,
    "rule": POLICY_RULE,
    "mixed": POLICY_MIXED,
    "random": POLICY_RANDOM,
    "constant": POLICY_CONSTANT,
}

Protocol = Literal["random", "paper"]

# ----------------------------------------------------------------------------- record layouts
#: Per-episode float results: name, unit, description.
EPISODE_FLOAT: tuple[tuple[str, str, str], ...] = (
    ("distance", "m", "final x_v - x0, distance along the mean wind"),
    ("path_length", "m", "length of the vehicle's path on the ground"),
    ("return", "m", "sum of rewards + terminal penalty"),
    ("duration", "s", "episode time at the end"),
    ("crash_time", "s", "time of the crash, NaN if none"),
    ("mean_power", "W", "mean traction power T e_r,h . v_v over the episode"),
    ("mean_height", "m", "mean kite height at the ends of the decisions"),
    ("x0", "m", "initial vehicle x"),
    ("y0", "m", "initial vehicle y"),
    ("x_final", "m", "final vehicle x"),
    ("y_final", "m", "final vehicle y"),
    ("wind_time_offset", "s", "flow time at the episode start"),
)
#: Per-episode integer results: name, unit, description.
EPISODE_INT: tuple[tuple[str, str, str], ...] = (
    ("length", "1", "decisions in the episode"),
    ("crashed", "1", "1 if the kite crashed"),
    ("nonfinite", "1", "1 if the state became non-finite"),
    ("n_fallback", "1", "physics steps with the tension fallback"),
    ("i_alpha0", "1", "initial attack-angle index"),
    ("i_psi0", "1", "initial bank-angle index"),
)
#: Per-decision int8 records (observation before the action, and the action); -1 after the end.
DECISION_INT: tuple[tuple[str, str], ...] = (
    ("dec_i_alpha", "attack-angle index observed at decision k (before its action)"),
    ("dec_i_psi", "bank-angle index observed at decision k (before its action)"),
    ("dec_i_beta", "beta bin observed at decision k"),
    ("dec_action", "action taken at decision k, 3 (A_alpha + 1) + (A_psi + 1)"),
)
#: Trajectory samples (float32): name, unit, description. Sample 0 is t = 0, then every
#: ``every`` decisions, and the final state; NaN after the end.
TRAJ_FLOAT: tuple[tuple[str, str, str], ...] = (
    ("time", "s", "episode time"),
    ("kite_x", "m", "kite x"),
    ("kite_y", "m", "kite y"),
    ("kite_z", "m", "kite height"),
    ("vehicle_x", "m", "vehicle x"),
    ("vehicle_y", "m", "vehicle y"),
    ("alpha", "rad", "attack angle during the last decision interval"),
    ("psi", "rad", "bank angle during the last decision interval"),
    ("beta", "rad", "relative-wind angle of the last physics step"),
    ("tension", "N", "tether tension of the last physics step"),
    ("power", "W", "mean traction power over the last decision interval"),
)
N_EF = len(EPISODE_FLOAT)
N_EI = len(EPISODE_INT)
N_TR = len(TRAJ_FLOAT)
(EF_DIST, EF_PATH, EF_RET, EF_DUR, EF_CRASH_T, EF_POWER, EF_HEIGHT, EF_X0, EF_Y0, EF_X, EF_Y,
 EF_T0) = range(N_EF)  # fmt: skip
EI_LEN, EI_CRASHED, EI_NONFINITE, EI_FALLBACK, EI_ALPHA0, EI_PSI0 = range(N_EI)
(TR_T, TR_KX, TR_KY, TR_KZ, TR_VX, TR_VY, TR_ALPHA, TR_PSI, TR_BETA, TR_TENSION,
 TR_POWER) = range(N_TR)  # fmt: skip


# ----------------------------------------------------------------------------- compiled kernels
#: Policy parameter vector (int64) of the kernels: kind, attack-angle target of a rule (-1 hold),
#: first decision of the rule in a mixed policy, action of a constant policy.
PI_KIND, PI_ALPHA_TARGET, PI_SWITCH, PI_ACTION = range(4)
N_PI = 4
#: Per-decision float record of the kernel: observed beta [rad] and the decision's reward [m].
DF_BETA, DF_REWARD = range(2)
N_DF = 2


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
    tabs: Any,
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

    ``tabs`` = (p, cl, cd, alpha, psi, beta_edges, reward params, initial-condition params).
    Fills the episode's rows of the per-episode (``ef``, ``ei``) and per-decision (``dec_i``,
    ``dec_f``; as many decisions as they have rows) records and the trajectory ``traj``:
    sample 0 at t = 0, then, with ``fine = 0``, every ``every`` decisions and the final state,
    or, with ``fine > 0``, ``fine`` samples per decision interval (:func:`sampled_decision`).
    ``rng`` is the environment's stream (initial state, wind noise), ``prng`` the policy's
    (random actions; may be the same array).
    """
    p, cl, cd, alpha, psi, edges, rp, ic = tabs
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
    tabs: Any,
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
            pol, q, psi_target, tabs, step, wind, wdata, env_rng[i], pol_rng[i], every, fine,
            ef[i], ei[i], dec_i[i], dec_f[i], traj[i],
        )  # fmt: skip


# ----------------------------------------------------------------------------- policies
@dataclass(frozen=True)
class Policy:
    """A fixed (non-learning) policy for :func:`evaluate`.

    Attributes
    ----------
    name
        Label used in files, tables and figures (``learned``, ``distilled``, ...).
    kind
        ``"greedy"``, ``"rule"``, ``"mixed"`` or ``"random"``.
    q
        Q table (n_states, 9) for ``greedy`` and ``mixed``.
    psi_target
        Target bank-angle index per beta bin (n_beta,) for ``rule`` and ``mixed``.
    alpha_target
        Target attack-angle index of the rule, -1 = hold the current one.
    switch_time
        ``mixed``: the greedy policy decides while the decision starts before this time [s].
    action
        ``constant``: the action taken at every decision (0..8, 4 = keep alpha and psi).
    meta
        Free-form JSON-serialisable description (stored in the evaluation file).
    """

    name: str
    kind: str
    q: NDArray[np.float64] | None = None
    psi_target: NDArray[np.int64] | None = None
    alpha_target: int = -1
    switch_time: float = 0.0
    action: int = 4
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in POLICY_KINDS:
            raise ValueError(
                f"policy {self.name!r}: kind = {self.kind!r}; valid: {', '.join(POLICY_KINDS)}"
            )
        if self.kind in ("greedy", "mixed") and self.q is None:
            raise ValueError(f"policy {self.name!r}: kind {self.kind!r} needs a Q table")
        if self.kind in ("rule", "mixed") and self.psi_target is None:
            raise ValueError(f"policy {self.name!r}: kind {self.kind!r} needs psi_target")
        if not math.isfinite(self.switch_time) or self.switch_time < 0:
            raise ValueError(f"policy {self.name!r}: switch_time = {self.switch_time} s")
        if not 0 <= self.action < N_ACTIONS:
            raise ValueError(
                f"policy {self.name!r}: action = {self.action}: must be in [0, {N_ACTIONS})"
            )

    @classmethod
    def learned(cls, q: NDArray[np.float64], name: str = "learned") -> Policy:
        """The greedy policy of the Q table ``q``."""
        return cls(name, "greedy", q=np.asarray(q, dtype=np.float64))

    @classmethod
    def rule(
        cls,
        psi_target: Sequence[int] | NDArray[np.int64],
        alpha_target: int,
        name: str = "distilled",
        meta: dict[str, Any] | None = None,
    ) -> Policy:
        """A rule table: target bank-angle index per beta bin, attack-angle target (-1 hold)."""
        return cls(
            name,
            "rule",
            psi_target=np.asarray(psi_target, dtype=np.int64),
            alpha_target=int(alpha_target),
            meta=dict(meta or {}),
        )

    @classmethod
    def mixed(
        cls,
        q: NDArray[np.float64],
        rule: Policy,
        switch_time: float = 100.0,
        name: str = "mixed",
    ) -> Policy:
        """Greedy in ``q`` before ``switch_time`` [s], then the rule policy ``rule``."""
        if rule.psi_target is None:
            raise ValueError(f"policy {rule.name!r} is not a rule policy (no psi_target)")
        return cls(
            name,
            "mixed",
            q=np.asarray(q, dtype=np.float64),
            psi_target=rule.psi_target,
            alpha_target=rule.alpha_target,
            switch_time=float(switch_time),
            meta={"rule": rule.name, **rule.meta},
        )

    @classmethod
    def random(cls, name: str = "random") -> Policy:
        """A uniformly random action at every decision."""
        return cls(name, "random")

    @classmethod
    def constant(cls, action: int = 4, name: str = "constant") -> Policy:
        """The action ``action`` (0..8) at every decision (4 = keep alpha and psi)."""
        return cls(name, "constant", action=int(action))

    @classmethod
    def fixed_control(
        cls, config: Config, alpha_deg: float | None = None, psi_deg: float = 0.0,
        name: str = "fixed",
    ) -> Policy:  # fmt: skip
        """Steer to fixed controls (default: the highest attack angle, psi = 0) one step per
        decision, then hold them: a rule whose target does not depend on beta."""
        grid_a = np.asarray(config.aero.alpha_deg)
        grid_p = np.asarray(config.control.psi_deg)
        a_deg = float(grid_a[-1]) if alpha_deg is None else float(alpha_deg)
        ia = int(np.argmin(np.abs(grid_a - a_deg)))
        ip = int(np.argmin(np.abs(grid_p - psi_deg)))
        if abs(grid_a[ia] - a_deg) > 1e-9 or abs(grid_p[ip] - psi_deg) > 1e-9:
            raise ValueError(
                f"fixed control alpha = {a_deg} deg, psi = {psi_deg} deg: not on the grids "
                f"{list(grid_a)} / {list(grid_p)} [deg]"
            )
        n_beta = config.observation.n_beta_bins
        return cls.rule([ip] * n_beta, ia, name=name, meta={"alpha_deg": a_deg, "psi_deg": psi_deg})

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (no Q table)."""
        d: dict[str, Any] = {"name": self.name, "kind": self.kind}
        if self.psi_target is not None:
            d["psi_target_index"] = [int(v) for v in self.psi_target]
            d["alpha_target_index"] = self.alpha_target
        if self.kind == "mixed":
            d["switch_time_s"] = self.switch_time
        if self.kind == "constant":
            d["action"] = self.action
        if self.meta:
            d["meta"] = self.meta
        return d


# ----------------------------------------------------------------------------- driver
def decisions_per_episode(config: Config, duration: float) -> int:
    """Decisions of a full episode of ``duration`` [s]: T/dt_dec + 1 (spec 3.4)."""
    return math.floor(duration / config.control.decision_interval + 1e-9) + 1


def switch_decision(config: Config, switch_time: float) -> int:
    """First decision index of the second policy of a mixed policy: floor(t_s/dt_dec) + 1.

    Decision k starts at k dt_dec, so decisions starting at t <= t_s use the first policy (the
    original code's ``steps_before_switch`` = 100/0.25 + 1 = 401).
    """
    return math.floor(switch_time / config.control.decision_interval + 1e-9) + 1


def flow_period(wind: Any) -> float:
    """Length of the wind's time series [s] (``period`` of gridded winds), 0 if it has none."""
    return float(getattr(wind, "period", 0.0) or 0.0)


def _check_policy(policy: Policy, space: ObservationSpace) -> None:
    if policy.q is not None and policy.q.shape != (space.n_states, N_ACTIONS):
        raise ValueError(
            f"policy {policy.name!r}: Q table shape {policy.q.shape}, expected "
            f"({space.n_states}, {N_ACTIONS})"
        )
    if policy.psi_target is not None:
        pt = policy.psi_target
        if pt.shape != (space.n_beta,):
            raise ValueError(
                f"policy {policy.name!r}: psi_target has {pt.shape[0]} entries, the observation "
                f"has {space.n_beta} beta bins"
            )
        if pt.min() < 0 or pt.max() >= space.n_psi:
            raise ValueError(
                f"policy {policy.name!r}: psi_target indices {pt.tolist()} outside [0, {space.n_psi})"
            )
        if policy.alpha_target >= space.n_alpha:
            raise ValueError(
                f"policy {policy.name!r}: alpha_target = {policy.alpha_target} outside "
                f"[-1, {space.n_alpha})"
            )


@dataclass
class EpisodeRecords:
    """Raw records of :func:`run_episodes` (float64/int arrays, one row per episode).

    ``ef`` (n, :data:`N_EF`) and ``ei`` (n, :data:`N_EI`) per episode (:data:`EPISODE_FLOAT`,
    :data:`EPISODE_INT`); ``dec_i`` (n_rec, n_dec, 4) int8 (:data:`DECISION_INT`, -1 after the
    end) and ``dec_f`` (n_rec, n_dec, :data:`N_DF`) (observed beta [rad], reward [m], NaN after
    the end) per decision; ``traj`` (n_rec, n_samples, :data:`N_TR`) (:data:`TRAJ_FLOAT`, NaN
    after the end), for the first ``n_rec`` episodes.
    """

    ef: NDArray[np.float64]
    ei: NDArray[np.int64]
    dec_i: NDArray[np.int8]
    dec_f: NDArray[np.float64]
    traj: NDArray[np.float64]


def run_episodes(
    config: Config,
    policy: Policy,
    wind: Any,
    ic: NDArray[np.float64],
    env_rng: NDArray[np.uint64],
    pol_rng: NDArray[np.uint64],
    duration: float,
    *,
    every: int = 2,
    fine: int = 0,
    n_recorded: int | None = None,
    chunk: int = 8,
    progress: Callable[[int, int], None] | None = None,
) -> EpisodeRecords:
    """Roll out ``policy`` for one episode per row of ``env_rng`` with :func:`play_batch`.

    Parameters
    ----------
    config, policy, wind
        Physics and grids, the policy (checked against the observation space), the wind source.
    ic
        Initial-condition vector (:func:`kitetow.rl.episode.initial_params`).
    env_rng, pol_rng
        One xoshiro state per episode for the environment and for the policy (may be the same
        array: random actions then come from the environment's stream). The kernels advance
        them in place.
    duration
        Episode length [s].
    every
        Trajectory sample every ``every`` decisions (with ``fine = 0``).
    fine
        Trajectory samples per decision interval (0 = per ``every`` decisions instead).
    n_recorded
        Record decisions and trajectories of the first ``n_recorded`` episodes only (default:
        all); the others still get their per-episode results.
    chunk, progress
        Episodes per compiled call and ``callable(done, total)`` after each.
    """
    space = ObservationSpace.from_config(config)
    _check_policy(policy, space)
    phys = pack(config, duration=duration)
    n_ep = int(env_rng.shape[0])
    n_rec_ep = n_ep if n_recorded is None else min(max(int(n_recorded), 0), n_ep)
    n_dec = decisions_per_episode(config, duration)
    n_sub = int(phys.p[P_N_SUB])
    fine = min(max(int(fine), 0), n_sub)
    n_samples = n_dec * fine + 2 if fine > 0 else (n_dec - 1) // every + 3
    ef = np.full((n_ep, N_EF), np.nan)
    ei = np.zeros((n_ep, N_EI), dtype=np.int64)
    dec_i = np.full((n_rec_ep, n_dec, 4), -1, dtype=np.int8)
    dec_f = np.full((n_rec_ep, n_dec, N_DF), np.nan)
    traj = np.full((n_rec_ep, n_samples, N_TR), np.nan)
    q = policy.q if policy.q is not None else np.zeros((1, N_ACTIONS))
    q = np.ascontiguousarray(q, dtype=np.float64)
    pt = policy.psi_target if policy.psi_target is not None else np.zeros(1, dtype=np.int64)
    pt = np.ascontiguousarray(pt, dtype=np.int64)
    pol = np.array(
        [POLICY_KINDS[policy.kind], policy.alpha_target,
         switch_decision(config, policy.switch_time), policy.action],
        dtype=np.int64,
    )  # fmt: skip
    tabs = tuple(
        np.ascontiguousarray(a, dtype=np.float64)
        for a in (phys.p, phys.cl, phys.cd, phys.alpha, phys.psi, space.beta_edges,
                  reward_params(config), ic)
    )  # fmt: skip
    step = get_integrator(config.integrator.scheme)
    none_i = np.zeros((n_ep, 0, 4), dtype=np.int8)
    none_f = np.zeros((n_ep, 0, N_DF))
    none_t = np.zeros((n_ep, 0, N_TR))
    chunk = max(1, int(chunk))
    bounds = [(lo, min(hi, n_rec_ep)) for lo, hi in _chunks(0, n_rec_ep, chunk)]
    bounds += _chunks(n_rec_ep, n_ep, chunk)
    for lo, hi in bounds:
        rec = lo < n_rec_ep
        play_batch(
            pol, q, pt, tabs, step, wind.kernel, wind.data, env_rng[lo:hi], pol_rng[lo:hi],
            int(every), fine, ef[lo:hi], ei[lo:hi],
            dec_i[lo:hi] if rec else none_i[lo:hi], dec_f[lo:hi] if rec else none_f[lo:hi],
            traj[lo:hi] if rec else none_t[lo:hi],
        )  # fmt: skip
        if progress is not None:
            progress(hi, n_ep)
    return EpisodeRecords(ef, ei, dec_i, dec_f, traj)


def _chunks(lo: int, hi: int, size: int) -> list[tuple[int, int]]:
    return [(a, min(hi, a + size)) for a in range(lo, hi, size)]


def episode_streams(
    config: Config, n_ep: int, seed: int, protocol: str, wind: Any
) -> tuple[NDArray[np.float64], NDArray[np.uint64], NDArray[np.uint64], float]:
    """Initial-condition vector, environment and policy streams of ``n_ep`` test episodes,
    and the flow-time offset range [s]: the definition of the test episodes, shared by every
    evaluation (also by the deep-RL one, :mod:`kitetow.deeprl.evaluate`)."""
    if protocol not in ("random", "paper"):
        raise ValueError(f"protocol = {protocol!r}; valid: random, paper")
    offset = flow_period(wind) if protocol == "random" else 0.0
    ic = initial_params(config, offset, "random", "random")
    env_ss, pol_ss = np.random.SeedSequence([seed, EVAL_STREAM_KEY]).spawn(2)
    return ic, seed_states(env_ss, n_ep), seed_states(pol_ss, n_ep), offset


def eval_defaults(
    config: Config, duration: float | None, seed: int | None, wind: Any
) -> tuple[float, int, Any]:
    """Episode length [s], seed and wind source of an evaluation, with their defaults."""
    from kitetow.rl.trainer import prefer_passive_wait

    t_ep = config.evaluate.duration if duration is None else float(duration)
    if not (math.isfinite(t_ep) and t_ep > 0):
        raise ValueError(f"duration = {t_ep}: must be a positive number of seconds")
    prefer_passive_wait()
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    return t_ep, config.seed + 1 if seed is None else int(seed), wind


def evaluate(
    config: Config,
    policy: Policy,
    *,
    n_episodes: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    protocol: Protocol = "random",
    wind: Any = None,
    every: int = 2,
    chunk: int = 8,
    progress: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """Roll out ``policy`` on test episodes and record everything the analysis needs.

    Parameters
    ----------
    config
        Physics, wind, grids, reward and initial-condition ranges (the run's configuration).
    policy
        The policy (:class:`Policy`).
    n_episodes
        Number of test episodes [-]; default ``config.evaluate.episodes`` (166).
    duration
        Episode length [s]; default ``config.evaluate.duration`` (600 s).
    seed
        Seed of the test episodes; default ``config.seed + 1``. The same seed gives the same
        initial conditions for every policy.
    protocol
        ``"random"``: each episode starts at a random flow time in the wind's period (if any);
        ``"paper"``: every episode starts at flow time 0 (spec 4.1).
    wind
        The wind source; default :func:`kitetow.wind.make_wind` of ``config.wind``.
    every
        Trajectory sampling interval in decisions [-] (2 = every 0.5 s).
    chunk
        Episodes per compiled call (progress granularity; results do not depend on it).
    progress
        ``callable(done, total)`` called after each chunk (e.g. a rich progress bar).

    Returns
    -------
    xarray.Dataset
        Dimensions ``episode``, ``decision`` (T/dt_dec + 1) and ``sample``; per-episode variables
        :data:`EPISODE_FLOAT` / :data:`EPISODE_INT`, per-decision :data:`DECISION_INT` and
        ``dec_beta`` [rad], trajectory :data:`TRAJ_FLOAT`; coordinates ``alpha_grid``,
        ``psi_grid`` [rad] and ``beta_edges`` [rad]; the settings as attributes.
    """
    n_ep = config.evaluate.episodes if n_episodes is None else int(n_episodes)
    if n_ep < 1:
        raise ValueError(f"n_episodes = {n_ep}: must be >= 1")
    if every < 1:
        raise ValueError(f"every = {every}: must be >= 1 decision")
    t_ep, seed, wind = eval_defaults(config, duration, seed, wind)
    ic, env_rng, pol_rng, offset = episode_streams(config, n_ep, seed, protocol, wind)
    recs = run_episodes(
        config, policy, wind, ic, env_rng, pol_rng, t_ep, every=every, chunk=chunk,
        progress=progress,
    )  # fmt: skip
    return records_dataset(
        config, policy, wind, recs, seed=seed, protocol=protocol, duration=t_ep,
        every=every, offset_range=offset,
    )  # fmt: skip


#: Default sampling interval of :func:`flight_episode` [s of physics].
FLIGHT_SAMPLE_INTERVAL = 0.025


def flight_episode(
    config: Config,
    policy: Policy,
    episode: int = 0,
    *,
    duration: float | None = None,
    seed: int | None = None,
    protocol: Protocol = "random",
    wind: Any = None,
    sample_interval: float = FLIGHT_SAMPLE_INTERVAL,
) -> xr.Dataset:
    """Test episode ``episode`` of :func:`evaluate` (same arguments), flown again by the same
    kernel with the trajectory sampled every ``sample_interval`` seconds of physics.

    The flight (initial conditions, wind, every decision) is the evaluation's; only the
    recording differs: ``round(dt_dec / sample_interval)`` samples per decision interval
    (between 1 and the physics steps per decision), via :func:`sampled_decision`. For
    figures and animations of the helix, which the evaluation's 0.5 s samples render
    coarsely.

    Returns
    -------
    xarray.Dataset
        The dataset of :func:`evaluate` for the one episode (dimension ``episode`` of length 1,
        coordinate = ``episode``), with the fine ``sample`` dimension; attribute
        ``sample_interval_s`` is the effective interval.
    """
    episode = int(episode)
    if episode < 0:
        raise ValueError(f"episode = {episode}: must be >= 0")
    if not (math.isfinite(sample_interval) and sample_interval > 0):
        raise ValueError(f"sample_interval = {sample_interval}: must be a positive time [s]")
    t_ep, seed, wind = eval_defaults(config, duration, seed, wind)
    ic, env_rng, pol_rng, offset = episode_streams(config, episode + 1, seed, protocol, wind)
    dt_dec = config.control.decision_interval
    n_sub = int(pack(config, duration=t_ep).p[P_N_SUB])
    fine = min(max(1, round(dt_dec / sample_interval)), n_sub)
    recs = run_episodes(
        config, policy, wind, ic, env_rng[episode:], pol_rng[episode:], t_ep, fine=fine
    )
    return records_dataset(
        config, policy, wind, recs, seed=seed, protocol=protocol, duration=t_ep, every=0,
        offset_range=offset, first_episode=episode,
        sample_interval=dt_dec / fine,
    )  # fmt: skip


class PolicyInfo(TypingProtocol):
    """What an evaluation dataset records of its policy (:class:`Policy` has it)."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    def describe(self) -> dict[str, Any]: ...


def records_dataset(
    config: Config,
    policy: PolicyInfo,
    wind: Any,
    recs: EpisodeRecords,
    *,
    seed: int,
    protocol: str,
    duration: float,
    every: int,
    offset_range: float,
    first_episode: int = 0,
    sample_interval: float | None = None,
) -> xr.Dataset:
    """The evaluation dataset of :func:`evaluate` from the raw records of the episodes."""
    from kitetow.rl.trainer import config_hash

    space = ObservationSpace.from_config(config)
    phys = pack(config, duration=duration)
    ef, ei, dec_i, traj = recs.ef, recs.ei, recs.dec_i, recs.traj
    dec_beta = recs.dec_f[:, :, DF_BETA].astype(np.float32)
    dt_dec = config.control.decision_interval
    data: dict[str, Any] = {}
    for j, (name, unit, doc) in enumerate(EPISODE_FLOAT):
        data[name] = ("episode", ef[:, j], {"units": unit, "long_name": doc})
    for j, (name, unit, doc) in enumerate(EPISODE_INT):
        data[name] = ("episode", ei[:, j].astype(np.int32), {"units": unit, "long_name": doc})
    for j, (name, doc) in enumerate(DECISION_INT):
        data[name] = (
            ("episode", "decision"),
            dec_i[:, :, j],
            {"units": "1", "long_name": doc, "fill": -1},
        )
    data["dec_beta"] = (
        ("episode", "decision"),
        dec_beta,
        {"units": "rad", "long_name": "relative-wind angle observed at decision k"},
    )
    for j, (name, unit, doc) in enumerate(TRAJ_FLOAT):
        data[name] = (
            ("episode", "sample"),
            traj[:, :, j].astype(np.float32),
            {"units": unit, "long_name": doc},
        )
    n_ep = ef.shape[0]
    coords = {
        "episode": ("episode", np.arange(first_episode, first_episode + n_ep, dtype=np.int32)),
        "decision": (
            "decision",
            np.arange(dec_i.shape[1], dtype=np.int32),
            {"long_name": f"decision index; decision k starts at k x {dt_dec} s"},
        ),
        "alpha_grid": ("alpha_grid", phys.alpha, {"units": "rad"}),
        "psi_grid": ("psi_grid", phys.psi, {"units": "rad"}),
        "beta_edge": ("beta_edge", space.beta_edges, {"units": "rad"}),
    }
    attrs = {
        "title": f"kitetow evaluation: policy {policy.name}",
        "policy": policy.name,
        "policy_kind": policy.kind,
        "policy_json": json.dumps(policy.describe()),
        "seed": int(seed),
        "protocol": protocol,
        "duration_s": float(duration),
        "decision_interval_s": float(dt_dec),
        "sample_every_decisions": int(every),
        "sample_interval_s": float(every * dt_dec if sample_interval is None else sample_interval),
        "flow_time_offset_range_s": float(offset_range),
        "wind_json": json.dumps(wind.describe(), default=str),
        "config_sha256": config_hash(config),
        "kitetow_version": __version__,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def save_evaluation(ds: xr.Dataset, path: str | Path) -> Path:
    """Write an evaluation dataset to netCDF (h5netcdf, compressed), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars}
    ds.to_netcdf(tmp, engine="h5netcdf", encoding=enc)
    tmp.replace(path)
    return path


def load_evaluation(path: str | Path) -> xr.Dataset:
    """Read an evaluation file written by :func:`save_evaluation` (loaded into memory)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such evaluation file")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        out = ds.load()
    if "distance" not in out or "dec_i_psi" not in out:
        raise ValueError(f"{path}: not a kitetow evaluation file (no 'distance'/'dec_i_psi')")
    return out


def summary(ds: xr.Dataset) -> dict[str, Any]:
    """Distance statistics of an evaluation (median, mean, quartiles [m]), crashes, power."""
    d = np.asarray(ds["distance"].values, dtype=np.float64)
    crashed = np.asarray(ds["crashed"].values)
    q1, med, q3 = (float(v) for v in np.percentile(d, [25, 50, 75]))
    dur = float(ds.attrs.get("duration_s", np.nan))
    return {
        "policy": str(ds.attrs.get("policy", "")),
        "episodes": int(d.size),
        "duration_s": dur,
        "distance_mean_m": float(d.mean()),
        "distance_median_m": med,
        "distance_q1_m": q1,
        "distance_q3_m": q3,
        "distance_min_m": float(d.min()),
        "distance_max_m": float(d.max()),
        "mean_speed_m_s": float(d.mean() / dur) if dur > 0 else math.nan,
        "path_length_mean_m": float(np.mean(ds["path_length"].values)),
        "crashes": int(crashed.sum()),
        "crash_fraction": float(crashed.mean()),
        "mean_power_W": float(np.mean(ds["mean_power"].values)),
        "mean_height_m": float(np.mean(ds["mean_height"].values)),
    }
