"""The trainer's state: everything that changes during training, as numpy arrays (one
``.npz`` checkpoint), with the configuration hash that a resume checks and the learner's and
environments' views of it that the compiled chunk kernel takes (:mod:`kitetow.rl.trainer`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from kitetow._io import open_npz, savez
from kitetow.config import Config

#: Indices of :attr:`TrainerState.counters`.
C_DECISIONS = 0  # global decision counter t [-]
C_EPISODES = 1  # completed episodes [-]
N_COUNTERS = 2

STATE_FORMAT_VERSION = 1


#: Training keys that do not change results (chunking, checkpoints, progress display).
BOOKKEEPING_KEYS: tuple[str, ...] = (
    "chunk_episodes",
    "chunk_decisions",
    "checkpoint_every_episodes",
    "checkpoint_every_seconds",
    "moving_average_episodes",
)


def config_hash(config: Config) -> str:
    """SHA-256 of the configuration without the :data:`BOOKKEEPING_KEYS` of ``train``."""
    data = config.model_dump(mode="json")
    for key in BOOKKEEPING_KEYS:
        data["train"].pop(key, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


class LearnerBundle(NamedTuple):
    """The shared learner of a :class:`TrainerState`, as the chunk kernel takes it (views of
    the state's arrays, advanced in place). Units as in :class:`TrainerState`."""

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    counters: NDArray[np.int64]
    agent_rng: NDArray[np.uint64]


class EnvBundle(NamedTuple):
    """The per-environment arrays of a :class:`TrainerState` (first axis K), as the chunk
    kernel takes them (views, advanced in place). Units as in :class:`TrainerState`."""

    env_state: NDArray[np.float64]
    env_rng: NDArray[np.uint64]
    cur_obs: NDArray[np.int64]
    has_prev: NDArray[np.bool_]
    prev_obs: NDArray[np.int64]
    prev_act: NDArray[np.int64]
    prev_rew: NDArray[np.float64]
    ep_return: NDArray[np.float64]
    ep_length: NDArray[np.int64]
    ep_x0: NDArray[np.float64]
    ep_y0: NDArray[np.float64]
    tr_sa: NDArray[np.int64]
    tr_val: NDArray[np.float64]
    tr_pos: NDArray[np.int64]
    tr_n: NDArray[np.int64]


@dataclass
class TrainerState:
    """Everything that changes during training, as numpy arrays (saved as one ``.npz``).

    Shapes use S = number of states, A = 9 actions, K = environments, C = trace capacity.

    Attributes
    ----------
    q : float64 (S, A)
        Action values [m].
    visits : int64 (S, A)
        Selection counts n(s, a) [-].
    counters : int64 (2,)
        Global decision counter t and completed episodes [-].
    budget : int64 (1,)
        Decision budget N of the run [-].
    agent_rng : uint64 (4,)
        The agent's xoshiro256** state (action selection).
    env_state : float64 (K, N_STATE)
        Physics state of each environment (``S_*`` of :mod:`kitetow.physics.layout`), SI.
    env_rng : uint64 (K, 4)
        Each environment's xoshiro256** state.
    cur_obs : int64 (K,)
        Current observation of each environment [-].
    has_prev : bool (K,)
        True when an update of (prev_obs, prev_act) is pending (not the first decision).
    prev_obs, prev_act : int64 (K,)
        The previous state-action pair [-].
    prev_rew : float64 (K,)
        Its reward [m].
    ep_return : float64 (K,)
        Return of the episode so far [m].
    ep_length : int64 (K,)
        Decisions of the episode so far [-].
    ep_x0, ep_y0 : float64 (K,)
        Start position of the vehicle [m].
    tr_sa : int64 (K, C)
        Traced pairs s * A + a (sarsa_lambda).
    tr_val : float64 (K, C)
        Their traces [-].
    tr_pos : int64 (K, S * A)
        Position of each pair in the trace list, -1 if none.
    tr_n : int64 (K,)
        Number of live traces.
    seed : int64 (1,)
        The seed the state was created from.
    config_sha256 : str
        :func:`config_hash` of the configuration.
    """

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    counters: NDArray[np.int64]
    budget: NDArray[np.int64]
    agent_rng: NDArray[np.uint64]
    env_state: NDArray[np.float64]
    env_rng: NDArray[np.uint64]
    cur_obs: NDArray[np.int64]
    has_prev: NDArray[np.bool_]
    prev_obs: NDArray[np.int64]
    prev_act: NDArray[np.int64]
    prev_rew: NDArray[np.float64]
    ep_return: NDArray[np.float64]
    ep_length: NDArray[np.int64]
    ep_x0: NDArray[np.float64]
    ep_y0: NDArray[np.float64]
    tr_sa: NDArray[np.int64]
    tr_val: NDArray[np.float64]
    tr_pos: NDArray[np.int64]
    tr_n: NDArray[np.int64]
    seed: NDArray[np.int64]
    config_sha256: str

    def learner(self) -> LearnerBundle:
        """The learner's arrays (not copies) as the compiled chunk takes them."""
        return LearnerBundle(*(getattr(self, f) for f in LearnerBundle._fields))

    def envs(self) -> EnvBundle:
        """The environments' arrays (not copies) as the compiled chunk takes them."""
        return EnvBundle(*(getattr(self, f) for f in EnvBundle._fields))

    @property
    def decisions(self) -> int:
        """Decisions taken so far (global t) [-]."""
        return int(self.counters[C_DECISIONS])

    @property
    def episodes(self) -> int:
        """Completed episodes [-]."""
        return int(self.counters[C_EPISODES])

    @property
    def done(self) -> bool:
        """True once the decision budget is spent."""
        return self.decisions >= int(self.budget[0])

    @property
    def n_envs(self) -> int:
        """Number of environments K [-]."""
        return int(self.env_state.shape[0])

    def copy(self) -> TrainerState:
        """A deep copy."""
        kw: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v.copy() if isinstance(v, np.ndarray) else v
        return TrainerState(**kw)

    def as_arrays(self) -> dict[str, Any]:
        """The fields as a dict of numpy arrays (what :meth:`save` writes)."""
        arrays: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        arrays["config_sha256"] = np.array(self.config_sha256)
        arrays["format_version"] = np.array(STATE_FORMAT_VERSION)
        return arrays

    def save(self, path: str | Path) -> None:
        """Write the state to ``path`` (``.npz``) atomically: temp file, fsync, rename."""
        atomic_savez(Path(path), self.as_arrays())

    @classmethod
    def load(cls, path: str | Path) -> TrainerState:
        """Read a state written by :meth:`save`; ``ValueError`` naming the file if incomplete."""
        path = Path(path)
        with open_npz(path) as z:
            names = [f.name for f in fields(cls)]
            missing = [n for n in names if n not in z.files]
            if missing:
                raise ValueError(f"{path}: not a trainer state, missing {missing}")
            version = int(z["format_version"]) if "format_version" in z.files else -1
            if version != STATE_FORMAT_VERSION:
                raise ValueError(
                    f"{path}: trainer state format {version}, this version reads {STATE_FORMAT_VERSION}"
                )
            kw: dict[str, Any] = {n: z[n].copy() for n in names}
        kw["config_sha256"] = str(kw["config_sha256"])
        return cls(**kw)

    def equal(self, other: TrainerState) -> bool:
        """True when every array is bit-identical (NaN == NaN)."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if a.shape != b.shape or a.dtype != b.dtype:
                    return False
                if a.tobytes() != b.tobytes():
                    return False
            elif a != b:
                return False
        return True


def atomic_savez(path: Path, arrays: dict[str, Any]) -> None:
    """``np.savez`` to ``path`` atomically (:func:`kitetow._io.savez`)."""
    savez(path, arrays)
