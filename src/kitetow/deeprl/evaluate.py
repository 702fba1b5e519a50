"""Test episodes of the tabular evaluation, flown by a trained stable-baselines3 model.

The episodes are those of :func:`kitetow.rl.evaluate.evaluate` for the same configuration,
seed and protocol: :func:`kitetow.rl.evaluate.episode_streams` gives the initial-condition
vector and one environment stream per episode, the episode starts through
:func:`kitetow.rl.episode.reset_env` with that stream (vehicle start, random alpha0 and psi0,
flow-time offset), and the same stream feeds the wind noise. Every decision is one
:func:`kitetow.env.env_step`, the compiled step of the Gymnasium environment (decision,
reward, penalty and observation), so the model sees exactly the observations it was trained
on, and the flight is the one a tabular policy choosing the same actions would fly (the tests
check this against the compiled evaluator, bit for bit).

The model chooses with ``predict(deterministic=True)``; one forward pass serves the running
episodes of a chunk together. The records (per episode, per decision and the trajectory) and
the dataset are those of the tabular evaluation (:func:`kitetow.rl.evaluate.records_dataset`),
so :func:`kitetow.rl.evaluate.summary`, the figures and ``kitetow evaluate`` read them alike.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow.config import Config
from kitetow.deeprl.algos import deeprl_section, load_model
from kitetow.deeprl.envs import make_kitetow_env
from kitetow.physics.integrators import get_integrator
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
    S_SINBETA,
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
from kitetow.rl.rewards import reward_params
from kitetow.rl.spaces import beta_bin, observe_state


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
    """

    name: str
    model: Any
    algo: str
    observation: str
    features: tuple[str, ...] | None = None
    action: str = "discrete"
    model_sha256: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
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
        }  # fmt: skip
        if self.features is not None:
            d["features"] = list(self.features)
        if self.meta:
            d["meta"] = self.meta
        return d


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_deep_policy(run_dir: str | Path, name: str = "learned") -> DeepPolicy:
    """The policy of a deep-RL run: its final model, or its last checkpoint's."""
    from kitetow.deeprl.runs import latest_model_path
    from kitetow.runs import load_run_config

    config = load_run_config(run_dir)
    dc = deeprl_section(config)
    path = latest_model_path(run_dir)
    return DeepPolicy(
        name, load_model(config, path), dc.algo, dc.observation, dc.features, dc.action_kind,
        file_sha256(path), meta={"model": path.name},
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
    chunk: int = 32,
    progress: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """:func:`kitetow.rl.evaluate.evaluate` for a deep policy: the same test episodes (same
    arguments and defaults: ``config.evaluate.episodes`` episodes of
    ``config.evaluate.duration`` [s], seed ``config.seed + 1``), the same dataset.

    ``chunk`` episodes are flown side by side (one forward pass per decision for all of
    them); ``progress(done, total)`` is called after each chunk.
    """
    n_ep = config.evaluate.episodes if n_episodes is None else int(n_episodes)
    if n_ep < 1:
        raise ValueError(f"n_episodes = {n_ep}: must be >= 1")
    if every < 1:
        raise ValueError(f"every = {every}: must be >= 1 decision")
    if policy.action != "discrete":
        raise ValueError(
            f"policy {policy.name!r}: action space {policy.action!r}; the test episodes are "
            "flown with the environment's Discrete(9) actions"
        )
    t_ep, seed, wind = eval_defaults(config, duration, seed, wind)
    ic, env_rng, _, offset = episode_streams(config, n_ep, seed, protocol, wind)
    recs = fly_episodes(
        config, policy, wind, ic, env_rng, t_ep, every=every, chunk=chunk, progress=progress
    )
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
    chunk: int = 32,
    progress: Callable[[int, int], None] | None = None,
) -> EpisodeRecords:
    """One episode per row of ``env_rng`` (advanced in place), as the records of
    :func:`kitetow.rl.evaluate.run_episodes` (every episode recorded).

    ``ic`` is the initial-condition vector, ``duration`` the episode length [s], ``every``
    the trajectory sampling interval [decisions].
    """
    from kitetow.env import (
        BOX_FEATURES,
        N_V,
        V_BETA,
        V_DX,
        V_DY,
        V_KZ,
        V_OBS,
        V_PENALTY,
        V_POWER,
        V_REWARD,
        env_step,
    )

    env = make_kitetow_env(
        config, observation=policy.observation, features=policy.features, duration=duration,
        wind=wind,
    )  # fmt: skip
    ph = env.physics
    edges = np.ascontiguousarray(env.discretisation.beta_edges, dtype=np.float64)
    n_psi = ph.psi.shape[0]
    box = policy.observation == "box"
    codes = np.asarray([BOX_FEATURES[f][0] for f in env.features], dtype=np.int64)
    low = env.observation_space.low.astype(np.float64) if box else np.zeros(0)
    high = env.observation_space.high.astype(np.float64) if box else np.zeros(0)
    rp = reward_params(config)
    step = get_integrator(config.integrator.scheme)
    wdata = tuple(wind.data)
    n_ep = int(env_rng.shape[0])
    n_dec = decisions_per_episode(config, duration)
    n_samples = (n_dec - 1) // every + 3
    ef = np.full((n_ep, N_EF), np.nan)
    ei = np.zeros((n_ep, N_EI), dtype=np.int64)
    dec_i = np.full((n_ep, n_dec, 4), -1, dtype=np.int8)
    dec_f = np.full((n_ep, n_dec, N_DF), np.nan)
    traj = np.full((n_ep, n_samples, N_TR), np.nan)
    s = np.zeros((n_ep, N_STATE))
    out = np.zeros((n_ep, N_OUT))
    res = np.zeros((n_ep, N_V))
    feat = np.zeros((n_ep, codes.shape[0]))

    def args(i: int, a: int) -> tuple[Any, ...]:
        return (
            s[i], ph.p, ph.cl, ph.cd, ph.psi, ph.alpha, a, step, wind.kernel, wdata,
            env_rng[i], out[i], rp, edges, codes, low, high, feat[i], res[i],
        )  # fmt: skip

    def sample(i: int, rec: int, beta: float, power: float) -> None:
        si = s[i]
        tr = traj[i, rec]
        tr[TR_T], tr[TR_KX], tr[TR_KY], tr[TR_KZ] = si[S_T], si[S_KX], si[S_KY], si[S_KZ]
        tr[TR_VX], tr[TR_VY] = si[S_VX], si[S_VY]
        tr[TR_ALPHA] = ph.alpha[int(si[S_IALPHA])]
        tr[TR_PSI] = ph.psi[int(si[S_IPSI])]
        tr[TR_BETA], tr[TR_TENSION], tr[TR_POWER] = beta, si[S_TENSION], power

    call: Any = None
    for lo in range(0, n_ep, max(1, int(chunk))):
        idx = list(range(lo, min(n_ep, lo + max(1, int(chunk)))))
        beta = dict.fromkeys(idx, 0.0)  # at rest no step has run (see kitetow.rl.spaces)
        ret = dict.fromkeys(idx, 0.0)
        path = dict.fromkeys(idx, 0.0)
        zsum = dict.fromkeys(idx, 0.0)
        rec = dict.fromkeys(idx, 1)
        obs: dict[int, Any] = {}
        for i in idx:
            x0, y0 = reset_env_py(s[i], ph.p, ic, env_rng[i], ph.n_alpha, ph.n_psi)
            ef[i, EF_X0], ef[i, EF_Y0], ef[i, EF_T0] = x0, y0, s[i, S_WIND_T0]
            ei[i, EI_ALPHA0], ei[i, EI_PSI0] = int(s[i, S_IALPHA]), int(s[i, S_IPSI])
            sample(i, 0, 0.0, 0.0)
            obs[i] = _first_observation(env, s[i], box, edges, n_psi, codes, low, high, feat[i])
        running = list(idx)
        k = 0
        while running:
            batch = np.asarray([obs[i] for i in running])
            actions, _ = policy.model.predict(batch, deterministic=True)
            still = []
            for i, a in zip(running, np.asarray(actions).reshape(-1).tolist(), strict=True):
                ia, ip = int(s[i, S_IALPHA]), int(s[i, S_IPSI])
                ib = int(beta_bin(beta[i], edges))
                if call is None:  # the dispatcher once, then the entry point for these types
                    status = env_step(*args(i, int(a)))
                    call = fast_entry(env_step, args(i, int(a)))
                else:
                    status = call(*args(i, int(a)))
                v = res[i]
                r = float(v[V_REWARD])
                if k < n_dec:
                    dec_i[i, k] = (ia, ip, ib, int(a))
                    dec_f[i, k, DF_BETA], dec_f[i, k, DF_REWARD] = beta[i], r
                ret[i] += r
                path[i] += math.sqrt(v[V_DX] ** 2 + v[V_DY] ** 2)
                zsum[i] += v[V_KZ]
                beta[i] = float(v[V_BETA])
                if ((k + 1) % every == 0 or status != RUNNING) and rec[i] < n_samples:
                    sample(i, rec[i], beta[i], float(v[V_POWER]))
                    rec[i] += 1
                if status == RUNNING:
                    obs[i] = int(v[V_OBS]) if not box else feat[i].astype(np.float32)
                    still.append(i)
                    continue
                si = s[i]
                t_end = float(si[S_T])
                ret[i] += float(v[V_PENALTY])
                ef[i, EF_DIST], ef[i, EF_PATH], ef[i, EF_RET] = (
                    si[S_VX] - ef[i, EF_X0],
                    path[i],
                    ret[i],
                )
                ef[i, EF_DUR] = t_end
                ef[i, EF_CRASH_T] = t_end if status == CRASHED else np.nan
                ef[i, EF_POWER] = si[S_WORK] / t_end if t_end > 0.0 else 0.0
                ef[i, EF_HEIGHT] = zsum[i] / (k + 1)
                ef[i, EF_X], ef[i, EF_Y] = si[S_VX], si[S_VY]
                ei[i, EI_LEN] = k + 1
                ei[i, EI_CRASHED] = int(status == CRASHED)
                ei[i, EI_NONFINITE] = int(status == NONFINITE)
                ei[i, EI_FALLBACK] = int(si[S_N_FALLBACK])
            running = still
            k += 1
        if progress is not None:
            progress(idx[-1] + 1, n_ep)
    return EpisodeRecords(ef, ei, dec_i, dec_f, traj)


def _first_observation(
    env: Any,
    s: NDArray[np.float64],
    box: bool,
    edges: NDArray[np.float64],
    n_psi: int,
    codes: NDArray[np.int64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    feat: NDArray[np.float64],
) -> Any:
    """The observation at the start of an episode, as the environment's ``reset`` makes it."""
    from kitetow.env import box_features

    if not box:
        return int(observe_state(s, edges, n_psi))
    beta = math.asin(min(1.0, max(-1.0, float(s[S_SINBETA]))))
    ph = env.physics
    box_features(s, beta, ph.alpha, ph.psi, codes, low, high, feat)
    return feat.astype(np.float32)
