"""The Gymnasium vector environment :class:`KiteTowVectorEnv` on the compiled step of
:mod:`kitetow.vector_env.kernels`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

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
    reset_result,
)
from kitetow.physics.layout import N_OUT, N_STATE
from kitetow.vector_env.base import CompiledVectorEnv, InfoLayout
from kitetow.vector_env.kernels import (
    BATCH_MIN_ENVS,
    INFO_DISTANCE,
    MODE_IDLE,
    vector_step,
    vector_step_batch,
)
from kitetow.wind import WindSource

_RESET_KEYS = dict(RESET_INFO_FLOATS)
_STEP_KEYS = dict(STEP_INFO_FLOATS)
# info keys of steps and resets alike, of steps only, of resets only (name, V_* entry); the
# step's physics_steps (an int) and the distance travelled since the episode's start x
_INFO_LAYOUT = InfoLayout(
    [("distance", INFO_DISTANCE), *((k, j) for k, j in STEP_INFO_FLOATS if k in _RESET_KEYS)],
    [*((k, j) for k, j in STEP_INFO_FLOATS if k not in _RESET_KEYS), ("physics_steps", V_N_STEPS)],
    [(k, j) for k, j in RESET_INFO_FLOATS if k not in _STEP_KEYS],
    distance_col=V_VX,
    x0_col=V_X0,
    int_keys=("physics_steps",),
)


# ----------------------------------------------------------------------------- the env
class KiteTowVectorEnv(CompiledVectorEnv):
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

    env_id = "kitetow/KiteTow-v0"
    final_info_keys = ("status", "distance", "time", "vehicle_x", "vehicle_y", "reward_crash")
    reset_info_keys = frozenset(k for k, _ in RESET_INFO_FLOATS) | {"status", "distance"}
    info_layout = _INFO_LAYOUT
    reward_cols = np.array([V_REWARD, V_PENALTY], dtype=np.int64)
    streams_ahead = 16  # an environment's generator is drawn once per 16 episodes
    _unpicklable = (*CompiledVectorEnv._unpicklable, "_integrator", "_hooks", "_wind_kernel")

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
        self._init_common(
            num_envs, autoreset_mode, render_mode, setup.decision_interval,
            setup.observation_space, setup.action_space,
        )  # fmt: skip
        self.observation_mode = observation
        self.action_mode = action
        self.features = setup.features
        self.duration = setup.duration
        self.max_decisions = setup.max_decisions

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

    def _kernel_function(self) -> Callable[..., Any]:
        return vector_step_batch if self.batch_physics else vector_step

    def _prepare_kernels(self) -> None:
        self._set_wind_hooks()
        self._integrator = self._setup.bundles.step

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

    # ------------------------------------------------------------------ hooks of the base
    def _start_env(
        self, i: int, gen: np.random.Generator, options: dict[str, Any], predrawn: bool
    ) -> None:
        """Environment i's episode start (``options``: ``x0``, ``y0`` [m], ``alpha0_deg``,
        ``psi0_deg``, ``wind_time_offset`` [s], as :meth:`kitetow.env.KiteTowEnv.reset`)."""
        st = self._setup
        if not predrawn:  # a new generator: the streams drawn ahead were the old one's
            self._draw_streams(i)
        self._wrng[i] = self._next_rng[i] if predrawn else self._take_stream(i)
        x0, y0 = st.start_episode(self._s[i], self._wrng[i], options)
        reset_result(
            self._s[i], self._ctrl[i], x0, y0, st.phys, st.task, st.fb, self._feats[i],
            self._res[i],
        )  # fmt: skip
        self._x0[i] = x0
        self._next_rng[i] = self._take_stream(i)

    def _observations(self, res: NDArray[np.float64], final: bool) -> Any:
        if self.observation_mode == "discrete":
            return res[:, V_OBS].astype(np.int64)
        return (self._final_feats if final else self._feats).astype(np.float32)

    def _single_observation(self, obs: Any) -> Any:
        # the single environment's own types: int (discrete) or a float32 array
        return int(obs) if self.observation_mode == "discrete" else obs

    def _set_actions(self, actions: Any) -> None:
        """Check the batch of actions and write it into the kernels' float64 (N, 2) buffer."""
        if self.action_mode == "discrete":
            self._acts[:, 0] = self._check_discrete(actions, 9)
            return
        self._acts[:] = self._check_box(actions, 2, "(alpha [rad], psi [rad])")

    def __repr__(self) -> str:
        return (
            f"KiteTowVectorEnv(num_envs={self.num_envs}, observation={self.observation_mode!r}, "
            f"action={self.action_mode!r}, batch_physics={self.batch_physics})"
        )
