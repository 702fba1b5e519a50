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

The package has one job per module; every name is importable from :mod:`kitetow.env`:
``spaces`` (feature codes, result and control vectors, action modes, info keys), ``kernels``
(the compiled step and reset), ``setup`` (:class:`EnvSetup`, the validated options) and
``environment`` (:class:`KiteTowEnv`).
"""

from __future__ import annotations

from kitetow._rng import kernel_stream, kernel_streams
from kitetow.env.environment import (
    KiteTowEnv,
)
from kitetow.env.kernels import (
    FeatureBundle,
    box_controls,
    box_features,
    env_step,
    reset_result,
    set_controls,
    step_result,
)
from kitetow.env.setup import (
    EnvSetup,
)
from kitetow.env.spaces import (
    ACTION_MODES,
    AP_BOX,
    AP_MAX_DALPHA,
    AP_MAX_DPSI,
    BOX_FEATURES,
    C_ALPHA,
    C_PSI,
    DEEP_FEATURES,
    DEFAULT_FEATURES,
    F_ALPHA,
    F_BETA,
    F_KITE_HEIGHT,
    F_KITE_VX,
    F_KITE_VY,
    F_KITE_VZ,
    F_KITE_X_REL,
    F_KITE_Y_REL,
    F_PSI,
    F_TIME,
    F_VEHICLE_VX,
    F_VEHICLE_VY,
    N_AP,
    N_CTRL,
    N_V,
    RESET_INFO_FLOATS,
    STEP_INFO_FLOATS,
    V_ALPHA,
    V_BETA,
    V_DX,
    V_DY,
    V_KZ,
    V_N_STEPS,
    V_OBS,
    V_PENALTY,
    V_POWER,
    V_PSI,
    V_REWARD,
    V_TIME,
    V_VVX,
    V_VVY,
    V_VX,
    V_VY,
    V_WIND_T0,
    V_X0,
    V_Y0,
    Obs,
)

__all__ = [
    "ACTION_MODES",
    "AP_BOX",
    "AP_MAX_DALPHA",
    "AP_MAX_DPSI",
    "BOX_FEATURES",
    "C_ALPHA",
    "C_PSI",
    "DEEP_FEATURES",
    "DEFAULT_FEATURES",
    "F_ALPHA",
    "F_BETA",
    "F_KITE_HEIGHT",
    "F_KITE_VX",
    "F_KITE_VY",
    "F_KITE_VZ",
    "F_KITE_X_REL",
    "F_KITE_Y_REL",
    "F_PSI",
    "F_TIME",
    "F_VEHICLE_VX",
    "F_VEHICLE_VY",
    "N_AP",
    "N_CTRL",
    "N_V",
    "RESET_INFO_FLOATS",
    "STEP_INFO_FLOATS",
    "V_ALPHA",
    "V_BETA",
    "V_DX",
    "V_DY",
    "V_KZ",
    "V_N_STEPS",
    "V_OBS",
    "V_PENALTY",
    "V_POWER",
    "V_PSI",
    "V_REWARD",
    "V_TIME",
    "V_VVX",
    "V_VVY",
    "V_VX",
    "V_VY",
    "V_WIND_T0",
    "V_X0",
    "V_Y0",
    "EnvSetup",
    "FeatureBundle",
    "KiteTowEnv",
    "Obs",
    "box_controls",
    "box_features",
    "env_step",
    "kernel_stream",
    "kernel_streams",
    "reset_result",
    "set_controls",
    "step_result",
]
