"""The Gymnasium environment ``kitetow/KitePump-v0``: a pumping ground station generating power.

A thin shell over the compiled pumping kernels (:mod:`kitetow.physics.pump`): every step is one
compiled call (:func:`pump_env_step`, through its fast entry point) of the pumping decision
(:func:`~kitetow.physics.pump.pump_decision`) that also writes the observation, the reward and
the info values into a result vector (``PV_*``); the vector environment
(:class:`kitetow.vector_env.KitePumpVectorEnv`) calls the same kernels for N environments.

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

from kitetow._jit import fast_entry, njit, njit_callee
from kitetow._rng import kernel_stream, seed_states
from kitetow.config import Config, PumpConfig
from kitetow.physics.decision import max_spacing
from kitetow.physics.layout import CRASHED, NONFINITE, RUNNING, STATUS_NAMES, TIME_LIMIT
from kitetow.physics.pump import (
    N_PUMP_ACTIONS,
    N_PUMP_OUT,
    N_PUMP_STATE,
    PO_BETA,
    PO_ENERGY,
    PO_N_STEPS,
    PO_T_MAX,
    Q_ALPHA,
    Q_IALPHA,
    Q_IPSI,
    Q_KVX,
    Q_KVY,
    Q_KVZ,
    Q_KX,
    Q_KY,
    Q_KZ,
    Q_L,
    Q_PSI,
    Q_T,
    Q_TENSION,
    Q_VC,
    Q_VR,
    Q_WORK,
    PumpArrays,
    get_pump_integrator,
    pack_pump,
    pump_decision,
    pump_decision_box,
    pump_reset,
    reel_class,
)
from kitetow.rl.pump_trainer import (
    G_PHASE,
    N_G,
    aim_error,
    guidance_params,
    pump_reward,
    reset_guidance,
    update_guidance,
)
from kitetow.wind import make_wind
from kitetow.wind.base import WindSource

#: Names of the Box observation's entries, in order.
PUMP_FEATURES: tuple[str, ...] = (
    "kite_x", "kite_y", "kite_z", "kite_vx", "kite_vy", "kite_vz", "tether_length",
    "reel_speed", "tension", "alpha", "psi", "beta", "aim_error", "guidance_phase",
)  # fmt: skip


N_PUMP_OBS = len(PUMP_FEATURES)

# ----------------------------------------------------------------------------- task vector
# The reward's constants, shared by every step (float64 entries).
TK_SCALE = 0  # reel energy per unit of reward, pump.reward_scale [J]
TK_KAPPA = 1  # value of the tether paid out, pump.tether_value [J/m]
TK_PENALTY = 2  # subtracted from the reward of a crashed step, pump.crash_penalty [reward units]
N_TK = 3

# ----------------------------------------------------------------------------- action parameters
# How a step reads its action vector ``act`` (float64[3]; float64 entries).
PA_BOX = 0  # 1: act = (alpha [rad], psi [rad], reel command [m/s]) targets; 0: act[0] = 0..26
PA_MAX_DALPHA = 1  # largest change of alpha per decision of a Box command [rad]; inf: none
PA_MAX_DPSI = 2  # largest change of psi per decision of a Box command [rad]; inf: none
N_PA = 3

#: The action modes of :class:`KitePumpEnv` (``action=``).
PUMP_ACTIONS: tuple[str, ...] = ("discrete", "box")

# ----------------------------------------------------------------------------- result vector
# What a step or a reset reports (float64 entries): the observation (clipped, NaN -> 0), the
# reward and the info values. Entries 0..N_PUMP_OBS-1 are the observation.
PV_REWARD = N_PUMP_OBS  # (E - kappa dL) / scale, less the crash penalty [kJ by default]
PV_ENERGY = N_PUMP_OBS + 1  # reel energy of the decision [J]
PV_MEAN_POWER = N_PUMP_OBS + 2  # mean reel power of the decision [W]
PV_PEAK_TENSION = N_PUMP_OBS + 3  # peak tension of the decision [N]
PV_TIME = N_PUMP_OBS + 4  # time since the start of the episode [s]
PV_WORK = N_PUMP_OBS + 5  # reel work of the episode [J]
PV_LENGTH = N_PUMP_OBS + 6  # tether length [m]
PV_REEL_SPEED = N_PUMP_OBS + 7  # reel speed [m/s]
PV_HEIGHT = N_PUMP_OBS + 8  # kite height [m]
N_PV = N_PUMP_OBS + 9

#: The float ``info`` keys of a step and of a reset (the same keys) and their ``PV_*`` entry;
#: ``info["status"]`` is the one non-float key.
PUMP_INFO_FLOATS: tuple[tuple[str, int], ...] = (
    ("time", PV_TIME), ("energy", PV_ENERGY), ("reel_work", PV_WORK),
    ("mean_power", PV_MEAN_POWER), ("peak_tension", PV_PEAK_TENSION),
    ("tether_length", PV_LENGTH), ("reel_speed", PV_REEL_SPEED), ("kite_height", PV_HEIGHT),
)  # fmt: skip


@njit
def pump_result(
    s: np.ndarray,
    g: np.ndarray,
    gp: np.ndarray,
    pp: Any,
    out: np.ndarray,
    beta: float,
    dl: float,
    failed: bool,
    low: np.ndarray,
    high: np.ndarray,
    tk: np.ndarray,
    res: np.ndarray,
) -> None:
    """Write the observation (:data:`PUMP_FEATURES`, NaN -> 0, clipped to [low, high]; alpha
    and psi are the applied angles ``s[Q_ALPHA]``, ``s[Q_PSI]``), the reward and the info
    values of the state ``s``, the guidance ``g`` (``G_*`` of
    :mod:`kitetow.rl.pump_trainer`, parameters ``gp``) and the decision output ``out`` into
    ``res`` (``PV_*``); ``beta`` [rad], ``dl`` the tether paid out in the decision [m],
    ``failed`` whether it crashed. The reward is the SARSA trainer's:
    :func:`~kitetow.rl.pump_trainer.pump_reward` of the task vector ``tk`` (``TK_*``), less
    ``tk[TK_PENALTY]`` if ``failed``."""
    recovering = g[G_PHASE] == 1.0
    res[0], res[1], res[2] = s[Q_KX], s[Q_KY], s[Q_KZ]
    res[3], res[4], res[5] = s[Q_KVX], s[Q_KVY], s[Q_KVZ]
    res[6], res[7], res[8] = s[Q_L], s[Q_VR], s[Q_TENSION]
    res[9], res[10], res[11] = s[Q_ALPHA], s[Q_PSI], beta
    res[12], res[13] = aim_error(s, g, gp, recovering), g[G_PHASE]
    for j in range(N_PUMP_OBS):
        v = res[j]
        if v != v:
            v = 0.0
        res[j] = min(max(v, low[j]), high[j])
    energy = out[PO_ENERGY]
    r = pump_reward(energy, dl, tk[TK_KAPPA], tk[TK_SCALE])
    res[PV_REWARD] = r - tk[TK_PENALTY] if failed else r
    res[PV_ENERGY] = energy
    n = out[PO_N_STEPS]
    res[PV_MEAN_POWER] = energy / (n * pp.dt) if n > 0 else 0.0
    res[PV_PEAK_TENSION] = out[PO_T_MAX]
    res[PV_TIME] = s[Q_T]
    res[PV_WORK] = s[Q_WORK]
    res[PV_LENGTH] = s[Q_L]
    res[PV_REEL_SPEED] = s[Q_VR]
    res[PV_HEIGHT] = s[Q_KZ]


@njit_callee
def grid_angles(s: np.ndarray, alpha: np.ndarray, psi: np.ndarray) -> None:
    """Set the applied angles ``s[Q_ALPHA]``, ``s[Q_PSI]`` [rad] to the grid values of the
    state's indices (an episode's start)."""
    s[Q_ALPHA] = alpha[int(s[Q_IALPHA])]
    s[Q_PSI] = psi[int(s[Q_IPSI])]


@njit
def pump_env_step(
    s: np.ndarray,
    g: np.ndarray,
    pp: Any,
    cl: np.ndarray,
    cd: np.ndarray,
    alpha: np.ndarray,
    psi: np.ndarray,
    act: np.ndarray,
    ap: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
    gp: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    tk: np.ndarray,
    res: np.ndarray,
) -> int:
    """One step of the environment, then :func:`pump_result`; returns the status code.

    Discrete (``ap[PA_BOX] == 0``): :func:`~kitetow.physics.pump.pump_decision` with the action
    ``act[0]`` (0..26), the applied angles set from the tables, and the guidance update of its
    reel action (:func:`~kitetow.rl.pump_trainer.update_guidance`, as in the SARSA trainer).
    Box: :func:`~kitetow.physics.pump.pump_decision_box` with the targets ``act`` = (alpha
    [rad], psi [rad], reel command [m/s]) and the rate limits ``ap[PA_MAX_DALPHA]``,
    ``ap[PA_MAX_DPSI]``; the guidance follows the sign of the (clipped) reel command
    (:func:`~kitetow.physics.pump.reel_class`).
    """
    l_before = s[Q_L]
    if ap[PA_BOX] != 0.0:
        status = pump_decision_box(
            s, pp, alpha, cl, cd, psi, act[0], act[1], act[2], ap[PA_MAX_DALPHA],
            ap[PA_MAX_DPSI], step, wind, wdata, wrng, out,
        )  # fmt: skip
        reel = reel_class(s[Q_VC])
    else:
        action = int(act[0])
        status = pump_decision(s, pp, cl, cd, psi, action, step, wind, wdata, wrng, out)
        grid_angles(s, alpha, psi)
        reel = action // 9
    update_guidance(s, g, gp, reel)
    failed = status in (CRASHED, NONFINITE)
    pump_result(s, g, gp, pp, out, out[PO_BETA], s[Q_L] - l_before, failed, low, high, tk,
                res)  # fmt: skip
    return status


@njit
def pump_env_reset(
    s: np.ndarray,
    g: np.ndarray,
    pp: Any,
    alpha: np.ndarray,
    psi: np.ndarray,
    start: np.ndarray,
    i_alpha: int,
    i_psi: int,
    wind_t0: float,
    out: np.ndarray,
    gp: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    tk: np.ndarray,
    res: np.ndarray,
) -> None:
    """Start an episode (:func:`~kitetow.physics.pump.pump_reset`; ``start`` = (L0 [m],
    theta0, phi0 [rad])) with the drawn control indices and flow-time offset [s] and the
    guidance's start; zero the decision output and write the reset's results (beta 0) into
    ``res``."""
    pump_reset(s, start[0], start[1], start[2], i_alpha, i_psi, wind_t0)
    grid_angles(s, alpha, psi)
    reset_guidance(g)
    out[:] = 0.0
    pump_result(s, g, gp, pp, out, 0.0, 0.0, False, low, high, tk, res)


def task_vector(pc: PumpConfig) -> NDArray[np.float64]:
    """The reward's constants (``TK_*``) of a ``[pump]`` section."""
    tk = np.zeros(N_TK)
    tk[TK_SCALE] = pc.reward_scale
    tk[TK_KAPPA] = pc.tether_value
    tk[TK_PENALTY] = pc.crash_penalty
    return tk


def _grid_index(grid: tuple[float, ...], value: float | str, rng: np.random.Generator) -> int:
    if value == "random":
        return int(rng.integers(len(grid)))
    return int(np.argmin(np.abs(np.asarray(grid) - float(value))))


def draw_start(
    generator: np.random.Generator, config: Config, t_range: float
) -> tuple[NDArray[np.uint64], int, int, float]:
    """The random parts of an episode start, drawn from the env's ``np_random`` in this order:
    the kernel stream (wind noise), the attack- and bank-angle indices (``config.initial``:
    grid values or ``"random"``) and the flow-time offset in [0, ``t_range``) [s]."""
    wrng = kernel_stream(generator)
    ini = config.initial
    ia = _grid_index(config.aero.alpha_deg, ini.alpha0_deg, generator)
    ip = _grid_index(config.control.psi_deg, ini.psi0_deg, generator)
    t0 = float(generator.uniform(0.0, t_range)) if t_range > 0 else 0.0
    return wrng, ia, ip, t0


def pump_info(res: NDArray[np.float64], status: int) -> dict[str, Any]:
    """The ``info`` dict of a result vector (``PV_*``) and a status code."""
    info: dict[str, Any] = {"status": STATUS_NAMES[status]}
    for key, j in PUMP_INFO_FLOATS:
        info[key] = float(res[j])
    return info


def pump_action_params(pa: PumpArrays, action: str, rate_limit: bool) -> NDArray[np.float64]:
    """The action parameters (``PA_*``) of an action mode: for ``"box"`` with ``rate_limit``
    one grid step per decision at most (the largest spacing of each grid), else no limit."""
    ap = np.zeros(N_PA)
    if action == "box":
        ap[PA_BOX] = 1.0
        ap[PA_MAX_DALPHA] = max_spacing(pa.alpha) if rate_limit else math.inf
        ap[PA_MAX_DPSI] = max_spacing(pa.psi) if rate_limit else math.inf
    return ap


def pump_action_space(pa: PumpArrays, pc: PumpConfig, action: str) -> spaces.Space[Any]:
    """``Discrete(27)``, or the Box of (alpha [rad], psi [rad], reel command [m/s]) targets."""
    if action == "discrete":
        return spaces.Discrete(N_PUMP_ACTIONS)
    lo = np.array([pa.alpha.min(), pa.psi.min(), -pc.reel_in_speed], dtype=np.float32)
    hi = np.array([pa.alpha.max(), pa.psi.max(), pc.reel_out_speed], dtype=np.float32)
    return spaces.Box(lo, hi, dtype=np.float32)


def config_action_space(config: Config, action: str) -> spaces.Space[Any]:
    """The action space of ``KitePumpEnv(config, action=action)``, without building one."""
    if action not in PUMP_ACTIONS:
        raise ValueError(f"action = {action!r}: expected one of {PUMP_ACTIONS}")
    return pump_action_space(pack_pump(config, None), config.pump or PumpConfig(), action)


def box_action(action: Any) -> NDArray[np.float64]:
    """A Box action as float64[3], or a ``ValueError`` naming what is wrong with it."""
    a = np.asarray(action, dtype=np.float64) if _numeric(action) else None
    if a is None or a.shape != (3,):
        raise ValueError(
            f"action = {action!r}: expected (alpha [rad], psi [rad], reel command [m/s]), 3 numbers"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action = {action!r}: every target must be finite")
    return a


def _numeric(x: Any) -> bool:
    try:
        return bool(np.issubdtype(np.asarray(x).dtype, np.number))
    except (TypeError, ValueError):
        return False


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

    ``action="discrete"`` (default): ``Discrete(27)``, a = 9 reel + steer. ``steer`` in 0..8
    is the towing action (alpha and psi each moved by one grid step or kept,
    ``kitetow/KiteTow-v0``); ``reel`` is 0 reel in (command -``pump.reel_in_speed``), 1 hold
    (0), 2 reel out (+``pump.reel_out_speed``).

    ``action="box"``: ``Box(low, high, (3,), float32)``, continuous targets (alpha [rad], psi
    [rad], reel speed command [m/s]) in [alpha_min, alpha_max] x [psi_min, psi_max] x
    [-``pump.reel_in_speed``, +``pump.reel_out_speed``]. Targets outside are clipped to these
    ranges; with ``rate_limit`` (default) alpha and psi move at most one grid step (the
    grid's largest spacing) per decision, as the discrete moves do; CL and CD are interpolated
    linearly in alpha between the table's points
    (:func:`~kitetow.physics.decision.continuous_controls`, the towing env's Box actions);
    the reel command is not rate-limited (the winch's lag smooths it). The guidance's phase
    follows the command's sign (positive: generating, negative: recovering, zero keeps it). A
    command on the grid points and on the three reel speeds flies exactly the discrete
    action's decision.

    ## Observation Space

    ``Box(low, high, (14,), float32)``: :data:`PUMP_FEATURES` = kite position [m] (the winch
    at the origin; bounds +-L_max), kite velocity [m/s] (clipped to +-``speed_bound``), tether
    length L [m], reel speed v_r [m/s], tension of the last physics step [N] (clipped to
    +-``tension_bound``), the applied alpha, psi [rad], beta of the last step [rad], and the SARSA
    trainer's fixed guidance (:mod:`kitetow.rl.pump_trainer`; it learns nothing): the heading
    error to its aim point [rad, -pi..pi] (one of the figure eight's two points while
    generating, the recovery point while recovering) and its phase (0 generating after a
    reel-out action, 1 recovering after a reel-in action; a hold keeps it).

    ## Rewards

    The SARSA trainer's reward (:func:`kitetow.rl.pump_trainer.pump_reward`): the reel energy
    of the decision E = int T v_r dt over its physics steps [J], less the tether it paid out
    dL [m] valued at ``pump.tether_value`` kappa [J/m], divided by ``pump.reward_scale``
    (1000 J: rewards in kJ): r = (E - kappa dL) / scale. With the default kappa = 0 it is the
    energy; over a closed cycle the kappa terms cancel. A crash subtracts
    ``pump.crash_penalty`` from the reward of its step. ``info["energy"]`` is E in J.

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
    ``pump.duration``), ``speed_bound`` [m/s] (300), ``tension_bound`` [N] (1e6),
    ``action`` (``"discrete"`` or ``"box"``), ``rate_limit`` (bool, True; Box actions only).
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
        action: str = "discrete",
        rate_limit: bool = True,
    ) -> None:
        if action not in PUMP_ACTIONS:
            raise ValueError(f"action = {action!r}: expected one of {PUMP_ACTIONS}")
        if not isinstance(rate_limit, bool):
            raise ValueError(f"rate_limit = {rate_limit!r}: must be True or False")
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
        pa = self._pa
        self.action_mode = action
        self._ap = pump_action_params(pa, action, rate_limit)
        self.action_space: spaces.Space[Any] = pump_action_space(pa, self._pc, action)
        self._act = np.zeros(3)
        lmax, v, tb = self._pc.max_length, self.speed_bound, self.tension_bound
        low = [-lmax, -lmax, -lmax, -v, -v, -v, self._pc.min_length, -self._pc.max_reel_speed]
        high = [lmax, lmax, lmax, v, v, v, lmax, self._pc.max_reel_speed]
        low += [-tb, float(pa.alpha.min()), float(pa.psi.min()), -math.pi / 2, -math.pi, 0.0]
        high += [tb, float(pa.alpha.max()), float(pa.psi.max()), math.pi / 2, math.pi, 1.0]
        self._low = np.asarray(low, dtype=np.float32)
        self._high = np.asarray(high, dtype=np.float32)
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float32)
        self._low64 = self._low.astype(np.float64)
        self._high64 = self._high.astype(np.float64)
        self._tk = task_vector(self._pc)
        self._gp = guidance_params(self._pc)
        self._g = np.zeros(N_G)
        ini = self._config.initial
        self._start = np.array([self._pc.initial_length, ini.theta0_rad, ini.phi0_rad])
        self._s = np.zeros(N_PUMP_STATE)
        self._out = np.zeros(N_PUMP_OUT)
        self._res = np.zeros(N_PV)
        self._wrng = seed_states(0, 1)[0].copy()
        self._wdata = tuple(self._wind.data)
        self._needs_reset = True
        self._bind_kernels()

    def _bind_kernels(self) -> None:
        """Compile (or load) :func:`pump_env_step` for this wind and scheme; its entry point."""
        self._step = get_pump_integrator(self._config.integrator.scheme)
        s, out, res = np.zeros(N_PUMP_STATE), np.zeros(N_PUMP_OUT), np.zeros(N_PV)
        g = np.zeros(N_G)
        self._reset_into(s, g, out, res, 0, 0, 0.0)
        args = self.kernel_args(s, g, out, seed_states(0, 1)[0].copy(), self.probe_action(), res)
        pump_env_step(*args)
        self._call = fast_entry(pump_env_step, args)

    def kernel_args(
        self,
        s: np.ndarray,
        g: np.ndarray,
        out: np.ndarray,
        wrng: np.ndarray,
        act: np.ndarray,
        res: np.ndarray,
    ) -> tuple[Any, ...]:
        """The arguments of :func:`pump_env_step` for state ``s``, guidance ``g``, decision
        output ``out``, kernel stream ``wrng``, action vector ``act`` (float64[3]: the action
        index first, or the Box targets) and result vector ``res``."""
        pa = self._pa
        return (
            s, g, pa.pp, pa.cl, pa.cd, pa.alpha, pa.psi, act, self._ap, self._step,
            self._wind.kernel, self._wdata, wrng, out, self._gp, self._low64, self._high64,
            self._tk, res,
        )  # fmt: skip

    def probe_action(self) -> NDArray[np.float64]:
        """An action vector of this action mode (float64[3]) to compile the kernels with."""
        if self.action_mode == "discrete":
            return np.array([4.0, 0.0, 0.0])
        return np.array([float(self._pa.alpha[0]), float(self._pa.psi[0]), 0.0])

    @property
    def action_params(self) -> NDArray[np.float64]:
        """The action parameters ``PA_*`` every step reads (the environment's own array)."""
        return self._ap

    def _reset_into(
        self,
        s: np.ndarray,
        g: np.ndarray,
        out: np.ndarray,
        res: np.ndarray,
        ia: int,
        ip: int,
        t0: float,
    ) -> None:
        pa = self._pa
        pump_env_reset(
            s, g, pa.pp, pa.alpha, pa.psi, self._start, ia, ip, t0, out, self._gp, self._low64,
            self._high64, self._tk, res,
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
    def wind(self) -> WindSource:
        """The wind source."""
        return self._wind

    @property
    def kernel_constants(self) -> tuple[Any, ...]:
        """What every call of :func:`pump_env_step` / :func:`pump_env_reset` shares besides
        the tables of :attr:`arrays`: (start = (L0 [m], theta0, phi0 [rad]), the guidance
        parameters ``GP_*``, the observation bounds low, high as float64, the task vector
        ``TK_*``)."""
        return self._start, self._gp, self._low64, self._high64, self._tk

    @property
    def state(self) -> NDArray[np.float64]:
        """A copy of the physics state (``Q_*`` of :mod:`kitetow.physics.pump`)."""
        return self._s.copy()

    @property
    def guidance(self) -> NDArray[np.float64]:
        """A copy of the guidance state (``G_*`` of :mod:`kitetow.rl.pump_trainer`)."""
        return self._g.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode at rest (class docstring, Starting State)."""
        super().reset(seed=seed)
        t_range = float(self._wind.time_offset_range)
        wrng, ia, ip, t0 = draw_start(self.np_random, self._config, t_range)
        self._wrng[:] = wrng
        self._reset_into(self._s, self._g, self._out, self._res, ia, ip, t0)
        self._needs_reset = False
        return self._res[:N_PUMP_OBS].astype(np.float32), pump_info(self._res, RUNNING)

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (0..26, or Box targets (alpha [rad], psi [rad], reel command
        [m/s])) and integrate one decision interval."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step() (the episode has ended)")
        act = self._act
        if self.action_mode == "discrete":
            if not self.action_space.contains(action):
                raise ValueError(
                    f"action = {action!r}: expected an integer in 0..{N_PUMP_ACTIONS - 1}"
                )
            act[0] = int(action)
        else:
            act[:] = box_action(action)
        pa, res = self._pa, self._res
        status = self._call(
            self._s, self._g, pa.pp, pa.cl, pa.cd, pa.alpha, pa.psi, act, self._ap, self._step,
            self._wind.kernel, self._wdata, self._wrng, self._out, self._gp, self._low64,
            self._high64, self._tk, res,
        )  # fmt: skip
        terminated = status in (CRASHED, NONFINITE)
        truncated = status == TIME_LIMIT
        if status != RUNNING:
            self._needs_reset = True
        return (
            res[:N_PUMP_OBS].astype(np.float32),
            float(res[PV_REWARD]),
            terminated,
            truncated,
            pump_info(res, status),
        )
