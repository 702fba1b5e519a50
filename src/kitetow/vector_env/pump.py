"""``KitePumpVectorEnv``: N environments of ``kitetow/KitePump-v0`` in one compiled call per step.

The pumping task's vector environment on :class:`~kitetow.vector_env.base.CompiledVectorEnv`:
every ``step`` is ONE call of :func:`~kitetow.vector_env.kernels.pump_vector_step`, which runs
the single environment's own compiled step (:func:`kitetow.pump_env.pump_env_step`: the
pumping decision, then the observation, reward and info values) for each environment in a
parallel loop, and restarts the environments that must with the single environment's compiled
reset (:func:`kitetow.pump_env.pump_env_reset`). The random parts of every episode start (the
kernel stream, random initial indices, the flow-time offset) are drawn in Python from the
environment's Generator, in the single environment's order (:func:`kitetow.pump_env.draw_start`),
when the previous episode starts; so environment i behaves as
``KitePumpEnv(...).reset(seed=seed + i)`` step for step, bit for bit, across autoresets.

>>> import gymnasium as gym
>>> import kitetow
>>> envs = gym.make_vec("kitetow/KitePump-v0", num_envs=8, vectorization_mode="vector_entry_point")
>>> obs, info = envs.reset(seed=0)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.physics.pump import N_PUMP_ACTIONS, N_PUMP_OUT, N_PUMP_STATE, get_pump_integrator
from kitetow.pump_env import (
    N_PUMP_OBS,
    N_PV,
    PUMP_FEATURES,
    PUMP_INFO_FLOATS,
    PV_REWARD,
    KitePumpEnv,
    draw_start,
    pump_env_reset,
)
from kitetow.rl.pump_trainer import N_G
from kitetow.vector_env.base import CompiledVectorEnv, InfoLayout
from kitetow.vector_env.kernels import MODE_IDLE, pump_vector_step
from kitetow.wind import WindSource

_INFO_KEYS = ("status", *(k for k, _ in PUMP_INFO_FLOATS))
# steps and resets have the same keys
_INFO_LAYOUT = InfoLayout(PUMP_INFO_FLOATS)


class KitePumpVectorEnv(CompiledVectorEnv):
    """``num_envs`` copies of :class:`kitetow.pump_env.KitePumpEnv` advanced by one compiled call.

    Spaces are the single environment's batched: ``Box((N, 14), float32)`` observations
    (:data:`~kitetow.pump_env.PUMP_FEATURES`), ``MultiDiscrete([27] * N)`` actions or, with
    ``action="box"``, ``Box((N, 3), float32)`` (alpha [rad], psi [rad], reel command [m/s]).
    Observations, rewards, ``terminated``, ``truncated`` and ``info`` (dict of arrays with
    ``_key`` masks) are those of N single environments in a
    :class:`gymnasium.vector.SyncVectorEnv` with the same seeds, bit for bit.

    Args:
        num_envs: number of environments N [-].
        config, wind, duration, speed_bound, tension_bound: as
            :class:`kitetow.pump_env.KitePumpEnv` (one value for all environments; duration
            [s], speed_bound [m/s], tension_bound [N]).
        autoreset_mode: :attr:`~gymnasium.vector.AutoresetMode.NEXT_STEP` (Gymnasium's default)
            or ``SAME_STEP`` (as :class:`~kitetow.vector_env.KiteTowVectorEnv`).
        render_mode: must be None.
        action, rate_limit: as :class:`kitetow.pump_env.KitePumpEnv` (``"discrete"`` or
            ``"box"``; the Box commands' rate limit).
    """

    env_id = "kitetow/KitePump-v0"
    final_info_keys = _INFO_KEYS
    reset_info_keys = frozenset(_INFO_KEYS)
    info_layout = _INFO_LAYOUT
    reward_cols = np.array([PV_REWARD], dtype=np.int64)
    _unpicklable = (*CompiledVectorEnv._unpicklable, "_step")

    def __init__(
        self,
        num_envs: int = 1,
        config: Config | None = None,
        *,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 300.0,
        tension_bound: float = 1e6,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        action: str = "discrete",
        rate_limit: bool = True,
    ) -> None:
        single = KitePumpEnv(
            config, wind=wind, duration=duration, speed_bound=speed_bound,
            tension_bound=tension_bound, action=action, rate_limit=rate_limit,
        )  # fmt: skip
        self._single = single
        cfg = single.config
        self._init_common(
            num_envs, autoreset_mode, render_mode, cfg.control.decision_interval,
            single.observation_space, single.action_space,
        )  # fmt: skip
        self.observation_mode = "box"
        self.action_mode = single.action_mode
        self.features = PUMP_FEATURES
        self.duration = single.duration
        n = self.num_envs
        self._s = np.zeros((n, N_PUMP_STATE))
        self._g = np.zeros((n, N_G))
        self._acts = np.zeros((n, 3))
        if self.action_mode == "box":
            self._acts[:] = single.probe_action()
        self._modes = np.full(n, MODE_IDLE, dtype=np.int64)
        self._out = np.zeros((n, N_PUMP_OUT))
        self._status = np.zeros(n, dtype=np.int64)
        self._res = np.zeros((n, N_PV))
        self._final_res = np.zeros((n, N_PV))
        self._x0 = np.zeros(n)  # no distance key: the info layout does not read it
        self._final_x0 = np.zeros(n)
        self._wrng = seed_states(0, n).copy()
        self._next_rng = self._wrng.copy()
        self._next_start = np.zeros((n, 3))
        self._wdata = tuple(single.wind.data)
        self._bind_kernels()

    # ------------------------------------------------------------------ kernels
    def _kernel_function(self) -> Callable[..., Any]:
        return pump_vector_step

    def _prepare_kernels(self) -> None:
        self._step = get_pump_integrator(self.config.integrator.scheme)

    def _kernel_args(self) -> tuple[Any, ...]:
        pa = self._single.arrays
        start, gp, low, high, tk = self._single.kernel_constants
        return (
            self._s, self._g, self._acts, self._modes, pa.pp, pa.cl, pa.cd, pa.alpha, pa.psi,
            self._single.action_params, start, self._step, self._single.wind.kernel,
            self._wdata, self._wrng, self._next_rng, self._next_start, self._out, self._status,
            gp, low, high, tk, self._res, self.autoreset_mode == AutoresetMode.SAME_STEP,
            self._final_res,
        )  # fmt: skip

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> Config:
        """The configuration the environments were built from."""
        return self._single.config

    @property
    def wind(self) -> WindSource:
        """The wind source (shared; stochastic winds draw from each environment's stream)."""
        return self._single.wind

    @property
    def states(self) -> NDArray[np.float64]:
        """A copy of the physics states, shape (N, N_PUMP_STATE) (``Q_*`` of
        :mod:`kitetow.physics.pump`)."""
        return self._s.copy()

    # ------------------------------------------------------------------ hooks of the base
    def _start_env(
        self, i: int, gen: np.random.Generator, options: dict[str, Any], predrawn: bool
    ) -> None:
        if options:
            raise ValueError(
                f"options = {options!r}: {self.env_id} takes no reset options (only reset_mask)"
            )
        if predrawn:
            wrng = self._next_rng[i].copy()
            ia, ip, t0 = (
                int(self._next_start[i, 0]),
                int(self._next_start[i, 1]),
                float(self._next_start[i, 2]),
            )
        else:
            wrng, ia, ip, t0 = draw_start(gen, self.config, float(self.wind.time_offset_range))
        self._wrng[i] = wrng
        pa = self._single.arrays
        start, gp, low, high, tk = self._single.kernel_constants
        pump_env_reset(
            self._s[i], self._g[i], pa.pp, pa.alpha, pa.psi, start, ia, ip, t0, self._out[i],
            gp, low, high, tk, self._res[i],
        )  # fmt: skip
        self._draw_next_env(i, gen)

    def _draw_next_env(self, i: int, gen: np.random.Generator) -> None:
        wrng, ia, ip, t0 = draw_start(gen, self.config, float(self.wind.time_offset_range))
        self._next_rng[i] = wrng
        self._next_start[i] = (ia, ip, t0)

    def _set_actions(self, actions: Any) -> None:
        """Check the batch of actions and write it into the kernels' float64 (N, 3) buffer."""
        if self.action_mode == "discrete":
            self._acts[:, 0] = self._check_discrete(actions, N_PUMP_ACTIONS)
            return
        self._acts[:] = self._check_box(actions, 3, "(alpha [rad], psi [rad], reel command [m/s])")

    def _observations(self, res: NDArray[np.float64], final: bool) -> Any:
        return res[:, :N_PUMP_OBS].astype(np.float32)

    def __repr__(self) -> str:
        return f"KitePumpVectorEnv(num_envs={self.num_envs}, action={self.action_mode!r})"
