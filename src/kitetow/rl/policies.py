"""Small compiled evaluation helper: roll out a fixed policy for whole episodes, no learning.

Three policies (:data:`POLICIES`):

* ``greedy``: argmax of a Q table in the current observation, ties to the lowest index
  (spec 4.1: epsilon = 0);
* ``random``: a uniform action at every decision;
* ``fixed``: the same action at every decision (4 = keep alpha and psi).

Episodes run in parallel over the cores (numba ``prange``); episode ``i`` uses its own random
stream (spawned from the seed), so results do not depend on the thread count. The initial
conditions follow :mod:`kitetow.rl.episode`; by default alpha0 and psi0 are uniformly random, as
in the paper's evaluation (spec 4.1). This is the minimal helper for the final greedy performance
of a training run; the full evaluator (mixed policies, 100 000 s protocol) lives elsewhere.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import prange
from numpy.typing import NDArray

from kitetow._jit import njit_parallel
from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS, run_decision
from kitetow.physics.integrators import get_integrator
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    O_BETA,
    O_KZ,
    RUNNING,
    S_IALPHA,
    S_IPSI,
    S_N_FALLBACK,
    S_T,
    S_VX,
    S_VY,
)
from kitetow.physics.params import pack
from kitetow.rl.episode import initial_params, random_index, reset_env
from kitetow.rl.rewards import crash_penalty, decision_reward, reward_params
from kitetow.rl.sarsa import greedy
from kitetow.rl.spaces import ObservationSpace, observe_beta, observe_state
from kitetow.rl.trainer import prefer_passive_wait

POLICY_GREEDY = 0
POLICY_RANDOM = 1
POLICY_FIXED = 2
#: Registered policies: name -> code.
POLICIES: dict[str, int] = {"greedy": POLICY_GREEDY, "random": POLICY_RANDOM, "fixed": POLICY_FIXED}

#: Columns of the trajectory of the first episode (``record=True``), SI units.
TRAJ_COLUMNS: tuple[str, ...] = (
    "time", "vehicle_x", "vehicle_y", "kite_z", "i_alpha", "i_psi", "beta", "action", "reward",
)  # fmt: skip


@njit_parallel
def _rollouts(
    policy: int,
    q: np.ndarray,
    fixed_action: int,
    p: np.ndarray,
    cl: np.ndarray,
    cd: np.ndarray,
    psi: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    edges: np.ndarray,
    rp: np.ndarray,
    ic: np.ndarray,
    rngs: np.ndarray,
    env_s: np.ndarray,
    res_f: np.ndarray,
    res_i: np.ndarray,
    traj: np.ndarray,
) -> int:
    """Roll out one episode per row of ``rngs``; fills ``res_f`` (return, distance, x, y,
    duration, mean kite height) and ``res_i`` (length, crashed, nonfinite, fallbacks); the first
    episode's decisions go to ``traj`` (as many rows as it has). Returns the rows of ``traj``."""
    n_ep = rngs.shape[0]
    n_alpha = cl.shape[0]
    n_psi = psi.shape[0]
    n_traj = np.zeros(n_ep, dtype=np.int64)
    for i in prange(n_ep):
        s = env_s[i]
        rng = rngs[i]
        out = np.zeros(N_OUT)
        x0, _y0 = reset_env(s, p, ic, rng, n_alpha, n_psi)
        obs = observe_state(s, edges, n_psi)
        ret = 0.0
        zsum = 0.0
        length = 0
        status = RUNNING
        while status == RUNNING:
            if policy == POLICY_GREEDY:
                a = greedy(q, obs)
            elif policy == POLICY_RANDOM:
                a = random_index(rng, N_ACTIONS)
            else:
                a = fixed_action
            status = run_decision(s, p, cl, cd, psi, a, step, wind, wdata, rng, out)
            r = decision_reward(out, rp)
            ret += r
            zsum += out[O_KZ]
            length += 1
            obs = observe_beta(s, out[O_BETA], edges, n_psi)
            if i == 0 and length <= traj.shape[0]:
                row = traj[length - 1]
                row[0] = s[S_T]
                row[1] = s[S_VX]
                row[2] = s[S_VY]
                row[3] = out[O_KZ]
                row[4] = s[S_IALPHA]
                row[5] = s[S_IPSI]
                row[6] = out[O_BETA]
                row[7] = a
                row[8] = r
                n_traj[0] = length
        if status in (CRASHED, NONFINITE):
            ret += crash_penalty(s[S_T], rp)
        res_f[i, 0] = ret
        res_f[i, 1] = s[S_VX] - x0
        res_f[i, 2] = s[S_VX]
        res_f[i, 3] = s[S_VY]
        res_f[i, 4] = s[S_T]
        res_f[i, 5] = zsum / length
        res_i[i, 0] = length
        res_i[i, 1] = 1 if status == CRASHED else 0
        res_i[i, 2] = 1 if status == NONFINITE else 0
        res_i[i, 3] = int(s[S_N_FALLBACK])
    return n_traj[0]


def rollout(
    config: Config,
    policy: str = "greedy",
    q: NDArray[np.float64] | None = None,
    *,
    n_episodes: int = 10,
    duration: float | None = None,
    seed: int = 0,
    fixed_action: int = 4,
    alpha0_deg: float | str = "random",
    psi0_deg: float | str = "random",
    wind: Any = None,
    record: bool = False,
) -> dict[str, NDArray[Any]]:
    """Roll out ``policy`` for ``n_episodes`` episodes of ``duration`` [s] without learning.

    Parameters
    ----------
    config
        Physics, wind, grids and reward of the run.
    policy
        ``"greedy"`` (needs ``q``), ``"random"`` or ``"fixed"`` (``fixed_action``, 0..8).
    q
        Q table (n_states, 9) for the greedy policy.
    n_episodes
        Number of independent episodes [-].
    duration
        Episode length [s]; default ``config.evaluate.duration`` (600 s).
    seed
        Seed of the episode streams (independent of the training streams).
    alpha0_deg, psi0_deg
        Initial controls: a grid value [deg] or ``"random"`` (paper evaluation).
    wind
        Wind source; default :func:`kitetow.wind.make_wind` of ``config.wind``.
    record
        Also return the first episode's per-decision trajectory (key ``"trajectory"``, columns
        :data:`TRAJ_COLUMNS`).

    Returns
    -------
    dict
        Per-episode arrays ``return`` [m], ``distance`` [m] (final x_v - x0), ``x_final``,
        ``y_final`` [m], ``duration`` [s], ``mean_height`` [m], ``length`` [decisions],
        ``crashed``, ``nonfinite``, ``n_fallback`` [-].
    """
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; valid: {', '.join(POLICIES)}")
    if not 0 <= fixed_action < N_ACTIONS:
        raise ValueError(f"fixed_action = {fixed_action}: must be in [0, {N_ACTIONS})")
    if n_episodes < 1:
        raise ValueError(f"n_episodes = {n_episodes}: must be >= 1")
    prefer_passive_wait()
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    space = ObservationSpace.from_config(config)
    if policy == "greedy":
        if q is None:
            raise ValueError("policy 'greedy' needs a Q table")
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape != (space.n_states, N_ACTIONS):
            raise ValueError(f"Q table shape {q.shape}, expected ({space.n_states}, {N_ACTIONS})")
    else:
        q = np.zeros((space.n_states, N_ACTIONS))
    t_ep = config.evaluate.duration if duration is None else float(duration)
    phys = pack(config, duration=t_ep)
    ic = initial_params(config, float(wind.time_offset_range), alpha0_deg, psi0_deg)
    rngs = seed_states(np.random.SeedSequence(seed), n_episodes)
    env_s = np.zeros((n_episodes, N_STATE))
    res_f = np.zeros((n_episodes, 6))
    res_i = np.zeros((n_episodes, 4), dtype=np.int64)
    n_dec = int(np.floor(t_ep / config.control.decision_interval + 1e-9)) + 1
    traj = np.zeros((n_dec if record else 0, len(TRAJ_COLUMNS)))
    n_traj = _rollouts(
        POLICIES[policy], q, int(fixed_action), phys.p, phys.cl, phys.cd, phys.psi,
        get_integrator(config.integrator.scheme), wind.kernel, wind.data,
        space.beta_edges, reward_params(config), ic, rngs, env_s, res_f, res_i, traj,
    )  # fmt: skip
    res: dict[str, NDArray[Any]] = {
        "return": res_f[:, 0],
        "distance": res_f[:, 1],
        "x_final": res_f[:, 2],
        "y_final": res_f[:, 3],
        "duration": res_f[:, 4],
        "mean_height": res_f[:, 5],
        "length": res_i[:, 0],
        "crashed": res_i[:, 1],
        "nonfinite": res_i[:, 2],
        "n_fallback": res_i[:, 3],
    }
    if record:
        res["trajectory"] = traj[: int(n_traj)]
    return res


def greedy_rollout(
    config: Config, q: NDArray[np.float64], **kwargs: Any
) -> dict[str, NDArray[Any]]:
    """:func:`rollout` with the greedy policy of ``q`` (see there for the keywords)."""
    return rollout(config, "greedy", q, **kwargs)
