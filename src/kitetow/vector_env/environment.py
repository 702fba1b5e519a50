"""The Gymnasium vector environment :class:`KiteTowVectorEnv` on the compiled step of
:mod:`kitetow.vector_env.kernels`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.env import (
    N_CTRL,
    N_V,
    RESET_INFO_FLOATS,
    STEP_INFO_FLOATS,
    V_N_STEPS,
    V_OBS,
    V_PENALTY,
    V_REWARD,
    V_VX,
    V_X0,
    EnvSetup,
    kernel_stream,
    reset_result,
)
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    STATUS_NAMES,
    TIME_LIMIT,
)
from kitetow.vector_env.kernels import (
    BATCH_MIN_ENVS,
    MODE_IDLE,
    MODE_RESET,
    MODE_STEP,
    vector_step,
    vector_step_batch,
)
from kitetow.wind import WindSource

_STATUS_ARRAY = np.array([STATUS_NAMES[k] for k in sorted(STATUS_NAMES)], dtype=object)
_RESET_KEYS = dict(RESET_INFO_FLOATS)
_STEP_KEYS = dict(STEP_INFO_FLOATS)
# info keys of steps and resets alike, of steps only, of resets only (name, V_* entry)
_COMMON_KEYS = tuple((k, j) for k, j in STEP_INFO_FLOATS if k in _RESET_KEYS)
_STEP_ONLY_KEYS = tuple((k, j) for k, j in STEP_INFO_FLOATS if k not in _RESET_KEYS)
_RESET_ONLY_KEYS = tuple((k, j) for k, j in RESET_INFO_FLOATS if k not in _STEP_KEYS)


# ----------------------------------------------------------------------------- the env
class KiteTowVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` copies of :class:`kitetow.env.KiteTowEnv` advanced by one compiled call.

    Spaces are the single environment's batched (``MultiDiscrete([792] * N)`` or
    ``Box((N, n))`` observations; ``MultiDiscrete([9] * N)`` or ``Box((N, 2))`` actions).
    Observations, rewards, ``terminated``, ``truncated`` and ``info`` (dict of arrays with
    ``_key`` masks) are those of N single environments in a
    :class:`gymnasium.vector.SyncVectorEnv` with the same seeds, bit for bit through the scalar
    kernel and to rounding through the SIMD batch kernel (``docs/env.md``).

    Args:
        num_envs: number of environments N [-].
        config, observation, features, action, rate_limit, wind, duration, speed_bound: as
            :class:`kitetow.env.KiteTowEnv` (one value for all environments).
        autoreset_mode: :attr:`~gymnasium.vector.AutoresetMode.NEXT_STEP` (Gymnasium's default:
            the step after an episode end restarts that environment, with reward 0 and the
            reset's info) or ``SAME_STEP`` (the ending step restarts it and returns the new
            episode's first observation, the last one in ``info["final_obs"]`` and the last
            info in ``info["final_info"]``).
        batch: None (default) chooses the SIMD batch kernel when the wind and integrator allow
            it and N >= :data:`BATCH_MIN_ENVS`; False forces the scalar kernel; True requires
            the batch kernel (``ValueError`` if the wind and integrator do not allow it).
        render_mode: must be None (render single environments instead).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: Config | None = None,
        *,
        observation: str = "discrete",
        features: Sequence[str] | None = None,
        action: str = "discrete",
        rate_limit: bool = True,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 100.0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        batch: bool | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise ValueError(f"num_envs = {num_envs!r}: must be an integer >= 1")
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs}: must be >= 1")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError as err:
            raise ValueError(
                f"autoreset_mode = {autoreset_mode!r}: must be AutoresetMode.NEXT_STEP or "
                "AutoresetMode.SAME_STEP"
            ) from err
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(
                f"autoreset_mode = {mode}: must be AutoresetMode.NEXT_STEP or SAME_STEP"
            )
        if render_mode is not None:
            raise ValueError(
                f"render_mode = {render_mode!r}: the vector environment does not render; "
                "render a single kitetow/KiteTow-v0 instead"
            )
        setup = EnvSetup.build(
            config,
            observation=observation,
            features=features,
            action=action,
            rate_limit=rate_limit,
            wind=wind,
            duration=duration,
            speed_bound=speed_bound,
        )
        self._setup = setup
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.metadata = {
            **self.metadata,
            "autoreset_mode": mode,
            "render_fps": 1.0 / setup.decision_interval,
        }
        self.autoreset_mode = mode
        self.observation_mode = observation
        self.action_mode = action
        self.features = setup.features
        self.duration = setup.duration
        self.max_decisions = setup.max_decisions
        self.single_observation_space = setup.observation_space
        self.single_action_space = setup.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        bw = setup.bundles.batch_wind
        if batch and bw is None:
            raise ValueError(
                f"batch = True: the SIMD batch kernel does not take the wind "
                f"{type(setup.wind).__name__} with the integrator "
                f"{setup.config.integrator.scheme!r} (see physics.batch.batch_mode)"
            )
        use_batch = bw is not None and (
            bool(batch) if batch is not None else self.num_envs >= BATCH_MIN_ENVS
        )
        #: True when the physics goes through the SIMD batch kernel.
        self.batch_physics = use_batch
        self._set_wind_hooks()

        n = self.num_envs
        nf = len(setup.features)
        self._s = np.zeros((n, N_STATE))
        self._ctrl = np.zeros((n, N_CTRL))
        self._acts = np.zeros((n, 2))
        self._modes = np.full(n, MODE_IDLE, dtype=np.int64)
        self._out = np.zeros((n, N_OUT))
        self._status = np.zeros(n, dtype=np.int64)
        self._res = np.zeros((n, N_V))
        self._feats = np.zeros((n, nf))
        self._final_res = np.zeros((n, N_V))
        self._final_feats = np.zeros((n, nf))
        self._wrng = seed_states(0, n).copy()
        self._next_rng = self._wrng.copy()
        self._x0 = np.zeros(n)
        self._final_x0 = np.zeros(n)
        self._gens: list[np.random.Generator | None] = [None] * n
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._started = False
        # the wind data as given (numba's parallel loop takes no tuples of floats, so not
        # physics.batch.batch_wind_data; the trainer's batch rounds do the same)
        self._wdata = tuple(setup.wind.data)
        self._bind_kernels()

    # ------------------------------------------------------------------ kernels
    def _kernel_args(self) -> tuple[Any, ...]:
        st = self._setup
        return (
            self._s, self._ctrl, self._acts, self._modes, st.ap, st.phys, self._integrator,
            self._wind_kernel, self._wdata, self._wrng, self._next_rng, self._hooks[0],
            self._hooks[1], self._out, self._status, st.task, st.fb, self._feats, self._res,
            self.autoreset_mode == AutoresetMode.SAME_STEP, self._final_feats, self._final_res,
        )  # fmt: skip

    def _bind_kernels(self) -> None:
        """Compile (or load) the step kernel and take its entry point for these types."""
        self._integrator = self._setup.bundles.step
        kernel = vector_step_batch if self.batch_physics else vector_step
        args = self._kernel_args()
        saved = self._modes.copy()
        self._modes[:] = MODE_IDLE  # a warm-up call that touches nothing
        kernel(*args)
        self._modes[:] = saved
        self._kernel = fast_entry(kernel, args)
        self._args = args  # every buffer is updated in place, so the tuple stays valid

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("_integrator", "_kernel", "_hooks", "_wind_kernel", "_args"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._set_wind_hooks()
        self._bind_kernels()

    def _set_wind_hooks(self) -> None:
        """The batch kernel's wind hooks and the wind function the step kernel receives."""
        w = self._setup.bundles.wind_args(self.batch_physics)
        self._hooks, self._wind_kernel = (w.prefetch, w.lane_step), w.kernel

    # ------------------------------------------------------------------ properties
    @property
    def setup(self) -> EnvSetup:
        """The validated options and packed arrays (as :attr:`kitetow.env.KiteTowEnv.setup`)."""
        return self._setup

    @property
    def config(self) -> Config:
        """The configuration the environments were built from."""
        return self._setup.config

    @property
    def wind(self) -> WindSource:
        """The wind source (shared; stochastic winds draw from each environment's stream)."""
        return self._setup.wind

    @property
    def states(self) -> NDArray[np.float64]:
        """A copy of the physics states, shape (N, N_STATE) (``S_*`` of the layout)."""
        return self._s.copy()

    @property
    def controls(self) -> NDArray[np.float64]:
        """A copy of the applied (alpha, psi) of every environment [rad], shape (N, 2)."""
        return self._ctrl.copy()

    # ------------------------------------------------------------------ seeding helpers
    def _generator(self, i: int, seed: int | None) -> np.random.Generator:
        """Environment i's Generator, seeded as ``gym.Env.reset(seed=seed)`` seeds np_random."""
        gen = self._gens[i]
        if seed is not None or gen is None:
            gen, _ = seeding.np_random(seed)
            self._gens[i] = gen
        return gen

    def _draw_next(self, indices: Any) -> None:
        """Draw the kernel streams of the next episode start of environments ``indices``."""
        for i in indices:
            gen = self._gens[i]
            assert gen is not None
            self._next_rng[i] = kernel_stream(gen)

    # ------------------------------------------------------------------ Gymnasium API
    def _observations(self, feats: NDArray[np.float64], res: NDArray[np.float64]) -> Any:
        if self.observation_mode == "discrete":
            return res[:, V_OBS].astype(np.int64)
        return feats.astype(np.float32)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode in every environment (or those of ``options["reset_mask"]``).

        ``seed``: None (continue each environment's generator; fresh entropy the first time),
        an int (environment i gets ``seed + i``) or a sequence of N ints or Nones. ``options``
        go to every environment as in :meth:`kitetow.env.KiteTowEnv.reset` (``x0``, ``y0``
        [m], ``alpha0_deg``, ``psi0_deg``, ``wind_time_offset`` [s]), plus Gymnasium's
        ``reset_mask`` (a bool array of shape (N,): reset only those).
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, Sequence):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(
                    f"seed: a list of seeds must have num_envs = {n} entries, got {len(seeds)}"
                )
        else:
            raise ValueError(f"seed = {seed!r}: must be None, an int or a list of num_envs ints")
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
        opts = dict(options or {})
        mask = opts.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] = {mask!r}: must be a bool array of shape ({n},) "
                    "with at least one True"
                )
            if not self._started and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every env")
        st = self._setup
        for i in np.flatnonzero(mask).tolist():
            gen = self._generator(i, seeds[i])
            self._wrng[i] = kernel_stream(gen)
            x0, y0 = st.start_episode(self._s[i], self._wrng[i], opts)
            reset_result(
                self._s[i],
                self._ctrl[i],
                x0,
                y0,
                st.phys,
                st.task,
                st.fb,
                self._feats[i],
                self._res[i],
            )
            self._x0[i] = x0
            self._next_rng[i] = kernel_stream(gen)
        self._autoreset[mask] = False
        self._started = True
        res = self._res.copy()
        none = np.zeros(n, dtype=np.bool_)
        return self._observations(self._feats, res), self._info(res, self._status, none, mask)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Advance every environment by one decision (one compiled call); see the class."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._set_actions(actions)
        resetting = self._autoreset.copy()
        modes = self._modes
        modes[:] = MODE_STEP
        modes[resetting] = MODE_RESET
        self._kernel(*self._args)
        status = self._status.copy()
        res = self._res.copy()
        terminated = (status == CRASHED) | (status == NONFINITE)
        truncated = status == TIME_LIMIT
        ended = terminated | truncated
        reward = res[:, V_REWARD] + res[:, V_PENALTY]
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            started = resetting
            self._autoreset = ended
            info_extra: dict[str, Any] = {}
        else:
            started = ended
            info_extra = self._final_entries(status, ended)
            if ended.any():  # the ended rows of res hold the new episode's start
                fin = self._final_res[ended]
                reward[ended] = fin[:, V_REWARD] + fin[:, V_PENALTY]
        idx = np.flatnonzero(started)
        if idx.size:
            self._x0[idx] = res[idx, V_X0]
        info = self._info(res, status, ~started, started)
        info.update(info_extra)
        if idx.size:
            self._draw_next(idx.tolist())
        obs = self._observations(self._feats, res)
        return obs, reward, terminated, truncated, info

    def _final_entries(self, status: NDArray[np.int64], ended: NDArray[np.bool_]) -> dict[str, Any]:
        """``final_obs`` and ``final_info`` (with masks) of the episodes that ended this step."""
        if not ended.any():
            return {}
        final = self._final_res.copy()
        none = np.zeros(self.num_envs, dtype=np.bool_)
        final_info = self._info(final, status, ended, none)
        fobs = np.full(self.num_envs, None, dtype=object)
        obs_f = self._observations(self._final_feats, final)
        for i in np.flatnonzero(ended).tolist():
            # the single environment's own types: int (discrete) or a float32 array
            fobs[i] = int(obs_f[i]) if self.observation_mode == "discrete" else obs_f[i]
        return {
            "final_obs": fobs,
            "_final_obs": ended.copy(),
            "final_info": final_info,
            "_final_info": ended.copy(),
        }

    def _set_actions(self, actions: Any) -> None:
        """Check the batch of actions and write it into the kernels' float64 (N, 2) buffer."""
        n = self.num_envs
        a = np.asarray(actions)
        if self.action_mode == "discrete":
            if a.shape != (n,) or not (
                np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.bool_)
            ):
                raise ValueError(
                    f"actions: must be {n} integers in [0, 9) (shape ({n},)), got shape "
                    f"{a.shape} dtype {a.dtype}"
                )
            if a.size and (a.min() < 0 or a.max() > 8):
                raise ValueError(f"actions = {a}: every action must be in [0, 9)")
            self._acts[:, 0] = a
            return
        if a.shape != (n, 2) or not np.issubdtype(a.dtype, np.number):
            raise ValueError(
                f"actions: must be {n} rows of (alpha, psi) [rad] (shape ({n}, 2)), got shape "
                f"{a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError("actions: every (alpha, psi) target must be finite [rad]")
        self._acts[:] = a

    # ------------------------------------------------------------------ info dictionaries
    def _info(
        self,
        res: NDArray[np.float64],
        status: NDArray[np.int64],
        stepped: NDArray[np.bool_],
        started: NDArray[np.bool_],
    ) -> dict[str, Any]:
        """Gymnasium's dict of arrays (with ``_key`` masks) of the step info of the
        environments ``stepped`` and the reset info of those ``started``, from their result
        rows ``res`` (a fresh copy; its columns become the arrays).

        Keys of both kinds take the row of either (the kernels write the reset's values,
        e.g. time 0, into the same entries); keys of one kind only are masked to it; absent
        entries are 0 (None for ``status``), as :class:`gymnasium.vector.SyncVectorEnv` does.
        """
        info: dict[str, Any] = {}
        present = stepped | started
        if not present.any():
            return info
        vals = res if present.all() else np.where(present[:, None], res, 0.0)
        st = _STATUS_ARRAY[status]
        st[started] = "running"
        dist = vals[:, V_VX] - self._x0
        if not present.all():
            st[~present] = None
            dist[~present] = 0.0
        info["status"], info["_status"] = st, present.copy()
        info["distance"], info["_distance"] = dist, present.copy()
        for key, j in _COMMON_KEYS:
            info[key], info["_" + key] = vals[:, j], present.copy()
        if stepped.any():
            for key, j in _STEP_ONLY_KEYS:
                info[key], info["_" + key] = vals[:, j], stepped.copy()
            info["physics_steps"] = vals[:, V_N_STEPS].astype(np.int64)
            info["_physics_steps"] = stepped.copy()
        if started.any():
            for key, j in _RESET_ONLY_KEYS:
                info[key], info["_" + key] = vals[:, j], started.copy()
        return info

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no processes, no figures)."""

    def __repr__(self) -> str:
        return (
            f"KiteTowVectorEnv(num_envs={self.num_envs}, observation={self.observation_mode!r}, "
            f"action={self.action_mode!r}, batch_physics={self.batch_physics})"
        )
