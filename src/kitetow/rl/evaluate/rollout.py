"""Test episodes and their rollout: the episode streams and defaults, the chunked calls of
the compiled batch (:func:`run_episodes`), :func:`evaluate` and :func:`flight_episode`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS
from kitetow.physics.layout import (
    P_N_SUB,
)
from kitetow.rl.bundles import Bundles, build
from kitetow.rl.episode import initial_params
from kitetow.rl.evaluate.kernels import (
    POLICY_KINDS,
    play_batch,
)
from kitetow.rl.evaluate.policy import (
    Policy,
)
from kitetow.rl.evaluate.records import (
    N_DF,
    N_EF,
    N_EI,
    N_TR,
    EpisodeRecords,
    records_dataset,
)
from kitetow.rl.spaces import ObservationSpace

#: Second word of the evaluation seed sequence, so evaluation streams never equal training ones.
EVAL_STREAM_KEY = 0x5EED_E7A1

Protocol = Literal["random", "paper"]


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
    bundles: Bundles | None = None,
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
    bundles
        The kernels' bundles of ``config``, ``wind`` and ``duration``
        (:func:`kitetow.rl.bundles.build`), if already built; ``ic`` replaces their
        initial-condition parameters.
    """
    if bundles is None:
        bundles = build(config, wind, duration=duration)
    space = bundles.space
    _check_policy(policy, space)
    phys = bundles.phys
    task = bundles.task._replace(ic=np.ascontiguousarray(ic, dtype=np.float64))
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
    step = bundles.step
    none_i = np.zeros((n_ep, 0, 4), dtype=np.int8)
    none_f = np.zeros((n_ep, 0, N_DF))
    none_t = np.zeros((n_ep, 0, N_TR))
    chunk = max(1, int(chunk))
    bounds = [(lo, min(hi, n_rec_ep)) for lo, hi in _chunks(0, n_rec_ep, chunk)]
    bounds += _chunks(n_rec_ep, n_ep, chunk)
    for lo, hi in bounds:
        rec = lo < n_rec_ep
        play_batch(
            pol, q, pt, phys, task, step, wind.kernel, wind.data, env_rng[lo:hi], pol_rng[lo:hi],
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
    t_ep = config.evaluate.duration if duration is None else float(duration)
    if not (math.isfinite(t_ep) and t_ep > 0):
        raise ValueError(f"duration = {t_ep}: must be a positive number of seconds")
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
    bundles = build(config, wind, duration=t_ep)
    recs = run_episodes(
        config, policy, wind, ic, env_rng, pol_rng, t_ep, every=every, chunk=chunk,
        progress=progress, bundles=bundles,
    )  # fmt: skip
    return records_dataset(
        config, policy, wind, recs, seed=seed, protocol=protocol, duration=t_ep,
        every=every, offset_range=offset, bundles=bundles,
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
    bundles = build(config, wind, duration=t_ep)
    n_sub = int(bundles.phys.p[P_N_SUB])
    fine = min(max(1, round(dt_dec / sample_interval)), n_sub)
    recs = run_episodes(
        config, policy, wind, ic, env_rng[episode:], pol_rng[episode:], t_ep, fine=fine,
        bundles=bundles,
    )  # fmt: skip
    return records_dataset(
        config, policy, wind, recs, seed=seed, protocol=protocol, duration=t_ep, every=0,
        offset_range=offset, first_episode=episode,
        sample_interval=dt_dec / fine, bundles=bundles,
    )  # fmt: skip
