"""The Gymnasium environment ``kitetow/KitePump-v0``: a pumping ground station generating power.

A thin shell over the compiled pumping kernels (:mod:`kitetow.physics.pump`): every step is one
compiled call (:func:`~kitetow.physics.pump.pump_decision`, through its fast entry point)
integrating one decision interval; the observation is read from the state array.

>>> import gymnasium as gym
>>> import kitetow  # registers the id
>>> env = gym.make("kitetow/KitePump-v0")
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow._rng import seed_states
from kitetow.config import Config, PumpConfig
from kitetow.physics.layout import CRASHED, NONFINITE, RUNNING, STATUS_NAMES, TIME_LIMIT
from kitetow.physics.pump import (
    N_PUMP_ACTIONS,
    N_PUMP_OUT,
    N_PUMP_STATE,
    PO_BETA,
    PO_ENERGY,
    PO_N_STEPS,
    PO_T_MAX,
    Q_IALPHA,
    Q_IPSI,
    Q_KVX,
    Q_KVY,
    Q_KVZ,
    Q_KX,
    Q_KY,
    Q_KZ,
    Q_L,
    Q_T,
    Q_TENSION,
    Q_VR,
    Q_WORK,
    PumpArrays,
    get_pump_integrator,
    pack_pump,
    pump_decision,
    pump_reset,
)
from kitetow.wind import make_wind
from kitetow.wind.base import WindSource

#: Names of the Box observation's entries, in order.
PUMP_FEATURES: tuple[str, ...] = (
    "kite_x", "kite_y", "kite_z", "kite_vx", "kite_vy", "kite_vz", "tether_length",
    "reel_speed", "tension", "alpha", "psi", "beta",
)  # fmt: skip


def _grid_index(grid: tuple[float, ...], value: float | str, rng: np.random.Generator) -> int:
    if value == "random":
        return int(rng.integers(len(grid)))
    return int(np.argmin(np.abs(np.asarray(grid) - float(value))))


class KitePumpEnv(gym.Env[NDArray[np.float32], Any]):
    r"""A kite on a winch at the origin generating power by pumping (reel out, reel in).

    ## Description

    The towing model's kite (1 kg, 5 m^2, the paper's C_L/C_D table, bank angle, gravity, any
    wind source) on a straight inextensible tether whose length L(t) the winch sets: the reel
    speed v_r follows the commanded speed with a first-order lag (``pump.time_constant``),
    bounded by ``pump.max_reel_speed``, and stops at ``pump.min_length`` / ``max_length``
    (``docs/physics.md``, "Pumping ground station"). Reeling out under tension generates
    energy T v_r; reeling in costs it. The goal is the largest net energy.

    ## Action Space

    ``Discrete(27)``: a = 9 reel + steer. ``steer`` in 0..8 is the towing action (alpha and
    psi each moved by one grid step or kept, ``kitetow/KiteTow-v0``); ``reel`` is 0 reel in
    (command -``pump.reel_in_speed``), 1 hold (0), 2 reel out (+``pump.reel_out_speed``).

    ## Observation Space

    ``Box(low, high, (12,), float32)``: :data:`PUMP_FEATURES` = kite position [m] (the winch
    at the origin; bounds +-L_max), kite velocity [m/s] (clipped to +-``speed_bound``), tether
    length L [m], reel speed v_r [m/s], tension of the last physics step [N] (clipped to
    +-``tension_bound``), alpha, psi [rad], beta of the last step [rad].

    ## Rewards

    The reel energy of the decision, int T v_r dt over its physics steps [J], divided by
    ``pump.reward_scale`` (1000 J: rewards in kJ). No crash penalty: a crash ends the episode
    and with it the energy still to be generated. ``info["energy"]`` is the energy in J.

    ## Starting State

    At rest, tether of length ``pump.initial_length`` at the polar angle
    ``initial.theta0_deg`` and azimuth ``initial.phi0_deg``, reel stopped, alpha0/psi0 from
    ``config.initial`` (grid values or ``"random"``), a wind time offset drawn uniformly in
    [0, ``wind.time_offset_range``). Draws and the wind's random stream come from
    ``self.np_random``.

    ## Episode End

    Termination: kite height <= ``episode.crash_height`` (status ``"crashed"``) or a
    non-finite state (``"nonfinite"``). Truncation: ``pump.duration`` reached
    (``"time_limit"``; a full episode has duration / 0.25 s + 1 steps, the last of one physics
    step, as the towing environment).

    ``info``: ``status``, ``time`` [s], ``energy`` (of the step) [J], ``reel_work`` (of the
    episode) [J], ``mean_power`` (of the step) [W], ``peak_tension`` (of the step) [N],
    ``tether_length`` [m], ``reel_speed`` [m/s], ``kite_height`` [m].

    ## Arguments

    ``config`` (Config, default ``Config()``, its ``[pump]`` section or the defaults),
    ``wind`` (WindSource, default ``make_wind(config.wind)``), ``duration`` [s] (default
    ``pump.duration``), ``speed_bound`` [m/s] (300), ``tension_bound`` [N] (1e6).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        config: Config | None = None,
        *,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 300.0,
        tension_bound: float = 1e6,
    ) -> None:
        for name, value in (("speed_bound", speed_bound), ("tension_bound", tension_bound)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration = {duration!r}: expected a finite number of seconds > 0")
        self._config = config or Config()
        self._pc: PumpConfig = self._config.pump or PumpConfig()
        self._wind = wind or make_wind(self._config.wind)
        self._pa: PumpArrays = pack_pump(self._config, duration)
        self.duration = self._pc.duration if duration is None else duration
        self.speed_bound = float(speed_bound)
        self.tension_bound = float(tension_bound)
        self.action_space: spaces.Space[Any] = spaces.Discrete(N_PUMP_ACTIONS)
        lmax, v, tb = self._pc.max_length, self.speed_bound, self.tension_bound
        pa = self._pa
        low = [-lmax, -lmax, -lmax, -v, -v, -v, self._pc.min_length, -self._pc.max_reel_speed]
        high = [lmax, lmax, lmax, v, v, v, lmax, self._pc.max_reel_speed]
        low += [-tb, float(pa.alpha.min()), float(pa.psi.min()), -math.pi / 2]
        high += [tb, float(pa.alpha.max()), float(pa.psi.max()), math.pi / 2]
        self._low = np.asarray(low, dtype=np.float32)
        self._high = np.asarray(high, dtype=np.float32)
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float32)
        self._s = np.zeros(N_PUMP_STATE)
        self._out = np.zeros(N_PUMP_OUT)
        self._wrng = seed_states(0, 1)[0].copy()
        self._wdata = tuple(self._wind.data)
        self._needs_reset = True
        self._bind_kernels()

    def _bind_kernels(self) -> None:
        """Compile (or load) :func:`pump_decision` for this wind and scheme; its entry point."""
        self._step = get_pump_integrator(self._config.integrator.scheme)
        s = np.zeros(N_PUMP_STATE)
        pump_reset(s, self._pc.initial_length, self._config.initial.theta0_rad, 0.0, 0, 0, 0.0)
        args = self._args(s, np.zeros(N_PUMP_OUT), seed_states(0, 1)[0].copy(), 4)
        pump_decision(*args)
        self._call = fast_entry(pump_decision, args)

    def _args(self, s: np.ndarray, out: np.ndarray, wrng: np.ndarray, a: int) -> tuple[Any, ...]:
        pa = self._pa
        return (
            s, pa.pp, pa.cl, pa.cd, pa.psi, a, self._step, self._wind.kernel, self._wdata, wrng,
            out,
        )  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in ("_step", "_call"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_kernels()

    @property
    def config(self) -> Config:
        """The configuration the environment was built from."""
        return self._config

    @property
    def arrays(self) -> PumpArrays:
        """The packed kernel parameters and tables."""
        return self._pa

    @property
    def state(self) -> NDArray[np.float64]:
        """A copy of the physics state (``Q_*`` of :mod:`kitetow.physics.pump`)."""
        return self._s.copy()

    def _observation(self, beta: float) -> NDArray[np.float32]:
        s, pa = self._s, self._pa
        v = (
            s[Q_KX], s[Q_KY], s[Q_KZ], s[Q_KVX], s[Q_KVY], s[Q_KVZ], s[Q_L], s[Q_VR],
            s[Q_TENSION], pa.alpha[int(s[Q_IALPHA])], pa.psi[int(s[Q_IPSI])], beta,
        )  # fmt: skip
        obs = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0)
        return np.clip(obs, self._low, self._high).astype(np.float32)

    def _info(self, status: int) -> dict[str, Any]:
        s, out = self._s, self._out
        n = out[PO_N_STEPS]
        return {
            "status": STATUS_NAMES[status],
            "time": float(s[Q_T]),
            "energy": float(out[PO_ENERGY]),
            "reel_work": float(s[Q_WORK]),
            "mean_power": float(out[PO_ENERGY] / (n * self._pa.pp.dt)) if n > 0 else 0.0,
            "peak_tension": float(out[PO_T_MAX]),
            "tether_length": float(s[Q_L]),
            "reel_speed": float(s[Q_VR]),
            "kite_height": float(s[Q_KZ]),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode at rest (class docstring, Starting State)."""
        super().reset(seed=seed)
        entropy = self.np_random.integers(0, 2**32, size=4, dtype=np.uint64).tolist()
        self._wrng[:] = seed_states(np.random.SeedSequence(entropy), 1)[0]
        ini, cfg = self._config.initial, self._config
        ia = _grid_index(cfg.aero.alpha_deg, ini.alpha0_deg, self.np_random)
        ip = _grid_index(cfg.control.psi_deg, ini.psi0_deg, self.np_random)
        t_range = float(self._wind.time_offset_range)
        t0 = float(self.np_random.uniform(0.0, t_range)) if t_range > 0 else 0.0
        pump_reset(self._s, self._pc.initial_length, ini.theta0_rad, ini.phi0_rad, ia, ip, t0)
        self._out[:] = 0.0
        self._needs_reset = False
        return self._observation(0.0), self._info(RUNNING)

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (0..26) and integrate one decision interval."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step() (the episode has ended)")
        if not self.action_space.contains(action):
            raise ValueError(f"action = {action!r}: expected an integer in 0..{N_PUMP_ACTIONS - 1}")
        pa = self._pa
        status = self._call(
            self._s, pa.pp, pa.cl, pa.cd, pa.psi, int(action), self._step, self._wind.kernel,
            self._wdata, self._wrng, self._out,
        )  # fmt: skip
        terminated = status in (CRASHED, NONFINITE)
        truncated = status == TIME_LIMIT
        if status != RUNNING:
            self._needs_reset = True
        energy = float(self._out[PO_ENERGY])
        reward = energy / self._pc.reward_scale if math.isfinite(energy) else 0.0
        return (
            self._observation(float(self._out[PO_BETA])),
            reward,
            terminated,
            truncated,
            self._info(status),
        )
