"""Training: whole episodes of tabular SARSA in compiled code, driven from Python in chunks.

:class:`Trainer` owns everything that is fixed for a run (packed physics, integrator, wind,
observation grid, reward and learner parameters); :class:`TrainerState` holds everything that
changes (Q table, visits, global decision counter, episode counter, every environment's physics
state and random stream, the pending SARSA update, traces and return accumulators). A chunk
(:meth:`Trainer.run_chunk`) runs whole *rounds* until a number of episodes or decisions is
reached, so the state between chunks is always at a round boundary and the results do not depend
on where chunks start or end, nor on saving and loading the state in between.

**Batch mode** (``train.n_envs = K``). A round advances every environment by one decision:

1. for k = 0 .. K-1 **in order**: choose the action of environment k (epsilon-greedy on the
   shared Q table, ``eps`` of the global counter t, which is then incremented) and apply its
   delayed SARSA update (:func:`kitetow.rl.sarsa.act_and_learn`);
2. the physics of the K decisions, in parallel over the cores (numba ``prange``; each
   environment touches only its own state and its own random stream). When the SIMD kernel
   takes the wind and the integrator (:func:`~kitetow.physics.batch.batch_mode`: every
   wind with semi-implicit Euler, arithmetic winds with any scheme) and K >= 16
   (:data:`BATCH_MIN_ENVS`) the environments go in
   fixed chunks of ``BATCH_LANES`` = 16 through
   :func:`~kitetow.physics.batch.run_decision_batch` (same equations, several environments
   per instruction; results equal the scalar kernel's to rounding), otherwise one at a time;
3. for k = 0 .. K-1 in order: reward, observation, and at the end of an episode the terminal
   update, the metrics row and the reset of environment k.

Every write to shared data happens in steps 1 and 3, sequentially in environment order, so for a
given seed the results are bit-identical whatever the number of threads. With K = 1 this is the
paper's algorithm (spec 3.5). The budget N = ``train.budget_decisions`` counts decisions over all
environments; when it is reached no environment takes another decision, and the episodes in
progress are not logged.

**Random streams.** ``np.random.SeedSequence(seed)`` spawns three children: the Q-table noise
(numpy Generator), the agent's xoshiro stream (action selection, shared, used in env order) and
one xoshiro stream per environment (initial conditions, flow-time offset and any wind noise).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee, njit_parallel
from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.batch import BATCH_LANES, run_decision_batch
from kitetow.physics.decision import N_ACTIONS, run_decision
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    O_BETA,
    RUNNING,
    S_IALPHA,
    S_IPSI,
    S_N_FALLBACK,
    S_T,
    S_VX,
    S_VY,
)
from kitetow.rl.bundles import Bundles, build
from kitetow.rl.episode import (
    MF_CRASH_TIME,
    MF_DISTANCE,
    MF_DURATION,
    MF_EPS,
    MF_ETA,
    MF_RETURN,
    MF_X,
    MF_X0,
    MF_Y,
    MF_Y0,
    MI_CRASHED,
    MI_DECISIONS,
    MI_ENV,
    MI_EPISODE,
    MI_FALLBACK,
    MI_LENGTH,
    MI_NONFINITE,
    N_MF,
    N_MI,
    empty_metrics,
    metrics_dict,
    reset_env,
    reset_env_py,
)
from kitetow.rl.rewards import crash_penalty, decision_reward
from kitetow.rl.sarsa import act_and_learn, init_q, learn_terminal, load_q, trace_capacity
from kitetow.rl.schedules import SP_CUTOFF, SP_GAMMA, SP_LAMBDA, eps_kernel
from kitetow.rl.spaces import observe_beta, observe_state
from kitetow.rl.trainer_state import (
    BOOKKEEPING_KEYS,
    C_DECISIONS,
    C_EPISODES,
    N_COUNTERS,
    STATE_FORMAT_VERSION,
    EnvBundle,
    LearnerBundle,
    TrainerState,
    atomic_savez,
    config_hash,
)

#: Environments from which the physics goes through the SIMD batch kernel. A chunk of
#: ``BATCH_LANES`` lanes costs the same however many of them run, about 16 x 31 ns per step
#: against 70 ns per environment in the scalar kernel (constant wind, one core), and the
#: scalar rounds use every thread while a single chunk uses one: below one full chunk the
#: scalar kernel is as fast or faster.
BATCH_MIN_ENVS = BATCH_LANES


# ----------------------------------------------------------------------------- the kernel
@njit_callee
def _physics_round_serial(
    env_s: np.ndarray,
    phys: Any,
    acts: np.ndarray,
    active: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
) -> None:
    """:func:`_physics_round` in the calling thread (one environment: no thread start-up)."""
    p, cl, cd, psi = phys.p, phys.cl, phys.cd, phys.psi
    for k in range(env_s.shape[0]):
        if active[k]:
            status[k] = run_decision(
                env_s[k], p, cl, cd, psi, acts[k], step, wind, wdata, env_rng[k], outs[k]
            )


@njit_parallel
def _physics_round(
    env_s: np.ndarray,
    phys: Any,
    acts: np.ndarray,
    active: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
) -> None:
    """One decision of every active environment, in parallel (each touches only its own row)."""
    p, cl, cd, psi = phys.p, phys.cl, phys.cd, phys.psi
    for k in prange(env_s.shape[0]):
        if active[k]:
            status[k] = run_decision(
                env_s[k], p, cl, cd, psi, acts[k], step, wind, wdata, env_rng[k], outs[k]
            )


@njit_parallel
def _physics_round_batch(
    env_s: np.ndarray,
    phys: Any,
    acts: np.ndarray,
    active: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    env_rng: np.ndarray,
    prefetch: Any,
    lane_step: Any,
    outs: np.ndarray,
    status: np.ndarray,
) -> None:
    """:func:`_physics_round` through the SIMD batch kernel: chunks of ``BATCH_LANES``
    environments (fixed by K, not by the thread count), in parallel over the chunks, with the
    wind hooks ``prefetch``, ``lane_step`` of :func:`~kitetow.physics.batch.batch_mode`
    (the scalar rounds ignore them)."""
    p, cl, cd, psi = phys.p, phys.cl, phys.cd, phys.psi
    n_env = env_s.shape[0]
    n_chunks = (n_env + BATCH_LANES - 1) // BATCH_LANES
    for c in prange(n_chunks):
        lo = c * BATCH_LANES
        hi = min(n_env, lo + BATCH_LANES)
        rows = np.empty(hi - lo, dtype=np.int64)
        n = 0
        for k in range(lo, hi):
            if active[k]:
                rows[n] = k
                n += 1
        if n > 0:
            run_decision_batch(
                env_s, rows[:n], p, cl, cd, psi, acts, step, wind, wdata, env_rng, prefetch,
                lane_step, outs, status,
            )  # fmt: skip


@njit
def _train_chunk(
    phys: Any,
    task: Any,
    budget: int,
    step: Any,
    wind: Any,
    wdata: Any,
    physics_round: Any,
    prefetch: Any,
    lane_step: Any,
    learner: Any,
    envs: Any,
    max_episodes: int,
    max_decisions: int,
    mf: np.ndarray,
    mi: np.ndarray,
) -> int:
    """Run rounds until ``max_episodes`` episodes ended or ``max_decisions`` decisions were taken
    in this call (checked between rounds) or the budget is spent; returns the metric rows written.

    ``phys``: :class:`~kitetow.physics.params.PhysicsBundle`; ``task``:
    :class:`~kitetow.rl.bundles.TaskBundle`; ``learner``: :class:`LearnerBundle` and ``envs``:
    :class:`EnvBundle` (the state, advanced in place). ``mf``/``mi`` need
    ``max_episodes + K - 1`` rows.
    """
    p, cl, psi = phys.p, phys.cl, phys.psi
    edges, rp, sp, ic = task.edges, task.rp, task.sp, task.ic
    q, visits, counters, agent_rng = learner
    (
        env_s, env_rng, cur_obs, has_prev, prev_obs, prev_act, prev_rew, ep_ret, ep_len, ep_x0,
        ep_y0, tr_sa, tr_val, tr_pos, tr_n,
    ) = envs  # fmt: skip
    n_env = env_s.shape[0]
    n_alpha = cl.shape[0]
    n_psi = psi.shape[0]
    acts = np.zeros(n_env, dtype=np.int64)
    active = np.zeros(n_env, dtype=np.bool_)
    status = np.zeros(n_env, dtype=np.int64)
    outs = np.zeros((n_env, N_OUT))
    eps_last = np.zeros(n_env)
    d_start = counters[C_DECISIONS]
    n_rows = 0
    while (
        n_rows < max_episodes
        and counters[C_DECISIONS] - d_start < max_decisions
        and counters[C_DECISIONS] < budget
    ):
        # 1. action selection and delayed updates, sequentially in environment order
        for k in range(n_env):
            t = counters[C_DECISIONS]
            if t >= budget:
                active[k] = False
                continue
            a, eps, _eta = act_and_learn(
                q, visits, sp, agent_rng, t, cur_obs[k], has_prev[k], prev_obs[k], prev_act[k],
                prev_rew[k], tr_sa[k], tr_val[k], tr_pos[k], tr_n[k : k + 1],
            )  # fmt: skip
            acts[k] = a
            eps_last[k] = eps
            active[k] = True
            counters[C_DECISIONS] = t + 1
        # 2. physics, in parallel over environments
        physics_round(
            env_s, phys, acts, active, step, wind, wdata, env_rng, prefetch, lane_step, outs,
            status,
        )  # fmt: skip
        # 3. rewards, terminal updates, metrics and resets, sequentially in environment order
        for k in range(n_env):
            if not active[k]:
                continue
            r = decision_reward(outs[k], rp)
            ep_ret[k] += r
            ep_len[k] += 1
            st = status[k]
            if st == RUNNING:
                prev_obs[k] = cur_obs[k]
                prev_act[k] = acts[k]
                prev_rew[k] = r
                has_prev[k] = True
                cur_obs[k] = observe_beta(env_s[k], outs[k, O_BETA], edges, n_psi)
                continue
            s = env_s[k]
            t_end = s[S_T]
            failed = st in (CRASHED, NONFINITE)
            r_term = crash_penalty(t_end, rp) if failed else 0.0
            eta = learn_terminal(
                q, visits, sp, cur_obs[k], acts[k], r, r_term, tr_sa[k], tr_val[k], tr_pos[k],
                tr_n[k : k + 1],
            )  # fmt: skip
            ep_ret[k] += r_term
            row = n_rows
            mf[row, MF_RETURN] = ep_ret[k]
            mf[row, MF_DISTANCE] = s[S_VX] - ep_x0[k]
            mf[row, MF_X] = s[S_VX]
            mf[row, MF_Y] = s[S_VY]
            mf[row, MF_X0] = ep_x0[k]
            mf[row, MF_Y0] = ep_y0[k]
            mf[row, MF_DURATION] = t_end
            mf[row, MF_CRASH_TIME] = t_end if st == CRASHED else np.nan
            mf[row, MF_EPS] = eps_last[k]
            mf[row, MF_ETA] = eta
            mi[row, MI_LENGTH] = ep_len[k]
            mi[row, MI_CRASHED] = 1 if st == CRASHED else 0
            mi[row, MI_NONFINITE] = 1 if st == NONFINITE else 0
            mi[row, MI_FALLBACK] = int(s[S_N_FALLBACK])
            mi[row, MI_ENV] = k
            mi[row, MI_EPISODE] = counters[C_EPISODES]
            mi[row, MI_DECISIONS] = counters[C_DECISIONS]
            n_rows += 1
            counters[C_EPISODES] += 1
            x0, y0 = reset_env(s, p, ic, env_rng[k], n_alpha, n_psi)
            ep_x0[k] = x0
            ep_y0[k] = y0
            ep_ret[k] = 0.0
            ep_len[k] = 0
            has_prev[k] = False
            cur_obs[k] = observe_state(s, edges, n_psi)
    return n_rows


# ----------------------------------------------------------------------------- driver
class Trainer:
    """Tabular SARSA on the kite-towed vehicle, run in compiled chunks.

    Parameters
    ----------
    config
        The validated configuration (episode length, grids, reward, learner, budget, K).
    wind
        The wind source (:func:`kitetow.wind.make_wind` of ``config.wind`` if omitted).
    bundles
        The kernels' bundles of ``config`` and ``wind`` (:func:`kitetow.rl.bundles.build`),
        if already built.

    Examples
    --------
    >>> trainer = Trainer(config)                               # doctest: +SKIP
    >>> state = trainer.init_state(config.seed)                 # doctest: +SKIP
    >>> while not state.done:                                   # doctest: +SKIP
    ...     metrics = trainer.run_chunk(state, max_episodes=200)
    """

    def __init__(self, config: Config, wind: Any = None, bundles: Bundles | None = None) -> None:
        if bundles is None:
            bundles = build(config, wind)
        elif bundles.config is not config or (wind is not None and bundles.wind is not wind):
            raise ValueError("bundles were built from another configuration or wind")
        self.config = config
        self.bundles = bundles
        self.wind = bundles.wind
        self.phys = bundles.phys
        self.step = bundles.step
        # K >= 16 with a wind and an integrator the SIMD kernel takes: through the batch kernel
        self.batch_physics = int(config.train.n_envs) >= BATCH_MIN_ENVS and bundles.batch_capable
        #: The wind as the physics rounds receive it (a staged form in the batch kernel).
        self.wind_args = bundles.wind_args(self.batch_physics)
        self.wind_hooks: tuple[Any, Any] = (self.wind_args.prefetch, self.wind_args.lane_step)
        self.wind_kernel: Any = self.wind_args.kernel
        if self.batch_physics:
            self.physics_round = _physics_round_batch
        elif int(config.train.n_envs) == 1:
            self.physics_round = _physics_round_serial
        else:
            self.physics_round = _physics_round
        self.space = bundles.space
        self.task = bundles.task
        self.rp = bundles.task.rp
        self.sp = bundles.task.sp
        self.ic = bundles.task.ic
        self.budget = int(config.train.budget_decisions)
        self.n_envs = int(config.train.n_envs)
        self.n_actions = N_ACTIONS
        self.config_sha256 = config_hash(config)

    @property
    def n_states(self) -> int:
        """Number of observation states [-]."""
        return self.space.n_states

    def init_state(self, seed: int | None = None) -> TrainerState:
        """A fresh state: Q0 (1 + noise xi) (or the table of ``sarsa.q_init_path``), zero visits,
        every environment at the start of an episode. ``seed`` defaults to ``config.seed``."""
        seed = self.config.seed if seed is None else int(seed)
        q_ss, agent_ss, env_ss = np.random.SeedSequence(seed).spawn(3)
        n_s, n_a, k_env = self.n_states, self.n_actions, self.n_envs
        sc = self.config.sarsa
        if sc.q_init_path is not None:
            q = load_q(sc.q_init_path, n_s, n_a)
        else:
            q = init_q(n_s, n_a, sc.q0, sc.q0_noise, q_ss)
        cap = trace_capacity(self.sp[SP_GAMMA], self.sp[SP_LAMBDA], self.sp[SP_CUTOFF], n_s * n_a)
        st = TrainerState(
            q=np.ascontiguousarray(q, dtype=np.float64),
            visits=np.zeros((n_s, n_a), dtype=np.int64),
            counters=np.zeros(N_COUNTERS, dtype=np.int64),
            budget=np.array([self.budget], dtype=np.int64),
            agent_rng=seed_states(agent_ss, 1)[0].copy(),
            env_state=np.zeros((k_env, N_STATE)),
            env_rng=seed_states(env_ss, k_env),
            cur_obs=np.zeros(k_env, dtype=np.int64),
            has_prev=np.zeros(k_env, dtype=np.bool_),
            prev_obs=np.zeros(k_env, dtype=np.int64),
            prev_act=np.zeros(k_env, dtype=np.int64),
            prev_rew=np.zeros(k_env),
            ep_return=np.zeros(k_env),
            ep_length=np.zeros(k_env, dtype=np.int64),
            ep_x0=np.zeros(k_env),
            ep_y0=np.zeros(k_env),
            tr_sa=np.zeros((k_env, cap), dtype=np.int64),
            tr_val=np.zeros((k_env, cap)),
            tr_pos=np.full((k_env, n_s * n_a), -1, dtype=np.int64),
            tr_n=np.zeros(k_env, dtype=np.int64),
            seed=np.array([seed], dtype=np.int64),
            config_sha256=self.config_sha256,
        )
        p = self.phys
        for k in range(k_env):
            x0, y0 = reset_env_py(st.env_state[k], p.p, self.ic, st.env_rng[k], p.n_alpha, p.n_psi)
            st.ep_x0[k], st.ep_y0[k] = x0, y0
            st.cur_obs[k] = self.space.observe(
                int(st.env_state[k, S_IALPHA]), int(st.env_state[k, S_IPSI]), 0.0
            )
        return st

    def check_state(self, state: TrainerState) -> None:
        """``ValueError`` when ``state`` does not belong to this trainer's configuration."""
        if state.config_sha256 != self.config_sha256:
            raise ValueError(
                "trainer state was made with another configuration "
                f"(config sha256 {state.config_sha256[:12]} != {self.config_sha256[:12]})"
            )
        if state.q.shape != (self.n_states, self.n_actions) or state.n_envs != self.n_envs:
            raise ValueError(
                f"trainer state shape q{state.q.shape}, K={state.n_envs} does not match "
                f"({self.n_states}, {self.n_actions}), K={self.n_envs}"
            )

    def run_chunk(
        self, state: TrainerState, max_episodes: int, max_decisions: int | None = None
    ) -> dict[str, NDArray[Any]]:
        """Advance ``state`` in place by whole rounds until ``max_episodes`` episodes have ended
        (up to K - 1 more in batch mode), ``max_decisions`` decisions were taken, or the budget
        is spent. Returns the per-episode metrics of the episodes that ended (columns of
        :data:`kitetow.rl.episode.FLOAT_COLUMNS` and ``INT_COLUMNS``)."""
        if max_episodes < 1:
            raise ValueError(f"max_episodes = {max_episodes}: must be >= 1")
        max_dec = np.iinfo(np.int64).max if max_decisions is None else int(max_decisions)
        if max_dec < 1:
            raise ValueError(f"max_decisions = {max_decisions}: must be >= 1")
        # an episode has at least one decision: no more rows than decisions can be needed
        remaining = max(int(state.budget[0]) - state.decisions, 0)
        rows = min(int(max_episodes), remaining, max_dec) + state.n_envs
        mf = np.zeros((rows, N_MF))
        mi = np.zeros((rows, N_MI), dtype=np.int64)
        w = self.wind_args
        n = _train_chunk(
            self.phys, self.task, int(state.budget[0]), self.step, w.kernel, w.data,
            self.physics_round, w.prefetch, w.lane_step, state.learner(), state.envs(),
            int(max_episodes), max_dec, mf, mi,
        )  # fmt: skip
        return metrics_dict(mf, mi, int(n))

    def eps_now(self, state: TrainerState) -> float:
        """Exploration probability at the state's global decision counter [-]."""
        return float(eps_kernel(float(state.decisions), self.sp))

    def train(
        self, state: TrainerState | None = None, chunk_episodes: int | None = None
    ) -> tuple[TrainerState, dict[str, NDArray[Any]]]:
        """Run to the end of the budget in memory; returns the final state and all metrics."""
        state = self.init_state() if state is None else state
        chunk = self.config.train.chunk_episodes if chunk_episodes is None else chunk_episodes
        parts: list[dict[str, NDArray[Any]]] = []
        while not state.done:
            parts.append(self.run_chunk(state, chunk))
        return state, concat_metrics(parts)


def concat_metrics(parts: list[dict[str, NDArray[Any]]]) -> dict[str, NDArray[Any]]:
    """Concatenate per-chunk metric dicts column by column."""
    if not parts:
        return empty_metrics()
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


__all__ = [
    "BATCH_MIN_ENVS",
    "BOOKKEEPING_KEYS",
    "C_DECISIONS",
    "C_EPISODES",
    "N_COUNTERS",
    "STATE_FORMAT_VERSION",
    "EnvBundle",
    "LearnerBundle",
    "Trainer",
    "TrainerState",
    "atomic_savez",
    "concat_metrics",
    "config_hash",
]
