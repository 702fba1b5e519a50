"""Small evaluation helper: roll out a fixed policy for whole episodes, no learning.

Three policies (:data:`POLICIES`):

* ``greedy``: argmax of a Q table in the current observation, ties to the lowest index
  (spec 4.1: epsilon = 0);
* ``random``: a uniform action at every decision;
* ``fixed``: the same action at every decision (4 = keep alpha and psi).

Episodes run in parallel over the cores; episode ``i`` uses its own random stream (spawned from
the seed; it draws the initial state, the wind noise and the random actions), so results do not
depend on the thread count. The initial conditions follow :mod:`kitetow.rl.episode`; by default
alpha0 and psi0 are uniformly random, as in the paper's evaluation (spec 4.1). This is the
minimal helper for the final greedy performance of a training run; it runs the compiled episode
loop of the full evaluator (:func:`kitetow.rl.evaluate.play_episode`), which adds mixed and
rule policies, the test-episode protocol and the records for the analysis.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS
from kitetow.rl.episode import initial_params
from kitetow.rl.evaluate import (
    DF_REWARD,
    EF_DIST,
    EF_DUR,
    EF_HEIGHT,
    EF_RET,
    EF_X,
    EF_Y,
    EI_CRASHED,
    EI_FALLBACK,
    EI_LEN,
    EI_NONFINITE,
    POLICY_CONSTANT,
    POLICY_GREEDY,
    POLICY_RANDOM,
    TR_ALPHA,
    TR_BETA,
    TR_KZ,
    TR_PSI,
    TR_T,
    TR_VX,
    TR_VY,
    EpisodeRecords,
    Policy,
    run_episodes,
)
from kitetow.rl.spaces import ObservationSpace

#: The ``fixed`` policy is the evaluator's ``constant`` kind.
POLICY_FIXED = POLICY_CONSTANT
#: Registered policies: name -> code of the compiled episode loop (``POLICY_*`` of
#: :mod:`kitetow.rl.evaluate`).
POLICIES: dict[str, int] = {"greedy": POLICY_GREEDY, "random": POLICY_RANDOM, "fixed": POLICY_FIXED}

#: Columns of the trajectory of the first episode (``record=True``), SI units: state after each
#: decision, the decision's action and reward.
TRAJ_COLUMNS: tuple[str, ...] = (
    "time", "vehicle_x", "vehicle_y", "kite_z", "i_alpha", "i_psi", "beta", "action", "reward",
)  # fmt: skip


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
        pol = Policy.learned(q, name="greedy")
    elif policy == "random":
        pol = Policy.random()
    else:
        pol = Policy.constant(int(fixed_action), name="fixed")
    t_ep = config.evaluate.duration if duration is None else float(duration)
    ic = initial_params(config, float(wind.time_offset_range), alpha0_deg, psi0_deg)
    rngs = seed_states(np.random.SeedSequence(seed), n_episodes)
    # one stream per episode for the environment and the random actions, as always here
    recs = run_episodes(
        config, pol, wind, ic, rngs, rngs, t_ep, every=1, n_recorded=1 if record else 0
    )
    ef, ei = recs.ef, recs.ei
    res: dict[str, NDArray[Any]] = {
        "return": ef[:, EF_RET],
        "distance": ef[:, EF_DIST],
        "x_final": ef[:, EF_X],
        "y_final": ef[:, EF_Y],
        "duration": ef[:, EF_DUR],
        "mean_height": ef[:, EF_HEIGHT],
        "length": ei[:, EI_LEN],
        "crashed": ei[:, EI_CRASHED],
        "nonfinite": ei[:, EI_NONFINITE],
        "n_fallback": ei[:, EI_FALLBACK],
    }
    if record:
        res["trajectory"] = _first_trajectory(recs, int(ei[0, EI_LEN]), config)
    return res


def _first_trajectory(recs: EpisodeRecords, n: int, config: Config) -> NDArray[np.float64]:
    """:data:`TRAJ_COLUMNS` of the first episode from the evaluator's records (samples 1..n are
    the states after decisions 0..n-1)."""
    tr = recs.traj[0, 1 : n + 1]
    alpha = np.asarray(config.aero.alpha_rad)
    psi = np.asarray(config.control.psi_rad)
    out = np.empty((n, len(TRAJ_COLUMNS)))
    out[:, 0] = tr[:, TR_T]
    out[:, 1] = tr[:, TR_VX]
    out[:, 2] = tr[:, TR_VY]
    out[:, 3] = tr[:, TR_KZ]
    out[:, 4] = _grid_index(tr[:, TR_ALPHA], alpha)
    out[:, 5] = _grid_index(tr[:, TR_PSI], psi)
    out[:, 6] = tr[:, TR_BETA]
    out[:, 7] = recs.dec_i[0, :n, 3]
    out[:, 8] = recs.dec_f[0, :n, DF_REWARD]
    return out


def _grid_index(values: NDArray[np.float64], grid: NDArray[np.float64]) -> NDArray[np.int64]:
    """Index of each value in ``grid`` (the values are grid entries)."""
    return np.argmin(np.abs(values[:, None] - grid[None, :]), axis=1)


def greedy_rollout(
    config: Config, q: NDArray[np.float64], **kwargs: Any
) -> dict[str, NDArray[Any]]:
    """:func:`rollout` with the greedy policy of ``q`` (see there for the keywords)."""
    return rollout(config, "greedy", q, **kwargs)
