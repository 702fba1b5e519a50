"""Array layouts shared by every compiled kernel: the state vector, the parameter vector,
the per-decision output vector, and status codes.

The state of one kite + vehicle is a float64 array of length :data:`N_STATE`; its entries are
named by the ``S_*`` constants. Parameters are a float64 array of length :data:`N_PARAM`
(``P_*``), built once from the configuration by :func:`kitetow.physics.params.pack`.
All quantities are SI (m, s, kg, rad).
"""

from __future__ import annotations

# ----------------------------------------------------------------------------- state
S_KX, S_KY, S_KZ = 0, 1, 2  # kite position [m]
S_KVX, S_KVY, S_KVZ = 3, 4, 5  # kite velocity [m/s]
S_VX, S_VY = 6, 7  # vehicle position on the ground, z_v = 0 [m]
S_VVX, S_VVY = 8, 9  # vehicle velocity [m/s]
S_T = 10  # time since the start of the episode [s]
S_TENSION = 11  # tether tension of the last step, positive when pulling [N]
S_SINBETA = 12  # sin(beta) of the last step, beta = arcsin(v_rel,z/|v_rel|) [-]
S_IALPHA = 13  # index into the attack-angle table (an exact small integer) [-]
S_IPSI = 14  # index into the bank-angle table [-]
S_WIND_T0 = 15  # flow-time offset of this episode; the wind sees t + offset [s]
S_N_FALLBACK = 16  # count of steps where no tension branch was consistent [-]
S_STEP = 17  # physics steps done in this episode [-]
S_HELD = 18  # 1 if static friction held the vehicle in the last step, else 0 [-]
S_AKX, S_AKY, S_AKZ = 19, 20, 21  # kite acceleration of the last step [m/s^2]
S_AVX, S_AVY = 22, 23  # vehicle acceleration of the last step [m/s^2]
S_WORK = 24  # work done by the tether on the vehicle in this episode, int T e_r,h . v_v dt [J]
N_STATE = 25

STATE_NAMES: tuple[str, ...] = (
    "kite_x", "kite_y", "kite_z", "kite_vx", "kite_vy", "kite_vz",
    "vehicle_x", "vehicle_y", "vehicle_vx", "vehicle_vy",
    "time", "tension", "sin_beta", "i_alpha", "i_psi", "wind_time_offset",
    "n_tension_fallback", "step", "held",
    "kite_ax", "kite_ay", "kite_az", "vehicle_ax", "vehicle_ay", "tether_work",
)  # fmt: skip

# ----------------------------------------------------------------------------- parameters
P_M_KITE = 0  # kite mass m [kg]
P_M_VEH = 1  # vehicle mass M [kg]
P_AREA = 2  # kite area A [m^2]
P_R = 3  # tether length R [m]
P_MU = 4  # friction coefficient mu [-]
P_RHO = 5  # air density [kg/m^3]
P_G = 6  # gravity [m/s^2]
P_DT = 7  # physics step h [s]
P_Z_CRASH = 8  # crash height [m]
P_V_REST = 9  # at-rest speed threshold [m/s]
P_RAIL = 10  # 1: vehicle on a rail along x, 0: free in x and y
P_STOP_REV = 11  # 1: stop the vehicle when friction would reverse its velocity
P_N_SUB = 12  # physics steps per decision [-]
P_N_MAX = 13  # the episode ends after step N_MAX + 1 (T/h), see docs/physics.md [-]
# Derived by kitetow.physics.params.pack (never set by hand): reciprocals keep divisions
# off the critical path of the step.
P_INV_M_KITE = 14  # 1/m [1/kg]
P_INV_M_VEH = 15  # 1/M [1/kg]
P_INV_R = 16  # 1/R [1/m]
P_HALF_RHO_A = 17  # rho A / 2 [kg/m]
N_PARAM = 18

# ----------------------------------------------------------------------------- decision output
O_N_STEPS = 0  # physics steps integrated in this decision [-]
O_DX = 1  # vehicle displacement during the decision [m]
O_DY = 2
O_VVX = 3  # vehicle velocity at the end of the decision [m/s]
O_VVY = 4
O_KZ = 5  # kite height at the end [m]
O_BETA = 6  # relative-wind angle of the last step [rad]
O_T = 7  # episode time at the end [s]
O_MEAN_POWER = 8  # mean traction power T e_r,h . v_v over the decision [W]
N_OUT = 9

# ----------------------------------------------------------------------------- status
RUNNING = 0  # the episode goes on
CRASHED = 1  # kite height <= crash height
TIME_LIMIT = 2  # the episode reached its duration
NONFINITE = 3  # a non-finite value appeared in the state (numerical blow-up)

STATUS_NAMES: dict[int, str] = {
    RUNNING: "running",
    CRASHED: "crashed",
    TIME_LIMIT: "time_limit",
    NONFINITE: "nonfinite",
}

# step flags (bit set)
FLAG_FALLBACK = 1  # no tension branch was consistent; N = 0 was used
