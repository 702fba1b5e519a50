"""The Gymnasium environment :class:`KiteTowEnv` (``kitetow/KiteTow-v0``) on the kernels of
:mod:`kitetow.env.kernels` and the options of :mod:`kitetow.env.setup`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow._rng import kernel_stream, seed_states
from kitetow.config import Config
from kitetow.env.kernels import (
    env_step,
    reset_result,
)
from kitetow.env.setup import (
    EnvSetup,
)
from kitetow.env.spaces import (
    C_ALPHA,
    C_PSI,
    N_CTRL,
    N_V,
    V_OBS,
    V_PENALTY,
    V_REWARD,
    Obs,
)
from kitetow.physics.decision import reset_state
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    P_R,
    RUNNING,
    S_KX,
    S_KY,
    S_KZ,
    S_T,
    S_VX,
    S_VY,
    TIME_LIMIT,
)
from kitetow.physics.params import PhysicsBundle
from kitetow.rl.spaces import ObservationSpace
from kitetow.wind import WindSource


class KiteTowEnv(gym.Env[Obs, Any]):
    r"""A kite on a tether of length R towing a vehicle over the ground through the wind.

    ## Description

    The model of Orzan et al., "Optimizing Airborne Wind Energy with Reinforcement Learning"
    (``docs/physics.md``, spec section 1): a point-mass kite with lift and drag from a table of
    attack angles, on an inextensible tether of length R = 50 m, pulls a vehicle of mass 40 kg
    that slides on the ground with Coulomb friction (mu = 0.4). The wind is any
    :class:`~kitetow.wind.base.WindSource` (constant 12 m/s along +x by default; log profiles,
    noise, or gridded turbulent flows). Every step the agent changes the attack angle alpha and
    the bank angle psi by one grid step or keeps them; they then stay fixed for one decision
    interval of 0.25 s (250 physics steps of 1 ms). The goal is to tow the vehicle as far as
    possible along +x (the reward direction) without crashing the kite.

    ## Action Space

    ``Discrete(9)``: a = 3 (A_alpha + 1) + (A_psi + 1) with A_alpha, A_psi in {-1, 0, +1}.
    A_alpha moves alpha by one entry of the aero table (2 deg), A_psi moves psi by one bank step
    (3 deg); moves past the end of a grid are no-ops for that component (spec 3.2).
    ``action="box"``: ``Box([alpha_min, psi_min], [alpha_max, psi_max], (2,), float32)``,
    continuous (alpha, psi) targets [rad], clipped to that range and, with ``rate_limit``
    (default), to one grid step per decision from the applied angles; CL and CD are
    interpolated linearly in alpha (:func:`box_controls`).

    | Num | A_alpha | A_psi | Num | A_alpha | A_psi | Num | A_alpha | A_psi |
    |-----|---------|-------|-----|---------|-------|-----|---------|-------|
    | 0   | -1      | -1    | 3   | 0       | -1    | 6   | +1      | -1    |
    | 1   | -1      | 0     | 4   | 0       | 0     | 7   | +1      | 0     |
    | 2   | -1      | +1    | 5   | 0       | +1    | 8   | +1      | +1    |

    ## Observation Space

    ``observation="discrete"`` (default, the paper's): ``Discrete(792)``, the flat index
    s = i_beta + n_beta (i_psi + n_psi i_alpha) of :mod:`kitetow.rl.spaces` with

    | Index   | Observation                                                  | Values       |
    |---------|--------------------------------------------------------------|--------------|
    | i_alpha | attack-angle index, alpha = 6, 8, ..., 20 deg                | 0 .. 7       |
    | i_psi   | bank-angle index, psi = -15, -12, ..., 15 deg                | 0 .. 10      |
    | i_beta  | bin of beta = arcsin(v_rel,z / abs(v_rel)), edges -90:20:90 deg | 0 .. 8    |

    (sizes follow the configuration: n_alpha x n_psi x n_beta). beta is that of the last
    physics step of the interval; at reset beta = 0 (system at rest).

    ``observation="box"``: ``Box(low, high, (n,), float32)`` of the ``features`` in order
    (default ``("alpha", "psi", "beta")``), all finite; R = tether length, V = ``speed_bound``,
    T = episode duration, h = physics step:

    | Name        | Observation                                   | Min       | Max      | Unit |
    |-------------|-----------------------------------------------|-----------|----------|------|
    | alpha       | attack angle                                  | alpha_min | alpha_max| rad  |
    | psi         | bank angle                                    | psi_min   | psi_max  | rad  |
    | beta        | relative-wind angle, last physics step        | -pi/2     | pi/2     | rad  |
    | kite_height | kite height z_k                               | -R        | R        | m    |
    | kite_x_rel  | kite x - vehicle x                            | -R        | R        | m    |
    | kite_y_rel  | kite y - vehicle y                            | -R        | R        | m    |
    | kite_vx     | kite velocity x (clipped)                     | -V        | V        | m/s  |
    | kite_vy     | kite velocity y (clipped)                     | -V        | V        | m/s  |
    | kite_vz     | kite velocity z (clipped)                     | -V        | V        | m/s  |
    | vehicle_vx  | vehicle velocity x (clipped)                  | -V        | V        | m/s  |
    | vehicle_vy  | vehicle velocity y (clipped)                  | -V        | V        | m/s  |
    | time        | episode time                                  | 0         | T + h    | s    |

    ## Rewards

    The registered reward ``config.reward.name`` (:mod:`kitetow.rl.rewards`), in metres. The
    default, the paper's code, is

    r = f(z_k) (v_v(t_end) . e) h (n + 1),  f = 0.5 if z_k(t_end) <= 10 m else 1,

    with e the unit vector of the reward direction (+x), v_v the vehicle velocity at the end of
    the interval, h = 1 ms and n the physics steps of the interval (h (n + 1) = 0.251 s for a full
    one). At a crash (z_k <= 1 m) or a non-finite state the crash penalty is added to the last
    reward: -1000 if the episode time t <= 200 s, else 0 (``reward.penalty_schedule = "linear"``:
    -1000 (1 - t / 200 s) for t < 200 s). A non-finite interval reward counts as 0. ``info``
    carries the two terms: ``reward_decision`` and ``reward_crash``.

    ## Starting State

    System at rest, vehicle at (x0, y0, 0) with x0 ~ U[0, 100) m and y0 ~ U[-20, 20) m, tether
    at polar angle theta0 = 60 deg from the vertical in the x-z plane, alpha0 = 20 deg and
    psi0 = 0 deg (``config.initial``; ``"random"`` draws them uniformly from the grids), and, if
    the wind has one, a flow-time offset drawn uniformly in [0, ``wind.time_offset_range``).
    The draws come from a uint64[4] kernel stream seeded from ``self.np_random`` at every reset
    (:func:`kernel_stream`), in the trainer's order (:func:`kitetow.rl.episode.reset_env`); the
    same stream then feeds stochastic winds during the episode. ``reset(options=...)`` overrides
    ``x0`` [m], ``y0`` [m], ``alpha0_deg`` / ``psi0_deg`` (a grid value or ``"random"``) and
    ``wind_time_offset`` [s].

    ## Episode End

    1. Termination: the kite height z_k <= ``episode.crash_height`` (1 m), ``info["status"]``
       ``"crashed"``.
    2. Termination: a non-finite position or velocity (numerical blow-up), status
       ``"nonfinite"``.
    3. Truncation: the episode duration T (350 s) is reached, status ``"time_limit"``. The time
       limit is the kernel's, as in the trainer: a full episode has T / 0.25 s + 1 = 1401 steps,
       the last one integrating a single physics step. No ``TimeLimit`` wrapper is registered.

    Crash takes precedence over the time limit. Stepping after the end raises
    :class:`gymnasium.error.ResetNeeded`.

    ``info`` of every step: ``reward_decision``, ``reward_crash`` [m], ``status``, ``time`` [s],
    ``vehicle_x``, ``vehicle_y`` [m], ``vehicle_dx``, ``vehicle_dy`` (displacement during the
    step) [m], ``distance`` (x_v - x0) [m], ``vehicle_vx``, ``vehicle_vy`` [m/s], ``kite_height``
    [m], ``beta``, ``alpha``, ``psi`` [rad], ``traction_power`` (mean T e_r,h . v_v over the step)
    [W], ``physics_steps`` [-]. ``reset`` returns ``status``, ``time``, ``vehicle_x``,
    ``vehicle_y``, ``x0``, ``y0``, ``distance``, ``vehicle_vx``, ``vehicle_vy``,
    ``kite_height``, ``beta``, ``alpha``, ``psi`` and ``wind_time_offset`` [s].

    ## Arguments

    | Parameter   | Type                   | Default      | Description                              |
    |-------------|------------------------|--------------|------------------------------------------|
    | config      | Config or None         | ``Config()`` | physics, grids, reward, start (the paper's) |
    | observation | str                    | "discrete"   | "discrete" (Discrete(792)) or "box"      |
    | features    | sequence of str / None | None         | Box features (names above); box only     |
    | action      | str                    | "discrete"   | "discrete" (Discrete(9)) or "box" (targets) |
    | rate_limit  | bool                   | True         | box actions: one grid step per decision at most |
    | wind        | WindSource or None     | None         | wind; default ``make_wind(config.wind)`` |
    | duration    | float or None          | None         | episode length [s]; default ``config.episode.duration`` |
    | speed_bound | float                  | 100.0        | V, clip bound of the Box velocities [m/s] |
    | render_mode | str or None            | None         | None or "rgb_array" (matplotlib)         |

    ``gym.make("kitetow/KiteTow-v0", observation="box", features=("alpha", "psi", "beta",
    "kite_height"))`` passes them through.

    ## Version History

    * v0: initial version. Physics of spec 1 with the faithful defaults of run ``norail_final2``;
      rewards and observation index shared with the compiled trainer; Box observation mode;
      reward terms in ``info``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        config: Config | None = None,
        *,
        observation: str = "discrete",
        features: Sequence[str] | None = None,
        action: str = "discrete",
        rate_limit: bool = True,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 100.0,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode = {render_mode!r}: must be None or one of "
                f"{self.metadata['render_modes']}"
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
        self.render_mode = render_mode
        self.observation_mode = observation
        self.action_mode = action
        self._config = setup.config
        self._wind = setup.wind
        self._phys: PhysicsBundle = setup.phys
        self._space = setup.space
        self.duration = setup.duration
        #: Steps of a full episode (T / dt_dec + 1; the last one integrates one physics step).
        self.max_decisions = setup.max_decisions
        self.metadata = {**self.metadata, "render_fps": 1.0 / setup.decision_interval}
        self.speed_bound = setup.speed_bound
        self.action_space: spaces.Space[Any] = setup.action_space
        self.observation_space: spaces.Space[Any] = setup.observation_space
        self._discrete = observation == "discrete"
        self.features = setup.features

        self._s = np.zeros(N_STATE)
        self._ctrl = np.zeros(N_CTRL)
        self._act = np.zeros(2)
        self._out = np.zeros(N_OUT)
        self._res = np.zeros(N_V)
        self._feat = np.zeros(len(self.features))
        self._wrng = seed_states(0, 1)[0].copy()
        self._wdata = tuple(self._wind.data)
        self._x0 = 0.0
        self._y0 = 0.0
        self._needs_reset = True
        self._fig: Any = None
        self._artists: dict[str, Any] = {}
        self._bind_kernels()

    # ------------------------------------------------------------------ construction helpers
    def _step_args(self, s: np.ndarray, out: np.ndarray, wrng: np.ndarray) -> tuple[Any, ...]:
        """The arguments of :func:`env_step` for state ``s`` (action in ``self._act``)."""
        st = self._setup
        return (
            s, self._ctrl, self._act, st.ap, st.phys, self._integrator, self._wind.kernel,
            self._wdata, wrng, out, st.task, st.fb, self._feat, self._res,
        )  # fmt: skip

    def _bind_kernels(self) -> None:
        """Look up the compiled functions (after construction and after unpickling)."""
        self._integrator = self._setup.bundles.step
        # Compile (or load from the cache) and warm up on scratch arrays, then take the fast
        # entry point for exactly these argument types.
        s = np.zeros(N_STATE)
        reset_state(s, self._phys.p, 0.0, 0.0, self._config.initial.theta0_rad, 0.0, 0, 0, 0.0)
        ctrl, act = self._ctrl.copy(), self._act.copy()
        scratch = self._step_args(s, np.zeros(N_OUT), seed_states(0, 1)[0].copy())
        self._act[:] = (4.0, 0.0) if self._setup.action == "discrete" else (0.0, 0.0)
        env_step(*scratch)
        self._ctrl[:], self._act[:] = ctrl, act
        self._step_call = fast_entry(env_step, scratch)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("_integrator", "_step_call", "_fig", "_artists"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._fig = None
        self._artists = {}
        self._bind_kernels()

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> Config:
        """The configuration the environment was built from."""
        return self._config

    @property
    def wind(self) -> WindSource:
        """The wind source."""
        return self._wind

    @property
    def physics(self) -> PhysicsBundle:
        """The packed kernel arrays (parameters, aero table, grids)."""
        return self._phys

    @property
    def discretisation(self) -> ObservationSpace:
        """Sizes and beta edges of the paper's discrete observation (:mod:`kitetow.rl.spaces`)."""
        return self._space

    @property
    def setup(self) -> EnvSetup:
        """The validated options and packed arrays (shared with the vector environment)."""
        return self._setup

    @property
    def state(self) -> NDArray[np.float64]:
        """A copy of the physics state vector (``S_*`` of :mod:`kitetow.physics.layout`)."""
        return self._s.copy()

    @property
    def controls(self) -> NDArray[np.float64]:
        """A copy of the applied (alpha, psi) [rad] (continuous with ``action="box"``)."""
        return self._ctrl.copy()

    # ------------------------------------------------------------------ Gymnasium API
    def _observation(self) -> Obs:
        if self._discrete:
            return int(self._res[V_OBS])
        return self._feat.astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        """Start an episode; see the class docstring (Starting State) for ``options``."""
        super().reset(seed=seed)
        self._wrng[:] = kernel_stream(self.np_random)
        x0, y0 = self._setup.start_episode(self._s, self._wrng, options)
        st = self._setup
        reset_result(self._s, self._ctrl, x0, y0, st.phys, st.task, st.fb, self._feat, self._res)
        self._x0 = x0
        self._y0 = y0
        self._needs_reset = False
        return self._observation(), EnvSetup.reset_info(self._res.tolist())

    def step(self, action: Any) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` and integrate one decision interval (0.25 s).

        Discrete: an integer in 0..8. Box: (alpha, psi) targets [rad] (clipped to the space).
        """
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "call reset() before step() (the episode has not started or has ended)"
            )
        self._setup.action_vector(action, self._act)
        st = self._setup
        status = self._step_call(
            self._s, self._ctrl, self._act, st.ap, st.phys, self._integrator, self._wind.kernel,
            self._wdata, self._wrng, self._out, st.task, st.fb, self._feat, self._res,
        )  # fmt: skip
        v = self._res.tolist()
        terminated = status in (CRASHED, NONFINITE)
        truncated = status == TIME_LIMIT
        if status != RUNNING:
            self._needs_reset = True
        obs = self._observation()
        info = EnvSetup.step_info(v, status, self._x0)
        return obs, v[V_REWARD] + v[V_PENALTY], terminated, truncated, info

    # ------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (H, W, 3) of the side (x-z) and top (x-y) views, or None without a mode."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; create the env with "
                'render_mode="rgb_array" (e.g. gym.make("kitetow/KiteTow-v0", '
                'render_mode="rgb_array"))'
            )
            return None
        try:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as err:  # pragma: no cover - matplotlib is a core dependency
            raise gym.error.DependencyNotInstalled(
                'matplotlib is not installed, run `pip install "matplotlib>=3.8"`'
            ) from err
        r = float(self._phys.p[P_R])
        if self._fig is None:
            fig = Figure(figsize=(8.0, 3.2), dpi=80)
            FigureCanvasAgg(fig)
            ax_side, ax_top = fig.subplots(1, 2)
            for ax, ylabel in ((ax_side, "z [m]"), (ax_top, "y [m]")):
                ax.set_xlabel("x [m]")
                ax.set_ylabel(ylabel)
                ax.set_aspect("equal")
            ax_side.axhline(0.0, color="0.4", lw=1.0)
            self._artists = {
                "ax_side": ax_side,
                "ax_top": ax_top,
                "tether_side": ax_side.plot([], [], color="0.3", lw=1.0)[0],
                "tether_top": ax_top.plot([], [], color="0.3", lw=1.0)[0],
                "vehicle_side": ax_side.plot([], [], "s", color="tab:blue", ms=8)[0],
                "vehicle_top": ax_top.plot([], [], "s", color="tab:blue", ms=8)[0],
                "kite_side": ax_side.plot([], [], "^", color="tab:red", ms=9)[0],
                "kite_top": ax_top.plot([], [], "^", color="tab:red", ms=9)[0],
                "title": fig.suptitle(""),
            }
            fig.tight_layout()
            self._fig = fig
        s = self._s
        kx, ky, kz = float(s[S_KX]), float(s[S_KY]), float(s[S_KZ])
        vx, vy = float(s[S_VX]), float(s[S_VY])
        art = self._artists
        art["tether_side"].set_data([vx, kx], [0.0, kz])
        art["tether_top"].set_data([vx, kx], [vy, ky])
        art["vehicle_side"].set_data([vx], [0.0])
        art["vehicle_top"].set_data([vx], [vy])
        art["kite_side"].set_data([kx], [kz])
        art["kite_top"].set_data([kx], [ky])
        art["ax_side"].set_xlim(vx - 1.2 * r, vx + 1.2 * r)
        art["ax_side"].set_ylim(-0.1 * r, 1.1 * r)
        art["ax_top"].set_xlim(vx - 1.2 * r, vx + 1.2 * r)
        art["ax_top"].set_ylim(vy - 1.2 * r, vy + 1.2 * r)
        alpha_deg = math.degrees(float(self._ctrl[C_ALPHA]))
        psi_deg = math.degrees(float(self._ctrl[C_PSI]))
        art["title"].set_text(
            f"t = {float(s[S_T]):.2f} s   x_v - x0 = {vx - self._x0:.1f} m   "
            f"alpha = {alpha_deg:.0f} deg   psi = {psi_deg:.0f} deg"
        )
        canvas = self._fig.canvas
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the render figure."""
        self._fig = None
        self._artists = {}
