"""What the environment shells exchange with their kernels: the Box features (``F_*``),
the result vector of a step or reset (``V_*``), the control and action-parameter vectors
(``C_*``, ``AP_*``), the action modes and the info keys read from the result vector.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kitetow.physics.layout import (
    STATUS_NAMES,
)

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


def from_unit_box(
    a: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Actions ``a`` of the scaled Box [-1, 1] mapped affinely onto ``[low, high]`` (-1 ->
    low, 1 -> high); the one map of ``deeprl.scale_action``, in training and evaluation."""
    return 0.5 * (high + low) + 0.5 * (high - low) * a
