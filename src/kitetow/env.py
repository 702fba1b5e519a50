"""Gymnasium environment ``kitetow/KiteTow-v0``: a kite towing a ground vehicle, one decision a step.

A thin shell over the compiled kernels the trainer uses ("one physics, many shells"): a step is
one decision of :func:`kitetow.physics.decision.integrate_interval` (the paper's 0.25 s, 250
physics steps) after the action (:func:`set_controls`: the trainer's grid move, or a Box
command through :func:`box_controls`), the reward is :func:`kitetow.rl.rewards.decision_reward` plus
:func:`kitetow.rl.rewards.crash_penalty` at a failed end, the discrete observation is
:func:`kitetow.rl.spaces.observe_beta` / :func:`~kitetow.rl.spaces.observe_state`, and episodes
start through :func:`kitetow.rl.episode.reset_env`. The only code of its own is the Box
observation (continuous features of the state) and the bookkeeping of the Gymnasium API.

>>> import gymnasium as gym
>>> import kitetow  # registers the id
>>> env = gym.make("kitetow/KiteTow-v0")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(4)  # keep alpha and psi
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from kitetow._jit import fast_entry, njit, njit_callee
from kitetow._rng import STATE_SIZE, seed_states
from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS, apply_action, integrate_interval, reset_state
from kitetow.physics.integrators import get_integrator
from kitetow.physics.layout import (
    CRASHED,
    N_OUT,
    N_STATE,
    NONFINITE,
    O_BETA,
    O_DX,
    O_DY,
    O_KZ,
    O_MEAN_POWER,
    O_N_STEPS,
    O_VVX,
    O_VVY,
    P_DT,
    P_N_MAX,
    P_N_SUB,
    P_R,
    RUNNING,
    S_IALPHA,
    S_IPSI,
    S_KVX,
    S_KVY,
    S_KVZ,
    S_KX,
    S_KY,
    S_KZ,
    S_SINBETA,
    S_T,
    S_VVX,
    S_VVY,
    S_VX,
    S_VY,
    S_WIND_T0,
    STATUS_NAMES,
    TIME_LIMIT,
)
from kitetow.physics.params import PhysicsArrays, pack
from kitetow.rl.episode import initial_params, reset_env_py
from kitetow.rl.rewards import crash_penalty, decision_reward, reward_params
from kitetow.rl.spaces import ObservationSpace, observe_beta, observe_state
from kitetow.wind import WindSource, make_wind

Obs = int | NDArray[np.float32]

# ----------------------------------------------------------------------------- Box features
F_ALPHA, F_PSI, F_BETA = 0, 1, 2
F_KITE_HEIGHT, F_KITE_X_REL, F_KITE_Y_REL = 3, 4, 5
F_KITE_VX, F_KITE_VY, F_KITE_VZ = 6, 7, 8
F_VEHICLE_VX, F_VEHICLE_VY = 9, 10
F_TIME = 11

#: Continuous features of the Box observation: name -> (code, unit, description with bounds).
#: ``R`` is the tether length, ``V`` the ``speed_bound`` argument, ``T`` the episode duration.
BOX_FEATURES: dict[str, tuple[int, str, str]] = {
    "alpha": (F_ALPHA, "rad", "attack angle, a value of the aero table; [alpha_min, alpha_max]"),
    "psi": (F_PSI, "rad", "bank angle, a value of the bank grid; [psi_min, psi_max]"),
    "beta": (F_BETA, "rad", "relative-wind angle of the last physics step; [-pi/2, pi/2]"),
    "kite_height": (F_KITE_HEIGHT, "m", "kite height z_k; [-R, R] (tether constraint)"),
    "kite_x_rel": (F_KITE_X_REL, "m", "kite x relative to the vehicle; [-R, R]"),
    "kite_y_rel": (F_KITE_Y_REL, "m", "kite y relative to the vehicle; [-R, R]"),
    "kite_vx": (F_KITE_VX, "m/s", "kite velocity x; clipped to [-V, V]"),
    "kite_vy": (F_KITE_VY, "m/s", "kite velocity y; clipped to [-V, V]"),
    "kite_vz": (F_KITE_VZ, "m/s", "kite velocity z; clipped to [-V, V]"),
    "vehicle_vx": (F_VEHICLE_VX, "m/s", "vehicle velocity x; clipped to [-V, V]"),
    "vehicle_vy": (F_VEHICLE_VY, "m/s", "vehicle velocity y; clipped to [-V, V]"),
    "time": (F_TIME, "s", "episode time; [0, T + h] (the last decision ends at T + h)"),
}
#: Features of ``observation="box"`` when ``features`` is not given: the paper's triple.
DEFAULT_FEATURES: tuple[str, ...] = ("alpha", "psi", "beta")
#: Features a deep policy should see (``docs/env.md``): the controls, beta, the kite's position
#: relative to the vehicle, both velocities and the time (the crash penalty depends on it).
DEEP_FEATURES: tuple[str, ...] = tuple(BOX_FEATURES)

# ----------------------------------------------------------------------------- step results
# Entries of the float64 vector the compiled step or reset fills (read back with tolist).
V_REWARD, V_PENALTY, V_OBS, V_TIME = 0, 1, 2, 3
V_VX, V_VY, V_DX, V_DY, V_VVX, V_VVY = 4, 5, 6, 7, 8, 9
V_KZ, V_BETA, V_POWER, V_ALPHA, V_PSI, V_N_STEPS = 10, 11, 12, 13, 14, 15
V_X0, V_Y0, V_WIND_T0 = 16, 17, 18  # filled by a reset only
N_V = 19

# ----------------------------------------------------------------------------- controls
# Per-environment control vector: the attack and bank angles applied in the current interval.
C_ALPHA, C_PSI = 0, 1  # [rad]
N_CTRL = 2
# Action parameters (float64 vector shared by all environments of a shell).
AP_BOX = 0  # 1: continuous (alpha, psi) targets, 0: the paper's Discrete(9) grid moves
AP_MAX_DALPHA, AP_MAX_DPSI = 1, 2  # largest change per decision of a Box command [rad]; inf: none
N_AP = 3

#: Action modes of the environments: name -> description.
ACTION_MODES: dict[str, str] = {
    "discrete": "Discrete(9): move alpha and psi by one grid step each, or keep them (the paper's)",
    "box": "Box(2): continuous targets (alpha, psi) [rad], CL and CD interpolated in alpha",
}

_STATUS: tuple[str, ...] = tuple(STATUS_NAMES[k] for k in sorted(STATUS_NAMES))
_RESET_OPTIONS = frozenset({"x0", "y0", "alpha0_deg", "psi0_deg", "wind_time_offset"})


@njit_callee
def box_features(
    s: np.ndarray,
    beta: float,
    ctrl: np.ndarray,
    codes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feat: np.ndarray,
) -> None:
    """Write the features ``codes`` (``F_*``) of state ``s`` into ``feat``, clipped to [low, high].

    ``beta`` [rad] is the relative-wind angle of the last physics step; a non-finite value (only
    possible when the episode ends as non-finite) is written as 0 clipped into the bounds.
    ``ctrl`` holds the applied attack and bank angles (``C_ALPHA``, ``C_PSI``) [rad].
    """
    for j in range(codes.shape[0]):
        c = codes[j]
        if c == F_ALPHA:
            v = ctrl[C_ALPHA]
        elif c == F_PSI:
            v = ctrl[C_PSI]
        elif c == F_BETA:
            v = beta
        elif c == F_KITE_HEIGHT:
            v = s[S_KZ]
        elif c == F_KITE_X_REL:
            v = s[S_KX] - s[S_VX]
        elif c == F_KITE_Y_REL:
            v = s[S_KY] - s[S_VY]
        elif c == F_KITE_VX:
            v = s[S_KVX]
        elif c == F_KITE_VY:
            v = s[S_KVY]
        elif c == F_KITE_VZ:
            v = s[S_KVZ]
        elif c == F_VEHICLE_VX:
            v = s[S_VVX]
        elif c == F_VEHICLE_VY:
            v = s[S_VVY]
        else:
            v = s[S_T]
        if not np.isfinite(v):
            v = 0.0
        feat[j] = min(max(v, low[j]), high[j])


@njit_callee
def _rate_limited(target: float, current: float, lo: float, hi: float, max_step: float) -> float:
    """``target`` clipped to [lo, hi], then to within ``max_step`` of ``current`` (the target
    itself, unchanged, whenever it is within reach)."""
    v = min(max(target, lo), hi)
    if v - current > max_step:
        v = current + max_step
    elif current - v > max_step:
        v = current - max_step
    return v


@njit_callee
def _grid_interval(grid: np.ndarray, v: float) -> int:
    """The largest j <= n - 2 with grid[j] <= v (0 for a grid of one value)."""
    j = 0
    while j < grid.shape[0] - 2 and grid[j + 1] <= v:
        j += 1
    return j


@njit_callee
def _nearest(grid: np.ndarray, v: float, j: int) -> int:
    """The index of the grid value nearest to ``v`` among j and j + 1 (the lower on a tie)."""
    if j + 1 < grid.shape[0] and grid[j + 1] - v < v - grid[j]:
        return j + 1
    return j


@njit_callee
def box_controls(
    s: np.ndarray,
    ctrl: np.ndarray,
    alpha_cmd: float,
    psi_cmd: float,
    ap: np.ndarray,
    alpha_tab: np.ndarray,
    cl_tab: np.ndarray,
    cd_tab: np.ndarray,
    psi_tab: np.ndarray,
) -> tuple[float, float, float]:
    """The controls (cl, cd, psi) of a continuous command; updates ``ctrl`` and the indices.

    The targets ``alpha_cmd``, ``psi_cmd`` [rad] are clipped to the grids' ranges
    [alpha_min, alpha_max] x [psi_min, psi_max], then to at most ``ap[AP_MAX_DALPHA]``,
    ``ap[AP_MAX_DPSI]`` [rad] from the angles applied so far (``ctrl``), which they replace.
    CL and CD are interpolated linearly in alpha between the table's points,
    (1 - w) c_j + w c_(j+1), so a command on a grid value gives the table's value exactly;
    the state's indices ``S_IALPHA``, ``S_IPSI`` become the nearest grid points (for the
    discrete observation).
    """
    a = _rate_limited(alpha_cmd, ctrl[C_ALPHA], alpha_tab[0], alpha_tab[-1], ap[AP_MAX_DALPHA])
    ps = _rate_limited(psi_cmd, ctrl[C_PSI], psi_tab[0], psi_tab[-1], ap[AP_MAX_DPSI])
    ctrl[C_ALPHA] = a
    ctrl[C_PSI] = ps
    j = _grid_interval(alpha_tab, a)
    if alpha_tab.shape[0] > 1:
        w = (a - alpha_tab[j]) / (alpha_tab[j + 1] - alpha_tab[j])
        w = min(max(w, 0.0), 1.0)
        cl = (1.0 - w) * cl_tab[j] + w * cl_tab[j + 1]
        cd = (1.0 - w) * cd_tab[j] + w * cd_tab[j + 1]
    else:
        cl = cl_tab[0]
        cd = cd_tab[0]
    s[S_IALPHA] = float(_nearest(alpha_tab, a, j))
    s[S_IPSI] = float(_nearest(psi_tab, ps, _grid_interval(psi_tab, ps)))
    return cl, cd, ps


@njit_callee
def set_controls(
    s: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    ap: np.ndarray,
    alpha_tab: np.ndarray,
    cl_tab: np.ndarray,
    cd_tab: np.ndarray,
    psi_tab: np.ndarray,
) -> tuple[float, float, float]:
    """Apply the action ``act`` (float64[2]) and return the interval's controls (cl, cd, psi).

    Discrete (``ap[AP_BOX] == 0``): ``act[0]`` is the action index, applied by
    :func:`~kitetow.physics.decision.apply_action` and the tables exactly as
    :func:`~kitetow.physics.decision.run_decision` does. Box: ``act`` = (alpha, psi) targets
    [rad], through :func:`box_controls`. ``ctrl`` receives the applied angles either way.
    """
    if ap[AP_BOX] != 0.0:
        return box_controls(s, ctrl, act[0], act[1], ap, alpha_tab, cl_tab, cd_tab, psi_tab)
    apply_action(s, int(act[0]), cl_tab.shape[0], psi_tab.shape[0])
    ia = int(s[S_IALPHA])
    ip = int(s[S_IPSI])
    ctrl[C_ALPHA] = alpha_tab[ia]
    ctrl[C_PSI] = psi_tab[ip]
    return cl_tab[ia], cd_tab[ia], psi_tab[ip]


@njit_callee
def step_result(
    s: np.ndarray,
    ctrl: np.ndarray,
    out: np.ndarray,
    status: int,
    rp: np.ndarray,
    edges: np.ndarray,
    n_psi: int,
    codes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feat: np.ndarray,
    res: np.ndarray,
) -> None:
    """Reward, penalty, observation and diagnostics of a decision that ended with ``status``.

    :func:`~kitetow.rl.rewards.decision_reward`, :func:`~kitetow.rl.rewards.crash_penalty` (on
    a crash or a non-finite state) and :func:`~kitetow.rl.spaces.observe_beta`, exactly as the
    trainer's chunk kernel does; fills ``res`` (``V_*``) and, when ``codes`` is not empty, the
    Box features ``feat``.
    """
    res[V_REWARD] = decision_reward(out, rp)
    if status in (CRASHED, NONFINITE):
        res[V_PENALTY] = crash_penalty(s[S_T], rp)
    else:
        res[V_PENALTY] = 0.0
    res[V_OBS] = observe_beta(s, out[O_BETA], edges, n_psi)
    if codes.shape[0] > 0:
        box_features(s, out[O_BETA], ctrl, codes, low, high, feat)
    res[V_TIME] = s[S_T]
    res[V_VX] = s[S_VX]
    res[V_VY] = s[S_VY]
    res[V_DX] = out[O_DX]
    res[V_DY] = out[O_DY]
    res[V_VVX] = out[O_VVX]
    res[V_VVY] = out[O_VVY]
    res[V_KZ] = out[O_KZ]
    res[V_BETA] = out[O_BETA]
    res[V_POWER] = out[O_MEAN_POWER]
    res[V_ALPHA] = ctrl[C_ALPHA]
    res[V_PSI] = ctrl[C_PSI]
    res[V_N_STEPS] = out[O_N_STEPS]
    res[V_X0] = 0.0  # reset-only entries
    res[V_Y0] = 0.0
    res[V_WIND_T0] = 0.0


@njit
def reset_result(
    s: np.ndarray,
    ctrl: np.ndarray,
    x0: float,
    y0: float,
    alpha_tab: np.ndarray,
    psi_tab: np.ndarray,
    edges: np.ndarray,
    codes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feat: np.ndarray,
    res: np.ndarray,
) -> None:
    """Controls, observation and diagnostics of an episode just started in ``s`` at (x0, y0).

    The applied angles ``ctrl`` become the grid values of the start indices; the observation is
    :func:`~kitetow.rl.spaces.observe_state` (beta of the stored sin beta, 0 at rest).
    """
    ctrl[C_ALPHA] = alpha_tab[int(s[S_IALPHA])]
    ctrl[C_PSI] = psi_tab[int(s[S_IPSI])]
    res[:] = 0.0
    res[V_OBS] = observe_state(s, edges, psi_tab.shape[0])
    if codes.shape[0] > 0:
        beta = np.arcsin(min(1.0, max(-1.0, s[S_SINBETA])))
        box_features(s, beta, ctrl, codes, low, high, feat)
    res[V_VX] = x0
    res[V_VY] = y0
    res[V_VVX] = s[S_VVX]
    res[V_VVY] = s[S_VVY]
    res[V_KZ] = s[S_KZ]
    res[V_ALPHA] = ctrl[C_ALPHA]
    res[V_PSI] = ctrl[C_PSI]
    res[V_X0] = x0
    res[V_Y0] = y0
    res[V_WIND_T0] = s[S_WIND_T0]


@njit
def env_step(
    s: np.ndarray,
    ctrl: np.ndarray,
    act: np.ndarray,
    ap: np.ndarray,
    p: np.ndarray,
    cl: np.ndarray,
    cd: np.ndarray,
    psi: np.ndarray,
    alpha: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    out: np.ndarray,
    rp: np.ndarray,
    edges: np.ndarray,
    codes: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    feat: np.ndarray,
    res: np.ndarray,
) -> int:
    """One environment step: controls, decision, reward, penalty and observation in one call.

    :func:`set_controls` (for a discrete action the same operations as
    :func:`~kitetow.physics.decision.run_decision`), then
    :func:`~kitetow.physics.decision.integrate_interval` for one decision interval
    (``P_N_SUB`` physics steps) and :func:`step_result`. Returns the status code.
    """
    c_l, c_d, ps = set_controls(s, ctrl, act, ap, alpha, cl, cd, psi)
    status = integrate_interval(s, p, c_l, c_d, ps, int(p[P_N_SUB]), step, wind, wdata, wrng, out)
    step_result(s, ctrl, out, status, rp, edges, psi.shape[0], codes, low, high, feat, res)
    return status


def kernel_stream(generator: np.random.Generator) -> NDArray[np.uint64]:
    """A fresh uint64[4] kernel stream (:mod:`kitetow._rng`) seeded from ``generator``.

    Draws 128 bits of entropy from ``generator`` (the env's ``np_random``) and spawns one
    xoshiro256** state from them with :func:`kitetow._rng.seed_states`.
    """
    entropy = generator.integers(0, 2**32, size=4, dtype=np.uint64).tolist()
    # = seed_states(SeedSequence(entropy), 1)[0]: its first spawned child, generated directly
    words = np.random.SeedSequence(entropy, spawn_key=(0,)).generate_state(STATE_SIZE, np.uint64)
    if not words.any():  # the all-zero state is the one fixed point of xoshiro
        words[0] = np.uint64(0x9E3779B97F4A7C15)
    return words.astype(np.uint64, copy=False)


#: Names of the info keys of a step, and the ``V_*`` entry each is read from (floats).
STEP_INFO_FLOATS: tuple[tuple[str, int], ...] = (
    ("reward_decision", V_REWARD),
    ("reward_crash", V_PENALTY),
    ("time", V_TIME),
    ("vehicle_x", V_VX),
    ("vehicle_y", V_VY),
    ("vehicle_dx", V_DX),
    ("vehicle_dy", V_DY),
    ("vehicle_vx", V_VVX),
    ("vehicle_vy", V_VVY),
    ("kite_height", V_KZ),
    ("beta", V_BETA),
    ("alpha", V_ALPHA),
    ("psi", V_PSI),
    ("traction_power", V_POWER),
)
#: Names of the float info keys of a reset, and their ``V_*`` entries.
RESET_INFO_FLOATS: tuple[tuple[str, int], ...] = (
    ("time", V_TIME),
    ("vehicle_x", V_VX),
    ("vehicle_y", V_VY),
    ("x0", V_X0),
    ("y0", V_Y0),
    ("vehicle_vx", V_VVX),
    ("vehicle_vy", V_VVY),
    ("kite_height", V_KZ),
    ("beta", V_BETA),
    ("alpha", V_ALPHA),
    ("psi", V_PSI),
    ("wind_time_offset", V_WIND_T0),
)


@dataclass(frozen=True)
class EnvSetup:
    """Everything a kitetow environment shell fixes at construction, shared by
    :class:`KiteTowEnv` and :class:`kitetow.vector_env.KiteTowVectorEnv`.

    :meth:`build` validates the constructor options; the episode start (:meth:`start_episode`),
    the action check (:meth:`action_vector`) and the info dictionaries (:meth:`step_info`,
    :meth:`reset_info`) are the same for one environment and for each of a vector's.
    """

    config: Config
    wind: WindSource
    phys: PhysicsArrays
    space: ObservationSpace
    rp: NDArray[np.float64]
    ic: NDArray[np.float64]
    duration: float
    decision_interval: float
    max_decisions: int
    observation: str
    features: tuple[str, ...]
    codes: NDArray[np.int64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    speed_bound: float
    action: str
    rate_limit: bool
    ap: NDArray[np.float64]
    observation_space: spaces.Space[Any]
    action_space: spaces.Space[Any]

    @classmethod
    def build(
        cls,
        config: Config | None = None,
        *,
        observation: str = "discrete",
        features: Sequence[str] | None = None,
        action: str = "discrete",
        rate_limit: bool = True,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 100.0,
    ) -> EnvSetup:
        """Validate the options (``ValueError`` naming the bad one) and pack the arrays."""
        config = Config() if config is None else config
        if not isinstance(config, Config):
            raise TypeError(f"config = {config!r}: must be a kitetow.config.Config or None")
        if observation not in ("discrete", "box"):
            raise ValueError(f"observation = {observation!r}: must be 'discrete' or 'box'")
        if features is not None and observation != "box":
            raise ValueError("features are only used with observation='box'")
        if action not in ACTION_MODES:
            raise ValueError(f"action = {action!r}: must be one of {sorted(ACTION_MODES)}")
        if not isinstance(rate_limit, bool):
            raise ValueError(f"rate_limit = {rate_limit!r}: must be True or False")
        if not (math.isfinite(speed_bound) and speed_bound > 0):
            raise ValueError(f"speed_bound = {speed_bound}: must be finite and > 0 m/s")
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration = {duration}: must be finite and > 0 s")
        wind = make_wind(config.wind) if wind is None else wind
        phys = pack(config, duration=duration)
        space = ObservationSpace.from_config(config)
        t_end = float(phys.p[P_N_MAX] * phys.p[P_DT])
        dt_dec = float(config.control.decision_interval)
        if observation == "discrete":
            feats: tuple[str, ...] = ()
            low = np.zeros(0)
            high = np.zeros(0)
            obs_space: spaces.Space[Any] = spaces.Discrete(space.n_states)
        else:
            feats = tuple(DEFAULT_FEATURES if features is None else features)
            low, high = _feature_bounds(phys, feats, float(speed_bound))
            obs_space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )
        ap = np.zeros(N_AP)
        act_space: spaces.Space[Any]
        if action == "discrete":
            act_space = spaces.Discrete(N_ACTIONS)
        else:
            ap[AP_BOX] = 1.0
            # one grid step per decision at most: the largest spacing of each grid
            ap[AP_MAX_DALPHA] = _max_spacing(phys.alpha) if rate_limit else math.inf
            ap[AP_MAX_DPSI] = _max_spacing(phys.psi) if rate_limit else math.inf
            lo = np.array([phys.alpha[0], phys.psi[0]], dtype=np.float32)
            hi = np.array([phys.alpha[-1], phys.psi[-1]], dtype=np.float32)
            act_space = spaces.Box(lo, hi, dtype=np.float32)
        return cls(
            config=config,
            wind=wind,
            phys=phys,
            space=space,
            rp=reward_params(config),
            ic=initial_params(config, float(wind.time_offset_range)),
            duration=t_end,
            decision_interval=dt_dec,
            #: Steps of a full episode (T / dt_dec + 1; the last one integrates one physics step).
            max_decisions=math.floor(t_end / dt_dec + 1e-9) + 1,
            observation=observation,
            features=feats,
            codes=np.asarray([BOX_FEATURES[f][0] for f in feats], dtype=np.int64),
            low=low,
            high=high,
            speed_bound=float(speed_bound),
            action=action,
            rate_limit=rate_limit,
            ap=ap,
            observation_space=obs_space,
            action_space=act_space,
        )

    def action_vector(self, action: Any, act: NDArray[np.float64]) -> None:
        """Check one action and write it into ``act`` (float64[2], the kernels' form).

        Discrete: an integer in [0, 9) (``act[0]``). Box: two finite numbers (alpha, psi) [rad];
        values outside the space are clipped by the kernel (the targets of a command).
        """
        if self.action == "discrete":
            a = operator.index(action)
            if not 0 <= a < N_ACTIONS:
                raise ValueError(f"action = {action!r}: must be an integer in [0, {N_ACTIONS})")
            act[0] = a
            return
        arr = np.asarray(action, dtype=np.float64)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"action = {action!r}: must be two finite numbers (alpha, psi) [rad]")
        act[0] = arr[0]
        act[1] = arr[1]

    def start_episode(
        self, s: NDArray[np.float64], wrng: NDArray[np.uint64], options: dict[str, Any] | None
    ) -> tuple[float, float]:
        """Start an episode in ``s`` with the draws from ``wrng``; returns (x0, y0) [m].

        The trainer's start (:func:`kitetow.rl.episode.reset_env`), then the ``options``
        overrides (``x0``, ``y0`` [m], ``alpha0_deg``, ``psi0_deg``, ``wind_time_offset`` [s]).
        """
        opts = dict(options or {})
        unknown = set(opts) - _RESET_OPTIONS
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; valid: {sorted(_RESET_OPTIONS)}"
            )
        ic = self.ic
        if "alpha0_deg" in opts or "psi0_deg" in opts:
            ic = initial_params(
                self.config,
                float(self.wind.time_offset_range),
                opts.get("alpha0_deg"),
                opts.get("psi0_deg"),
            )
        ph = self.phys
        x0, y0 = reset_env_py(s, ph.p, ic, wrng, ph.n_alpha, ph.n_psi)
        if {"x0", "y0", "wind_time_offset"} & opts.keys():
            x0 = _finite_option(opts, "x0", x0)
            y0 = _finite_option(opts, "y0", y0)
            t0 = _finite_option(opts, "wind_time_offset", float(s[S_WIND_T0]))
            if t0 < 0:
                raise ValueError(f"reset option wind_time_offset = {t0}: must be >= 0 s")
            ini = self.config.initial
            reset_state(
                s, ph.p, x0, y0, ini.theta0_rad, ini.phi0_rad, int(s[S_IALPHA]),
                int(s[S_IPSI]), t0,
            )  # fmt: skip
        return float(x0), float(y0)

    @staticmethod
    def reset_info(v: list[float]) -> dict[str, Any]:
        """The ``info`` of a reset from the result vector ``v`` (``V_*``)."""
        info: dict[str, Any] = {"status": "running", "distance": 0.0}
        for key, j in RESET_INFO_FLOATS:
            info[key] = v[j]
        return info

    @staticmethod
    def step_info(v: list[float], status: int, x0: float) -> dict[str, Any]:
        """The ``info`` of a step from the result vector ``v``, the status and the start x0."""
        info: dict[str, Any] = {"status": _STATUS[status], "distance": v[V_VX] - x0}
        for key, j in STEP_INFO_FLOATS:
            info[key] = v[j]
        info["physics_steps"] = int(v[V_N_STEPS])
        return info


def _max_spacing(grid: NDArray[np.float64]) -> float:
    """The largest step between neighbours of ``grid`` [rad] (0 for a single value)."""
    return float(np.max(np.diff(grid))) if grid.shape[0] > 1 else 0.0


def _feature_bounds(
    ph: PhysicsArrays, features: Sequence[str], speed_bound: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(low, high) of the Box features [SI units]; ``ValueError`` for an unknown name."""
    unknown = [f for f in features if f not in BOX_FEATURES]
    if unknown or not features:
        raise ValueError(
            f"features = {list(features)}: need at least one of {', '.join(BOX_FEATURES)}"
            + (f" (unknown: {unknown})" if unknown else "")
        )
    if len(set(features)) != len(features):
        raise ValueError(f"features = {list(features)}: each feature at most once")
    r = float(ph.p[P_R])
    t_end = float((ph.p[P_N_MAX] + 1.0) * ph.p[P_DT])
    table = {
        "alpha": (float(ph.alpha.min()), float(ph.alpha.max())),
        "psi": (float(ph.psi.min()), float(ph.psi.max())),
        "beta": (-0.5 * math.pi, 0.5 * math.pi),
        "kite_height": (-r, r),
        "kite_x_rel": (-r, r),
        "kite_y_rel": (-r, r),
        "time": (0.0, t_end),
    }
    lo = np.array([table.get(f, (-speed_bound, speed_bound))[0] for f in features])
    hi = np.array([table.get(f, (-speed_bound, speed_bound))[1] for f in features])
    # the float32 space must contain the float32 cast of every clipped float64 value
    return lo.astype(np.float32).astype(np.float64), hi.astype(np.float32).astype(np.float64)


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
        self._phys: PhysicsArrays = setup.phys
        self._space = setup.space
        self._rp = setup.rp
        self._ic = setup.ic
        self.duration = setup.duration
        #: Steps of a full episode (T / dt_dec + 1; the last one integrates one physics step).
        self.max_decisions = setup.max_decisions
        self.metadata = {**self.metadata, "render_fps": 1.0 / setup.decision_interval}
        self.speed_bound = setup.speed_bound
        self.action_space: spaces.Space[Any] = setup.action_space
        self.observation_space: spaces.Space[Any] = setup.observation_space
        self._discrete = observation == "discrete"
        self.features = setup.features
        self._codes = setup.codes
        self._low = setup.low
        self._high = setup.high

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
        ph = self._phys
        return (
            s, self._ctrl, self._act, self._setup.ap, ph.p, ph.cl, ph.cd, ph.psi, ph.alpha,
            self._integrator, self._wind.kernel, self._wdata, wrng, out, self._rp,
            self._space.beta_edges, self._codes, self._low, self._high, self._feat, self._res,
        )  # fmt: skip

    def _bind_kernels(self) -> None:
        """Look up the compiled functions (after construction and after unpickling)."""
        self._integrator = get_integrator(self._config.integrator.scheme)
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
    def physics(self) -> PhysicsArrays:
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
        ph = self._phys
        reset_result(
            self._s, self._ctrl, x0, y0, ph.alpha, ph.psi, self._space.beta_edges, self._codes,
            self._low, self._high, self._feat, self._res,
        )  # fmt: skip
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
        ph = self._phys
        status = self._step_call(
            self._s, self._ctrl, self._act, self._setup.ap, ph.p, ph.cl, ph.cd, ph.psi,
            ph.alpha, self._integrator, self._wind.kernel, self._wdata, self._wrng, self._out,
            self._rp, self._space.beta_edges, self._codes, self._low, self._high, self._feat,
            self._res,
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


def _finite_option(opts: dict[str, Any], key: str, default: float) -> float:
    """``opts[key]`` as a finite float (``default`` when absent); ``ValueError`` otherwise."""
    if key not in opts:
        return default
    try:
        value = float(opts[key])
    except (TypeError, ValueError) as err:
        raise ValueError(f"reset option {key} = {opts[key]!r}: must be a number") from err
    if not math.isfinite(value):
        raise ValueError(f"reset option {key} = {value}: must be finite")
    return value


__all__ = [
    "ACTION_MODES",
    "BOX_FEATURES",
    "DEEP_FEATURES",
    "DEFAULT_FEATURES",
    "EnvSetup",
    "KiteTowEnv",
    "box_controls",
    "box_features",
    "env_step",
    "kernel_stream",
    "reset_result",
    "set_controls",
    "step_result",
]
