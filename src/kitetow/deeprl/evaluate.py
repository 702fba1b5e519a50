"""Test episodes of the tabular evaluation, flown by a trained stable-baselines3 model.

The episodes are those of :func:`kitetow.rl.evaluate.evaluate` for the same configuration,
seed and protocol: :func:`kitetow.rl.evaluate.episode_streams` gives the initial-condition
vector and one environment stream per episode, the episode starts through
:func:`kitetow.rl.episode.reset_env` with that stream (vehicle start, random alpha0 and psi0,
flow-time offset), and the same stream feeds the wind noise. All episodes advance together:
one call of the vector environment's compiled step (:func:`kitetow.vector_env.vector_step`,
the scalar kernel, in parallel over the episodes) per decision applies every episode's action
(:func:`kitetow.env.set_controls`: the Discrete(9) grid move, or a Box command through
:func:`kitetow.env.box_controls`, rate-limited as in training), integrates the decision and
computes the reward, penalty and observation. So the model sees exactly the observations it
was trained on, and the flight is the one a tabular policy choosing the same actions would fly
(the tests check this against the compiled evaluator, bit for bit, for discrete actions and
for Box commands on the grid).

The model chooses with ``predict(deterministic=True)``, one forward pass per block of
``chunk`` episodes and decision, always on ``chunk`` rows (finished and missing episodes keep
a placeholder row), so an episode's actions do not depend on the other episodes or on their
number. A *stochastic* policy (``DeepPolicy.stochastic``, ``deeprl.stochastic``) draws each
action from the model's action distribution instead (:class:`ActionSampler`), with a numpy
stream of its own per episode (:func:`action_stream`), so the draws do not depend on the
other episodes either and the evaluation is reproducible. The records (per episode, per
decision and the trajectory) and the dataset are those of the tabular evaluation
(:func:`kitetow.rl.evaluate.records_dataset`), so :func:`kitetow.rl.evaluate.summary`, the
figures and ``kitetow evaluate`` read them alike. For a Box policy ``dec_action`` is the grid move its command made (the change of the nearest grid
indices, as a Discrete(9) index) and the trajectory's ``alpha``, ``psi`` are the applied
continuous angles.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow.config import Config
from kitetow.deeprl.algos import deeprl_section, load_model
from kitetow.env.spaces import from_unit_box
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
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
from kitetow.rl.episode import reset_env_py
from kitetow.rl.evaluate import (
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
    N_DF,
    N_EF,
    N_EI,
    N_TR,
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
    EpisodeRecords,
    Protocol,
    decisions_per_episode,
    episode_streams,
    eval_defaults,
    records_dataset,
)


@dataclass(frozen=True)
class DeepPolicy:
    """A trained stable-baselines3 model as a policy of the evaluation.

    Attributes
    ----------
    name
        Label in files and tables (``learned`` for a run's model).
    model
        The model (anything with ``predict(obs, deterministic=True)``).
    algo, observation, features, action
        ``deeprl.algo``, the observation mode, the Box features and the action space the
        model was trained with.
    model_sha256
        SHA-256 of the model file (an evaluation is reused only for the same model).
    stochastic
        Draw the actions from the model's action distribution (:class:`ActionSampler`)
        instead of taking its most likely one (``predict(deterministic=True)``).
    """

    name: str
    model: Any
    algo: str
    observation: str
    features: tuple[str, ...] | None = None
    action: str = "discrete"
    model_sha256: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    stochastic: bool = False
    #: No Q table (for the checks that compare evaluations of tabular policies).
    q: None = None

    @property
    def kind(self) -> str:
        """``"deep"``."""
        return "deep"

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (no network weights)."""
        d: dict[str, Any] = {
            "name": self.name, "kind": self.kind, "algo": self.algo,
            "observation": self.observation, "action": self.action,
            "model_sha256": self.model_sha256,
            "actions": "stochastic" if self.stochastic else "deterministic",
        }  # fmt: skip
        if self.features is not None:
            d["features"] = list(self.features)
        if self.meta:
            d["meta"] = self.meta
        return d


#: Tag of the action streams of stochastic policies (ASCII "act"), beside an episode's seed.
ACTION_TAG = 0x616374


def action_stream(seed: int, episode: int | None = None) -> np.random.Generator:
    """The stream a stochastic policy draws its actions from in the episode of ``seed``
    (``episode``: its index among the episodes of one evaluation seed, towing): a generator of
    its own, SeedSequence of (``seed``, :data:`ACTION_TAG`, ``episode``), independent of the
    episode's start and wind streams."""
    key = [int(seed), ACTION_TAG] + ([] if episode is None else [int(episode)])
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(key)))


class ActionSampler:
    """Draws actions from a stable-baselines3 model's action distribution with numpy streams.

    stable-baselines3's ``predict(deterministic=False)`` samples with torch's process-wide
    generator, so the actions would depend on everything else that draws from it (and on how
    the observations are batched). This sampler asks the policy for the distribution
    (``policy.get_distribution``, one forward pass for a block of observations) and draws
    each row's action from a generator the caller passes per row: a categorical distribution
    (Discrete actions) by inverting its cumulative probabilities with one uniform number, a
    diagonal Gaussian (PPO's Box actions) as mean + std * normal, clipped to the model's
    action space as ``predict`` clips, and SAC's squashed Gaussian as tanh(mean + std *
    normal) mapped from [-1, 1] onto the action space as ``predict`` maps its mode
    tanh(mean). Models without such a distribution (DQN, TD3, or PPO and SAC with ``use_sde``)
    are refused with a message naming the distribution.
    """

    def __init__(self, model: Any, name: str = "learned") -> None:
        self.model = model
        self.name = name
        policy = getattr(model, "policy", None)
        actor = getattr(policy, "actor", None)
        self.squashed = hasattr(actor, "get_action_dist_params")
        if policy is None or not (hasattr(policy, "get_distribution") or self.squashed):
            raise ValueError(
                f"policy {name!r}: stochastic actions need a model with an action distribution "
                f"(PPO, SAC); {type(model).__name__} has none (deeprl.stochastic)"
            )
        if self.squashed and getattr(actor, "use_sde", False):
            raise ValueError(
                f"policy {name!r}: stochastic actions of a SAC model with state-dependent "
                "exploration (deeprl.kwargs.use_sde) are not supported"
            )
        self.policy = policy

    def _distribution(self, obs: Any) -> tuple[str, NDArray[np.float64], NDArray[np.float64]]:
        import torch
        from stable_baselines3.common.distributions import (
            CategoricalDistribution,
            DiagGaussianDistribution,
        )

        self.policy.set_training_mode(False)
        obs_t, _ = self.policy.obs_to_tensor(obs)
        if self.squashed:
            with torch.no_grad():
                mean_t, log_std_t, _ = self.policy.actor.get_action_dist_params(obs_t)
            mean = mean_t.cpu().numpy().astype(np.float64)
            std = np.exp(log_std_t.cpu().numpy().astype(np.float64))
            return "squashed", mean, std
        with torch.no_grad():
            dist = self.policy.get_distribution(obs_t)
        if isinstance(dist, CategoricalDistribution):
            probs = dist.distribution.probs.cpu().numpy().astype(np.float64)
            return "categorical", probs, probs
        if type(dist) is DiagGaussianDistribution:
            mean = dist.distribution.mean.cpu().numpy().astype(np.float64)
            std = dist.distribution.stddev.cpu().numpy().astype(np.float64)
            return "gaussian", mean, std
        raise ValueError(
            f"policy {self.name!r}: stochastic actions need a categorical or diagonal Gaussian "
            f"action distribution; the model has {type(dist).__name__} (deeprl.kwargs.use_sde?)"
        )

    def sample(
        self, obs: Any, streams: list[np.random.Generator | None]
    ) -> NDArray[np.float64] | NDArray[np.int64]:
        """Actions for a block of observations: row ``i`` drawn from ``streams[i]``, or the
        distribution's mode where that is None (a placeholder row; its stream is untouched).
        ``(n,)`` action indices (categorical) or ``(n, d)`` actions in the model's action
        space (Gaussian, squashed Gaussian)."""
        kind, a, b = self._distribution(obs)
        if kind == "categorical":
            out = np.argmax(a, axis=1).astype(np.int64)
            for i, gen in enumerate(streams):
                if gen is not None:
                    cdf = np.cumsum(a[i])
                    k = int(np.searchsorted(cdf, gen.random() * cdf[-1], side="right"))
                    out[i] = min(k, a.shape[1] - 1)
            return out
        act = a.copy()
        for i, gen in enumerate(streams):
            if gen is not None:
                act[i] = a[i] + b[i] * gen.standard_normal(a.shape[1])
        space = self.model.action_space
        if kind == "squashed":
            lo = np.asarray(space.low, dtype=np.float64)
            hi = np.asarray(space.high, dtype=np.float64)
            return lo + 0.5 * (np.tanh(act) + 1.0) * (hi - lo)
        return np.clip(act, space.low, space.high)


def block_actor(
    model: Any, stochastic: bool, seeds: Sequence[int], env_space: Any = None
) -> Callable[[NDArray[np.float32], NDArray[np.bool_]], NDArray[Any]]:
    """``model``'s choices for a block of observations, one row per episode of ``seeds`` (the
    ``act`` of :func:`kitetow.pump_baseline.fly_policies`): one forward pass for all rows,
    the most likely actions, or with ``stochastic`` a draw per running episode from its stream
    (:func:`action_stream` of its seed; finished episodes draw nothing). Discrete models give
    int64 actions; Box models float64 rows, mapped from the model's action space onto the
    environment's ``env_space`` (needed for them) as :func:`_to_env_bounds` does."""
    box = hasattr(getattr(model, "action_space", None), "low")
    if box and env_space is None:
        raise ValueError("env_space: needed for a model with Box actions")

    def finish(a: Any) -> NDArray[Any]:
        if not box:
            return np.asarray(a).reshape(-1).astype(np.int64)
        a = np.asarray(a, dtype=np.float64)
        return _model_to_env("model", model, a.reshape(a.shape[0], -1), env_space)

    if stochastic:
        sampler = ActionSampler(model)
        streams = [action_stream(sd) for sd in seeds]

        def draw(obs: NDArray[np.float32], running: NDArray[np.bool_]) -> NDArray[Any]:
            live = [gen if run else None for gen, run in zip(streams, running, strict=True)]
            return finish(sampler.sample(obs, live))

        return draw

    def act(obs: NDArray[np.float32], running: NDArray[np.bool_]) -> NDArray[Any]:
        return finish(model.predict(obs, deterministic=True)[0])

    return act


def fly_pump_model(
    config: Config,
    model: Any,
    stochastic: bool,
    action: str,
    seeds: Sequence[int],
    *,
    wind: Any = None,
    duration: float | None = None,
) -> list[tuple[Any, NDArray[np.float64]]]:
    """``model`` (trained on ``KitePumpEnv(config, action=action)``) flying one pumping
    episode per seed side by side (:func:`kitetow.pump_baseline.fly_policies` with
    :func:`block_actor`, its actions mapped onto the environment's action space): the
    validation's and ``kitetow deeprl evaluate``'s flights. Returns (cycle statistics,
    ``REC_*`` rows) per seed."""
    from kitetow.pump_baseline import fly_policies
    from kitetow.pump_env import config_action_space

    act = block_actor(model, stochastic, seeds, config_action_space(config, action))
    return fly_policies(config, act, seeds, wind=wind, duration=duration, action=action)


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_deep_policy(
    run_dir: str | Path,
    name: str = "learned",
    model: str | None = None,
    stochastic: bool | None = None,
) -> DeepPolicy:
    """The policy of a deep-RL run: ``model`` ``"final"`` (the final model, or the last
    checkpoint's) or ``"best"`` (the best validated one), by default the run's
    ``deeprl.select``; ``meta["model"]`` names the file. ``stochastic``: draw the actions
    from the model's distribution (default the run's ``deeprl.stochastic``)."""
    from kitetow.deeprl.runs import selected_model_path
    from kitetow.runs import load_run_config

    config = load_run_config(run_dir)
    dc = deeprl_section(config)
    path = selected_model_path(run_dir, config, model)
    return DeepPolicy(
        name, load_model(config, path), dc.algo, dc.observation, dc.features, dc.action_kind,
        file_sha256(path), meta={"model": path.name},
        stochastic=dc.stochastic if stochastic is None else bool(stochastic),
    )  # fmt: skip


def evaluate_deep(
    config: Config,
    policy: DeepPolicy,
    *,
    n_episodes: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    protocol: Protocol = "random",
    wind: Any = None,
    every: int = 2,
    chunk: int = 256,
    progress: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """:func:`kitetow.rl.evaluate.evaluate` for a deep policy: the same test episodes (same
    arguments and defaults: ``config.evaluate.episodes`` episodes of
    ``config.evaluate.duration`` [s], seed ``config.seed + 1``), the same dataset.

    Discrete and Box actions alike (``policy.action``). All episodes are flown side by side,
    one compiled step for all of them per decision; the model sees blocks of ``chunk``
    episodes (one forward pass per block and decision, always ``chunk`` rows), so the results
    depend on ``chunk`` at most through the rounding of the network's batched arithmetic, not
    on ``n_episodes``. A forward pass through stable-baselines3's ``predict`` costs ~3 ms
    whatever the rows, so the default block (256) holds the 166 paper episodes at once.
    ``progress(done, total)`` is called whenever episodes end.
    """
    n_ep = config.evaluate.episodes if n_episodes is None else int(n_episodes)
    if n_ep < 1:
        raise ValueError(f"n_episodes = {n_ep}: must be >= 1")
    if every < 1:
        raise ValueError(f"every = {every}: must be >= 1 decision")
    t_ep, seed, wind = eval_defaults(config, duration, seed, wind)
    ic, env_rng, _, offset = episode_streams(config, n_ep, seed, protocol, wind)
    recs = fly_episodes(
        config, policy, wind, ic, env_rng, t_ep, every=every, chunk=chunk, progress=progress,
        action_seed=seed,
    )  # fmt: skip
    return records_dataset(
        config, policy, wind, recs, seed=seed, protocol=protocol, duration=t_ep, every=every,
        offset_range=offset,
    )  # fmt: skip


def fly_episodes(
    config: Config,
    policy: DeepPolicy,
    wind: Any,
    ic: NDArray[np.float64],
    env_rng: NDArray[np.uint64],
    duration: float,
    *,
    every: int = 2,
    chunk: int = 256,
    progress: Callable[[int, int], None] | None = None,
    action_seed: int = 0,
) -> EpisodeRecords:
    """One episode per row of ``env_rng`` (advanced in place), as the records of
    :func:`kitetow.rl.evaluate.run_episodes` (every episode recorded). A stochastic
    ``policy`` draws episode ``i``'s actions from ``action_stream(action_seed, i)``.

    ``ic`` is the initial-condition vector, ``duration`` the episode length [s], ``every``
    the trajectory sampling interval [decisions]. All episodes advance together, one call of
    the vector environment's compiled step (:func:`kitetow.vector_env.vector_step`, the scalar
    kernel, in parallel over the episodes) per decision; the model chooses the actions in
    blocks of ``chunk`` episodes (see :func:`evaluate_deep`).
    """
    from kitetow.env import (
        C_ALPHA,
        C_PSI,
        N_CTRL,
        N_V,
        V_BETA,
        V_DX,
        V_DY,
        V_KZ,
        V_OBS,
        V_PENALTY,
        V_POWER,
        V_REWARD,
        EnvSetup,
        reset_result,
    )
    from kitetow.vector_env import MODE_IDLE, MODE_STEP, vector_step

    setup = EnvSetup.build(
        config, observation=policy.observation, features=policy.features,
        action=policy.action, wind=wind, duration=duration,
    )  # fmt: skip
    ph = setup.phys
    task = setup.task._replace(ic=ic)  # the test episodes' initial conditions
    edges = setup.space.beta_edges
    n_beta = int(edges.shape[0]) - 1
    n_ep = int(env_rng.shape[0])
    n_dec = decisions_per_episode(config, duration)
    n_samples = (n_dec - 1) // every + 3
    box_obs = policy.observation == "box"
    box_act = policy.action == "box"
    ef = np.full((n_ep, N_EF), np.nan)
    ei = np.zeros((n_ep, N_EI), dtype=np.int64)
    dec_i = np.full((n_ep, n_dec, 4), -1, dtype=np.int8)
    dec_f = np.full((n_ep, n_dec, N_DF), np.nan)
    traj = np.full((n_ep, n_samples, N_TR), np.nan)
    nf = len(setup.features)
    s = np.zeros((n_ep, N_STATE))
    ctrl = np.zeros((n_ep, N_CTRL))
    acts = np.zeros((n_ep, 2))
    modes = np.full(n_ep, MODE_IDLE, dtype=np.int64)
    outs = np.zeros((n_ep, N_OUT))
    status = np.zeros(n_ep, dtype=np.int64)
    res = np.zeros((n_ep, N_V))
    feats = np.zeros((n_ep, nf))
    final_res = np.zeros((n_ep, N_V))
    final_feats = np.zeros((n_ep, nf))
    next_rng = env_rng.copy()  # no restarts: the kernel never reads it
    x0 = np.zeros(n_ep)
    for i in range(n_ep):
        x0[i], y0 = reset_env_py(s[i], ph.p, ic, env_rng[i], ph.n_alpha, ph.n_psi)
        reset_result(s[i], ctrl[i], x0[i], y0, ph, task, setup.fb, feats[i], res[i])
        ef[i, EF_X0], ef[i, EF_Y0], ef[i, EF_T0] = x0[i], y0, s[i, S_WIND_T0]
    ei[:, EI_ALPHA0] = s[:, S_IALPHA]
    ei[:, EI_PSI0] = s[:, S_IPSI]

    def sample(rows: NDArray[np.int64], recs: NDArray[np.int64], beta: Any, power: Any) -> None:
        si = s[rows]
        tr = np.empty((rows.shape[0], N_TR))
        tr[:, TR_T], tr[:, TR_KX], tr[:, TR_KY] = si[:, S_T], si[:, S_KX], si[:, S_KY]
        tr[:, TR_KZ], tr[:, TR_VX], tr[:, TR_VY] = si[:, S_KZ], si[:, S_VX], si[:, S_VY]
        tr[:, TR_ALPHA], tr[:, TR_PSI] = ctrl[rows, C_ALPHA], ctrl[rows, C_PSI]
        tr[:, TR_BETA], tr[:, TR_TENSION], tr[:, TR_POWER] = beta, si[:, S_TENSION], power
        traj[rows, recs] = tr

    everyone = np.arange(n_ep)
    sample(everyone, np.zeros(n_ep, dtype=np.int64), 0.0, 0.0)
    rec = np.ones(n_ep, dtype=np.int64)
    w = setup.bundles.wind_args(False, tuple(wind.data))
    args = (
        s, ctrl, acts, modes, setup.ap, ph, setup.bundles.step, w.kernel, w.data, env_rng,
        next_rng, w.prefetch, w.lane_step, outs, status, task, setup.fb, feats, res, False,
        final_feats, final_res,
    )  # fmt: skip
    vector_step(*args)  # every mode idle: compiles (or loads) the kernel, touches nothing
    call = fast_entry(vector_step, args)

    chunk = max(1, int(chunk))
    n_blocks = (n_ep + chunk - 1) // chunk
    width = n_blocks * chunk  # the model always sees blocks of ``chunk`` rows
    obs = np.zeros((width, nf), dtype=np.float32) if box_obs else np.zeros(width, dtype=np.int64)
    chosen = np.zeros((width, 2)) if box_act else np.zeros(width, dtype=np.int64)

    def observe(rows: NDArray[np.int64]) -> None:
        if box_obs:
            obs[rows] = feats[rows].astype(np.float32)
        else:
            obs[rows] = res[rows, V_OBS].astype(np.int64)

    observe(everyone)
    running = np.ones(n_ep, dtype=np.bool_)
    sampler = ActionSampler(policy.model, policy.name) if policy.stochastic else None
    streams: list[np.random.Generator | None] = (
        [action_stream(action_seed, i) for i in range(n_ep)] if sampler else []
    )
    beta = np.zeros(n_ep)  # at rest no step has run (see kitetow.rl.spaces)
    ret = np.zeros(n_ep)
    path = np.zeros(n_ep)
    zsum = np.zeros(n_ep)
    k = 0
    done = 0
    while done < n_ep:
        run = np.flatnonzero(running)
        for b in np.unique(run // chunk).tolist():
            lo = b * chunk
            block = obs[lo : lo + chunk]
            if sampler is not None:  # draws for the running episodes of the block only
                live = [
                    streams[i] if i < n_ep and running[i] else None for i in range(lo, lo + chunk)
                ]
                chosen[lo : lo + chunk] = _checked(
                    policy, sampler.sample(block, live), chunk, box_act, setup.action_space
                )
            else:
                chosen[lo : lo + chunk] = _predict(policy, block, box_act, setup.action_space)
        ia = s[run, S_IALPHA].astype(np.int64)
        ip = s[run, S_IPSI].astype(np.int64)
        ib = res[run, V_OBS].astype(np.int64) % n_beta  # the bin of the observed beta
        if box_act:
            acts[run] = chosen[run]
        else:
            acts[run, 0] = chosen[run]
        modes[:] = MODE_IDLE
        modes[run] = MODE_STEP
        call(*args)
        v = res[run]
        r = v[:, V_REWARD]
        if box_act:  # the grid move the command made, as a Discrete(9) index
            da = np.clip(s[run, S_IALPHA].astype(np.int64) - ia, -1, 1)
            dp = np.clip(s[run, S_IPSI].astype(np.int64) - ip, -1, 1)
            a = 3 * (da + 1) + (dp + 1)
        else:
            a = chosen[run]
        if k < n_dec:
            dec_i[run, k] = np.stack([ia, ip, ib, a], axis=1)
            dec_f[run, k, DF_BETA] = beta[run]
            dec_f[run, k, DF_REWARD] = r
        ret[run] += r
        path[run] += np.sqrt(v[:, V_DX] ** 2 + v[:, V_DY] ** 2)
        zsum[run] += v[:, V_KZ]
        beta[run] = v[:, V_BETA]
        st = status[run]
        sampled = run[(((k + 1) % every == 0) | (st != RUNNING)) & (rec[run] < n_samples)]
        if sampled.size:
            sample(sampled, rec[sampled], beta[sampled], res[sampled, V_POWER])
            rec[sampled] += 1
        ended = run[st != RUNNING]
        observe(run[st == RUNNING])
        k += 1
        if not ended.size:
            continue
        running[ended] = False
        ret[ended] += res[ended, V_PENALTY]
        se = s[ended]
        code = status[ended]
        t_end = se[:, S_T]
        ef[ended, EF_DIST] = se[:, S_VX] - x0[ended]
        ef[ended, EF_PATH] = path[ended]
        ef[ended, EF_RET] = ret[ended]
        ef[ended, EF_DUR] = t_end
        ef[ended, EF_CRASH_T] = np.where(code == CRASHED, t_end, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            ef[ended, EF_POWER] = np.where(t_end > 0.0, se[:, S_WORK] / t_end, 0.0)
        ef[ended, EF_HEIGHT] = zsum[ended] / k
        ef[ended, EF_X], ef[ended, EF_Y] = se[:, S_VX], se[:, S_VY]
        ei[ended, EI_LEN] = k
        ei[ended, EI_CRASHED] = code == CRASHED
        ei[ended, EI_NONFINITE] = code == NONFINITE
        ei[ended, EI_FALLBACK] = se[:, S_N_FALLBACK]
        done += int(ended.size)
        if progress is not None:
            progress(done, n_ep)
    return EpisodeRecords(ef, ei, dec_i, dec_f, traj)


def _predict(policy: DeepPolicy, obs: Any, box: bool, env_space: Any) -> Any:
    """The model's actions for a block of observations, checked: ``(n, 2)`` finite (alpha,
    psi) targets [rad] for Box actions (mapped from the model's action space onto
    ``env_space``'s bounds, :func:`_to_env_bounds`), ``(n,)`` integers in [0, 9) for Discrete
    ones."""
    actions, _ = policy.model.predict(obs, deterministic=True)
    return _checked(policy, actions, obs.shape[0], box, env_space)


def _checked(policy: DeepPolicy, actions: Any, n: int, box: bool, env_space: Any) -> Any:
    """:func:`_predict`'s checks and mapping of ``n`` actions of the model."""
    a = np.asarray(actions)
    if box:
        a = a.reshape(n, -1) if a.size == 2 * n else a
        if a.shape != (n, 2) or not np.all(np.isfinite(a)):
            raise ValueError(
                f"policy {policy.name!r}: predict gave actions of shape {a.shape} (finite: "
                f"{bool(np.all(np.isfinite(a)))}); expected {n} finite (alpha, psi) rows [rad]"
            )
        return _to_env_bounds(policy, a.astype(np.float64), env_space)
    a = a.reshape(-1)
    if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer) or a.min() < 0 or a.max() > 8:
        raise ValueError(
            f"policy {policy.name!r}: predict gave {a!r}; expected {n} integers in [0, 9)"
        )
    return a.astype(np.int64)


def _to_env_bounds(policy: DeepPolicy, a: NDArray[np.float64], env_space: Any) -> Any:
    """Box actions in the model's action space mapped onto the environment's (alpha, psi)
    bounds ``env_space``: the identity unless the model was trained with
    ``deeprl.scale_action`` (its action space then is [-1, 1], the environment's is not)."""
    return _model_to_env(policy.name, policy.model, a, env_space)


def _model_to_env(name: str, model: Any, a: NDArray[np.float64], env_space: Any) -> Any:
    """:func:`_to_env_bounds` of the model ``model`` of policy ``name``."""
    space = getattr(model, "action_space", None)
    if space is None or not hasattr(space, "low"):
        return a
    lo = np.asarray(space.low, dtype=np.float64)
    hi = np.asarray(space.high, dtype=np.float64)
    env_lo = np.asarray(env_space.low, dtype=np.float64)
    env_hi = np.asarray(env_space.high, dtype=np.float64)
    if lo.shape != env_lo.shape or (np.array_equal(lo, env_lo) and np.array_equal(hi, env_hi)):
        return a
    if not (np.all(lo == -1.0) and np.all(hi == 1.0)):
        raise ValueError(
            f"policy {name!r}: its action space [{lo}, {hi}] is neither the environment's "
            f"[{env_lo}, {env_hi}] nor the scaled [-1, 1]"
        )
    return from_unit_box(a, env_lo, env_hi)
