"""Rewards per decision and the crash penalty (spec 3.3), registered by name.

Every reward reads the diagnostics ``out`` of one decision (``O_*`` of
:mod:`kitetow.physics.layout`) and a parameter vector built by :func:`reward_params`. Let
``e = (cos d, sin d)`` be the unit vector of the reward direction ``d`` (``reward.direction_deg``
from +x towards +y; 0 is the paper's +x) and ``tau = h (n + 1)`` with ``n`` the physics steps of
the interval and ``h`` the physics step (0.251 s for a full 0.25 s interval at 1 ms):

* ``x_velocity`` (paper code, KP ``get_rew``): ``(v_v(t_end) . e) tau``, the signed velocity
  of the vehicle along ``e`` at the **end** of the interval times ``tau``. The ``n + 1`` is the
  original code's off-by-one, kept on purpose: it is what the paper runs optimised.
* ``horizontal_speed`` (Orzan's C code): ``|v_v,h(t_end)| tau``; the direction is ignored.
* ``displacement``: ``(x_v(t_end) - x_v(t_start)) . e``, the interval's displacement along ``e``
  (the integral the paper's text describes, without the end-point sampling).

All three are multiplied by ``reward.low_factor`` (0.5) when the kite height at the end of the
interval is ``<= reward.low_height`` (10 m). Units: metres.

Crash penalty (added once, at the end of an episode that ended by a crash or by a non-finite
state, to the last reward), ``P = reward.crash_penalty``, ``T_p = reward.penalty_time``:

* ``step`` (paper): ``-P`` if the crash time ``t <= T_p`` (200 s), else 0;
* ``linear`` (KP's commented-out alternative): ``-P (1 - t / T_p)`` for ``t < T_p``, else 0.

An interval whose reward is not finite (a numerical blow-up) gets reward 0; the episode then ends
as non-finite with the crash penalty, so no NaN ever reaches the Q table.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit_callee
from kitetow.config import Config
from kitetow.config.rl import REWARD_NAMES
from kitetow.physics.layout import O_DX, O_DY, O_KZ, O_N_STEPS, O_VVX, O_VVY

# ----------------------------------------------------------------------------- parameter vector
RP_COS = 0  # cos of the reward direction [-]
RP_SIN = 1  # sin of the reward direction [-]
RP_DT = 2  # physics step h [s]
RP_LOW_HEIGHT = 3  # kite height at or below which the reward is scaled [m]
RP_LOW_FACTOR = 4  # the scale [-]
RP_PENALTY = 5  # crash penalty magnitude P [m]
RP_PENALTY_TIME = 6  # T_p [s]
RP_LINEAR = 7  # 1: linear-decay penalty, 0: step penalty
RP_CODE = 8  # reward code (index in REWARD_NAMES)
N_RP = 9


@njit_callee
def x_velocity(out: np.ndarray, rp: np.ndarray) -> float:
    """Velocity along the reward direction at the end of the interval x h (n + 1) [m]."""
    v = out[O_VVX] * rp[RP_COS] + out[O_VVY] * rp[RP_SIN]
    return v * rp[RP_DT] * (out[O_N_STEPS] + 1.0)


@njit_callee
def horizontal_speed(out: np.ndarray, rp: np.ndarray) -> float:
    """Horizontal vehicle speed at the end of the interval x h (n + 1) [m]."""
    return np.sqrt(out[O_VVX] ** 2 + out[O_VVY] ** 2) * rp[RP_DT] * (out[O_N_STEPS] + 1.0)


@njit_callee
def displacement(out: np.ndarray, rp: np.ndarray) -> float:
    """Vehicle displacement during the interval along the reward direction [m]."""
    return out[O_DX] * rp[RP_COS] + out[O_DY] * rp[RP_SIN]


@dataclass(frozen=True)
class RewardSpec:
    """A registered reward: its code in the compiled dispatcher, kernel and one-line doc."""

    name: str
    code: int
    kernel: Callable[..., float]
    doc: str


#: Registry; the code is the position in :data:`kitetow.config.rl.REWARD_NAMES`.
REWARDS: dict[str, RewardSpec] = {
    spec.name: spec
    for spec in (
        RewardSpec("x_velocity", 0, x_velocity, "v_v(t_end) . e x h (n+1) (paper code)"),
        RewardSpec("horizontal_speed", 1, horizontal_speed, "|v_v,h(t_end)| x h (n+1)"),
        RewardSpec("displacement", 2, displacement, "interval displacement . e"),
    )
}
if tuple(REWARDS) != REWARD_NAMES:  # pragma: no cover - guarded by tests
    raise RuntimeError(
        f"kitetow.config.rl.REWARD_NAMES {REWARD_NAMES} != registry {tuple(REWARDS)}"
    )


def get_reward(name: str) -> RewardSpec:
    """The registered reward ``name``; ``ValueError`` listing the valid names otherwise."""
    try:
        return REWARDS[name]
    except KeyError:
        raise ValueError(f"unknown reward {name!r}; valid: {', '.join(REWARDS)}") from None


@njit_callee
def decision_reward(out: np.ndarray, rp: np.ndarray) -> float:
    """Reward of one decision [m]: the registered reward ``rp[RP_CODE]``, low-height scaling,
    non-finite values replaced by 0."""
    code = int(rp[RP_CODE])
    if code == 0:
        r = x_velocity(out, rp)
    elif code == 1:
        r = horizontal_speed(out, rp)
    else:
        r = displacement(out, rp)
    if out[O_KZ] <= rp[RP_LOW_HEIGHT]:
        r *= rp[RP_LOW_FACTOR]
    if not np.isfinite(r):
        r = 0.0
    return r


@njit_callee
def crash_penalty(t: float, rp: np.ndarray) -> float:
    """Terminal reward [m] (<= 0) for a crash at episode time ``t`` [s]."""
    tp = rp[RP_PENALTY_TIME]
    if rp[RP_LINEAR] != 0.0:
        if t < tp:
            return -rp[RP_PENALTY] * (1.0 - t / tp)
        return 0.0
    if t <= tp:
        return -rp[RP_PENALTY]
    return 0.0


def reward_params(config: Config) -> NDArray[np.float64]:
    """The reward parameter vector (``RP_*``) of ``config``."""
    rc = config.reward
    spec = get_reward(rc.name)
    rp = np.zeros(N_RP)
    rp[RP_COS] = math.cos(rc.direction_rad)
    rp[RP_SIN] = math.sin(rc.direction_rad)
    rp[RP_DT] = config.integrator.dt
    rp[RP_LOW_HEIGHT] = rc.low_height
    rp[RP_LOW_FACTOR] = rc.low_factor
    rp[RP_PENALTY] = rc.crash_penalty
    rp[RP_PENALTY_TIME] = rc.penalty_time
    rp[RP_LINEAR] = 1.0 if rc.penalty_schedule == "linear" else 0.0
    rp[RP_CODE] = float(spec.code)
    return rp


def reward_value(out: NDArray[np.float64], config: Config) -> float:
    """Python helper: the reward of one decision's diagnostics ``out`` under ``config`` [m]."""
    return float(decision_reward(np.asarray(out, dtype=np.float64), reward_params(config)))


def penalty_value(t: float, config: Config) -> float:
    """Python helper: the terminal reward for a crash at time ``t`` [s] under ``config`` [m]."""
    return float(crash_penalty(float(t), reward_params(config)))


__all__ = [
    "N_RP",
    "REWARDS",
    "RewardSpec",
    "crash_penalty",
    "decision_reward",
    "displacement",
    "get_reward",
    "horizontal_speed",
    "penalty_value",
    "reward_params",
    "reward_value",
    "x_velocity",
]
