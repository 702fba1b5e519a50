"""Tabular SARSA on the pumping ground station, in compiled episodes (``kitetow pump train``).

The learner is the towing task's: the same compiled update (:func:`kitetow.rl.sarsa.act_and_learn`,
:func:`~kitetow.rl.sarsa.learn_terminal`, the update order of the paper's code) with the same
schedules (:mod:`kitetow.rl.schedules`, ``[sarsa]``), one environment (K = 1, the paper's
algorithm). Every decision is one call of the compiled pumping decision
(:func:`kitetow.physics.pump.pump_decision`) inside the compiled episode loop
:func:`_pump_train_chunk`; Python only runs chunks of episodes.

**Actions** are those of ``kitetow/KitePump-v0``: 27 = 3 reel commands (in, hold, out) x the 9
towing steering moves (alpha and psi each one grid step down, kept or up).

**Observation** (documented design; ``docs/pump.md``). The state index combines

* the attack-angle index (8) and the bank-angle index (11 with the default grids);
* the *heading error* e, the angle from the kite's velocity on the sphere of radius L to the
  great-circle direction towards an aim point, in 6 bins with edges -90, -22.5, 0, 22.5,
  90 deg. The aim point comes from a fixed guidance (no learning in it): while generating,
  one of the figure eight's two points (azimuth +-``pump.target_azimuth_deg``, elevation
  ``pump.target_elevation_deg``), switched to the other side once the kite has passed the
  azimuth of the current one (hysteresis); while recovering, the point at azimuth 0 and
  elevation ``pump.recovery_elevation_deg``;
* the tether length L in the bins of ``pump.length_edges``;
* the guidance phase: generating after a reel-out action, recovering after a reel-in action,
  unchanged by a hold (2).

So the agent sees where to steer (but not how hard, nor in which direction a bank turns the
kite), how long the tether is and what it last did with the reel: steering, attack angle and
the whole reel-out / reel-in cycle are learned.

**Reward.** The reel energy of the decision, int T v_r dt [J], less the tether it paid out
valued at ``pump.tether_value`` kappa [J/m], divided by ``pump.reward_scale`` (1000 J:
rewards in kJ): r = (E - kappa dL) / scale = int (T - kappa) v_r dt / scale. Over a closed
cycle (L back where it started) the kappa terms cancel and the return is the cycle's energy;
what changes is the credit inside the cycle (reeling in below the tension kappa pays at once,
reeling out pays only above it) and the end of an episode, which is charged for the tether
it leaves paid out (without it, reeling the initial 30 m out once and never in is a good
episode). A crash ends the episode with the terminal reward ``-pump.crash_penalty``.

**Random streams.** ``np.random.SeedSequence(seed)`` spawns the Q-table noise, the agent's
xoshiro stream (action selection) and the environment's stream (a random initial attack or
bank index if ``initial`` says so, the flow-time offset, any wind noise). A seed gives the
same Q table, visits and metrics bit for bit, however the budget is split into chunks.

:func:`rollout` flies one episode with the greedy policy of a Q table or with the hand-written
feedback controller (:mod:`kitetow.pump_baseline`) through the same compiled loop and records
every decision (``REC_*`` columns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee
from kitetow._rng import integer, seed_states, uniform
from kitetow.config import Config, PumpConfig
from kitetow.physics.layout import CRASHED, NONFINITE, RUNNING, TIME_LIMIT
from kitetow.physics.pump import (
    N_PUMP_ACTIONS,
    N_PUMP_OUT,
    N_PUMP_STATE,
    PO_ENERGY,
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
    REEL_HOLD,
    REEL_IN,
    REEL_OUT,
    PumpArrays,
    get_pump_integrator,
    pack_pump,
    pump_decision,
    pump_reset,
)
from kitetow.rl.sarsa import act_and_learn, greedy, init_q, learn_terminal, trace_capacity
from kitetow.rl.schedules import SP_CUTOFF, SP_GAMMA, SP_LAMBDA, schedule_params

# ----------------------------------------------------------------------------- guidance
G_SIDE = 0  # side of the figure eight's current aim point, +1 or -1 [-]
G_PHASE = 1  # guidance phase: 0 generating, 1 recovering [-]
G_CTRL = 2  # the feedback controller's phase: 0 reel out, 1 depower (hold), 2 reel in [-]
N_G = 3

GP_PHI_T = 0  # azimuth of the aim points [rad]
GP_BETA_T = 1  # elevation of the aim points [rad]
GP_BETA_IN = 2  # elevation of the recovery aim point [rad]
N_GP = 3

#: Edges of the heading-error bins [rad]: 6 bins.
HEADING_EDGES: NDArray[np.float64] = np.array(
    [-0.5 * math.pi, -0.125 * math.pi, 0.0, 0.125 * math.pi, 0.5 * math.pi]
)
N_PHASES = 2

# ----------------------------------------------------------------------------- feedback controller
FB_IA_OUT = 0  # attack-angle index while reeling out [-]
FB_IA_IN = 1  # attack-angle index while depowering and reeling in [-]
FB_AMP = 2  # largest bank, in grid steps from psi = 0 [-]
FB_GAIN = 3  # bank steps per radian of heading error [1/rad]
FB_L_LOW = 4  # switch to reel out at this length [m]
FB_L_HIGH = 5  # switch to depower at this length [m]
FB_V_STALL = 6  # depowering ends (reel in) once the kite is slower than this [m/s]
FB_SETTLE = 7  # decisions with the reel held at the start [-]
N_FB = 8

#: Policy codes of :func:`_rollout_kernel`.
POLICY_GREEDY, POLICY_FEEDBACK = 0, 1

# ----------------------------------------------------------------------------- records
REC_T = 0  # time at the end of the decision [s]
REC_X, REC_Y, REC_Z = 1, 2, 3  # kite position [m]
REC_L = 4  # tether length [m]
REC_VR = 5  # reel speed [m/s]
REC_TENSION = 6  # tension of the last step [N]
REC_T_MAX = 7  # peak tension of the decision [N]
REC_ENERGY = 8  # reel energy of the decision [J]
REC_REEL = 9  # reel action (0 in, 1 hold, 2 out) [-]
REC_SPEED = 10  # kite speed [m/s]
REC_ACTION = 11  # action 0..26 [-]
N_REC = 12
REC_NAMES: tuple[str, ...] = (
    "time", "x", "y", "z", "tether_length", "reel_speed", "tension", "peak_tension",
    "energy", "reel", "speed", "action",
)  # fmt: skip

# ----------------------------------------------------------------------------- metrics
PM_RETURN = 0  # return including the crash penalty [reward units]
PM_WORK = 1  # net reel energy of the episode [J]
PM_DURATION = 2  # time flown [s]
PM_CRASHED = 3  # 1 if crashed (or non-finite) [-]
PM_EPS = 4  # exploration probability at the last decision [-]
PM_DECISIONS = 5  # global decision counter at the end [-]
PM_LENGTH = 6  # tether length at the end [m]
N_PM = 7
PM_NAMES: tuple[str, ...] = (
    "return", "reel_work", "duration", "crashed", "eps", "decisions", "tether_length",
)  # fmt: skip

C_DECISIONS, C_EPISODES = 0, 1


@njit_callee
def sphere_kinematics(s: np.ndarray) -> tuple[float, float, float, float]:
    """(azimuth phi, elevation beta, v_phi, v_beta) of the kite [rad, rad, m/s, m/s]: the
    velocity components along the local east and up unit vectors of the tether sphere."""
    x, y, z = s[Q_KX], s[Q_KY], s[Q_KZ]
    rho = math.sqrt(x * x + y * y)
    phi = math.atan2(y, x)
    beta = math.atan2(z, rho)
    cp, sp = math.cos(phi), math.sin(phi)
    cb, sb = math.cos(beta), math.sin(beta)
    vx, vy, vz = s[Q_KVX], s[Q_KVY], s[Q_KVZ]
    v_phi = -sp * vx + cp * vy
    v_beta = -sb * cp * vx - sb * sp * vy + cb * vz
    return phi, beta, v_phi, v_beta


@njit_callee
def heading_error(s: np.ndarray, phi_t: float, beta_t: float) -> float:
    """Angle from the kite's heading to the direction of the aim point (phi_t, beta_t), in
    (-pi, pi] [rad]; positive: the aim lies to the left (counter-clockwise seen from outside)."""
    phi, beta, v_phi, v_beta = sphere_kinematics(s)
    want = math.atan2(beta_t - beta, (phi_t - phi) * math.cos(beta))
    have = math.atan2(v_beta, v_phi)
    e = want - have
    while e > math.pi:
        e -= 2.0 * math.pi
    while e <= -math.pi:
        e += 2.0 * math.pi
    return e


@njit_callee
def update_guidance(s: np.ndarray, g: np.ndarray, gp: np.ndarray, reel: int) -> None:
    """After a decision with reel action ``reel``: the phase (reel out -> generating, reel in
    -> recovering, hold keeps it), then the figure eight's side (switched once the kite is
    past the current aim point's azimuth)."""
    if reel == REEL_OUT:
        g[G_PHASE] = 0.0
    elif reel == REEL_IN:
        g[G_PHASE] = 1.0
    phi = math.atan2(s[Q_KY], s[Q_KX])
    if phi > gp[GP_PHI_T]:
        g[G_SIDE] = -1.0
    elif phi < -gp[GP_PHI_T]:
        g[G_SIDE] = 1.0


@njit_callee
def reset_guidance(g: np.ndarray) -> None:
    """The guidance at an episode start: aim at the +azimuth point, generating, the feedback
    controller reeling out."""
    g[G_SIDE] = 1.0
    g[G_PHASE] = 0.0
    g[G_CTRL] = 0.0


@njit_callee
def pump_reward(energy: float, dl: float, kappa: float, scale: float) -> float:
    """The reward of one decision (module docstring): (E - kappa dL) / scale for the reel
    energy E [J] and the tether paid out dL [m], valued at kappa [J/m]; 0 if not finite. The
    SARSA trainer and ``kitetow/KitePump-v0`` both use it."""
    shaped = energy - kappa * dl
    return shaped / scale if np.isfinite(shaped) else 0.0


@njit_callee
def aim_error(s: np.ndarray, g: np.ndarray, gp: np.ndarray, recovering: bool) -> float:
    """Heading error towards the guidance's aim point (figure eight or recovery) [rad]."""
    if recovering:
        return heading_error(s, 0.0, gp[GP_BETA_IN])
    return heading_error(s, g[G_SIDE] * gp[GP_PHI_T], gp[GP_BETA_T])


@njit_callee
def _bin(x: float, edges: np.ndarray) -> int:
    i = 0
    while i < edges.shape[0] and x >= edges[i]:
        i += 1
    return i


@njit_callee
def pump_observe(
    s: np.ndarray, g: np.ndarray, gp: np.ndarray, l_edges: np.ndarray, n_psi: int
) -> int:
    """The observation index of the state (module docstring)."""
    phase = int(g[G_PHASE])
    e = aim_error(s, g, gp, phase == 1)
    ie = _bin(e, HEADING_EDGES)
    il = _bin(s[Q_L], l_edges)
    n_e = HEADING_EDGES.shape[0] + 1
    n_l = l_edges.shape[0] + 1
    idx = int(s[Q_IALPHA]) * n_psi + int(s[Q_IPSI])
    return ((idx * n_e + ie) * n_l + il) * N_PHASES + phase


def n_observations(n_alpha: int, n_psi: int, n_length_edges: int) -> int:
    """Number of observation states [-]."""
    return n_alpha * n_psi * (HEADING_EDGES.shape[0] + 1) * (n_length_edges + 1) * N_PHASES


@njit_callee
def _toward(target: int, current: int) -> int:
    if target > current:
        return 2
    if target < current:
        return 0
    return 1


@njit_callee
def feedback_action(
    s: np.ndarray, g: np.ndarray, gp: np.ndarray, fb: np.ndarray, k: int, psi_zero: int
) -> int:
    """The hand-written controller's action in decision ``k`` of the episode (updates its
    phase ``g[G_CTRL]``): reel out with the figure-eight guidance until L >= L_high, hold and
    steer to the recovery point until the kite is slower than v_stall, reel in (same aim)
    until L <= L_low. Bank = clip(round(gain e), -amp, amp) grid steps, one step per decision."""
    length = s[Q_L]
    vx, vy, vz = s[Q_KVX], s[Q_KVY], s[Q_KVZ]
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    ph = int(g[G_CTRL])
    if ph == 0 and length >= fb[FB_L_HIGH]:
        ph = 1
    elif ph == 1 and speed < fb[FB_V_STALL]:
        ph = 2
    elif ph == 2 and length <= fb[FB_L_LOW]:
        ph = 0
    g[G_CTRL] = float(ph)
    e = aim_error(s, g, gp, ph > 0)
    amp = int(fb[FB_AMP])
    steps = min(amp, max(-amp, round(fb[FB_GAIN] * e)))
    ia = int(fb[FB_IA_OUT]) if ph == 0 else int(fb[FB_IA_IN])
    reel = REEL_OUT if ph == 0 else (REEL_HOLD if ph == 1 else REEL_IN)
    if k < int(fb[FB_SETTLE]):
        reel = REEL_HOLD
    steer = 3 * _toward(ia, int(s[Q_IALPHA])) + _toward(psi_zero + steps, int(s[Q_IPSI]))
    return 9 * reel + steer


# ----------------------------------------------------------------------------- episode start
@njit_callee
def _start(
    s: np.ndarray,
    g: np.ndarray,
    ic: np.ndarray,
    rng: np.ndarray,
    n_alpha: int,
    n_psi: int,
) -> None:
    """Reset state and guidance: ``ic`` = (L0, theta0, phi0, i_alpha, i_psi, offset range);
    a negative index is drawn uniformly, then the flow-time offset (if the range is > 0)."""
    ia = int(ic[3])
    if ia < 0:
        ia = integer(rng, n_alpha)
    ip = int(ic[4])
    if ip < 0:
        ip = integer(rng, n_psi)
    t0 = 0.0
    if ic[5] > 0.0:
        t0 = uniform(rng) * ic[5]
    pump_reset(s, ic[0], ic[1], ic[2], ia, ip, t0)
    reset_guidance(g)


@njit
def start_rollout(
    s: np.ndarray,
    g: np.ndarray,
    ic: np.ndarray,
    rng: np.ndarray,
    n_alpha: int,
    n_psi: int,
) -> None:
    """The episode start of :meth:`PumpTrainer.rollout` (state and guidance from ``rng``), for
    flights whose actions come from Python (a deep policy)."""
    _start(s, g, ic, rng, n_alpha, n_psi)


# ----------------------------------------------------------------------------- training kernel
@njit
def _pump_train_chunk(
    pp: Any,
    cl: np.ndarray,
    cd: np.ndarray,
    psi: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    gp: np.ndarray,
    l_edges: np.ndarray,
    ic: np.ndarray,
    sp: np.ndarray,
    scale: float,
    kappa: float,
    penalty: float,
    budget: int,
    q: np.ndarray,
    visits: np.ndarray,
    counters: np.ndarray,
    agent_rng: np.ndarray,
    s: np.ndarray,
    g: np.ndarray,
    env_rng: np.ndarray,
    tr_sa: np.ndarray,
    tr_val: np.ndarray,
    tr_pos: np.ndarray,
    tr_n: np.ndarray,
    max_episodes: int,
    metrics: np.ndarray,
) -> int:
    """Run whole episodes (from the start of one) until ``max_episodes`` ended or the budget is
    spent; an episode that the budget interrupts is dropped (not logged, not updated
    terminally). Returns the metric rows written."""
    n_alpha = cl.shape[0]
    n_psi = psi.shape[0]
    out = np.zeros(N_PUMP_OUT)
    rows = 0
    while rows < max_episodes and counters[C_DECISIONS] < budget:
        _start(s, g, ic, env_rng, n_alpha, n_psi)
        obs = pump_observe(s, g, gp, l_edges, n_psi)
        has_prev = False
        s0 = 0
        a0 = 0
        r0 = 0.0
        ret = 0.0
        eps = 0.0
        while True:
            t = counters[C_DECISIONS]
            if t >= budget:
                break
            a, eps, _eta = act_and_learn(
                q, visits, sp, agent_rng, t, obs, has_prev, s0, a0, r0, tr_sa, tr_val, tr_pos,
                tr_n,
            )  # fmt: skip
            counters[C_DECISIONS] = t + 1
            l_before = s[Q_L]
            st = pump_decision(s, pp, cl, cd, psi, a, step, wind, wdata, env_rng, out)
            r = pump_reward(out[PO_ENERGY], s[Q_L] - l_before, kappa, scale)
            ret += r
            if st == RUNNING:
                update_guidance(s, g, gp, a // 9)
                s0, a0, r0 = obs, a, r
                has_prev = True
                obs = pump_observe(s, g, gp, l_edges, n_psi)
                continue
            failed = st in (CRASHED, NONFINITE)
            r_term = -penalty if failed else 0.0
            learn_terminal(q, visits, sp, obs, a, r, r_term, tr_sa, tr_val, tr_pos, tr_n)
            ret += r_term
            metrics[rows, PM_RETURN] = ret
            metrics[rows, PM_WORK] = s[Q_WORK]
            metrics[rows, PM_DURATION] = s[Q_T]
            metrics[rows, PM_CRASHED] = 1.0 if failed else 0.0
            metrics[rows, PM_EPS] = eps
            metrics[rows, PM_DECISIONS] = float(counters[C_DECISIONS])
            metrics[rows, PM_LENGTH] = s[Q_L]
            rows += 1
            counters[C_EPISODES] += 1
            break
    return rows


@njit
def _rollout_kernel(
    pp: Any,
    cl: np.ndarray,
    cd: np.ndarray,
    psi: np.ndarray,
    step: Any,
    wind: Any,
    wdata: Any,
    gp: np.ndarray,
    l_edges: np.ndarray,
    ic: np.ndarray,
    policy: int,
    q: np.ndarray,
    fb: np.ndarray,
    s: np.ndarray,
    g: np.ndarray,
    env_rng: np.ndarray,
    rec: np.ndarray,
) -> int:
    """One episode with the greedy policy of ``q`` (``POLICY_GREEDY``) or the feedback
    controller with parameters ``fb`` (``POLICY_FEEDBACK``), one ``rec`` row per decision.
    Returns the rows written (the last one the end of the episode); ``s`` is the final state."""
    n_alpha = cl.shape[0]
    n_psi = psi.shape[0]
    psi_zero = 0
    for i in range(n_psi):
        if abs(psi[i]) < abs(psi[psi_zero]):
            psi_zero = i
    out = np.zeros(N_PUMP_OUT)
    _start(s, g, ic, env_rng, n_alpha, n_psi)
    n = 0
    while n < rec.shape[0]:
        if policy == POLICY_GREEDY:
            a = greedy(q, pump_observe(s, g, gp, l_edges, n_psi))
        else:
            a = feedback_action(s, g, gp, fb, n, psi_zero)
        st = pump_decision(s, pp, cl, cd, psi, a, step, wind, wdata, env_rng, out)
        update_guidance(s, g, gp, a // 9)
        rec[n, REC_T] = s[Q_T]
        rec[n, REC_X] = s[Q_KX]
        rec[n, REC_Y] = s[Q_KY]
        rec[n, REC_Z] = s[Q_KZ]
        rec[n, REC_L] = s[Q_L]
        rec[n, REC_VR] = s[Q_VR]
        rec[n, REC_TENSION] = s[Q_TENSION]
        rec[n, REC_T_MAX] = out[PO_T_MAX]
        rec[n, REC_ENERGY] = out[PO_ENERGY]
        rec[n, REC_REEL] = float(a // 9)
        rec[n, REC_SPEED] = math.sqrt(s[Q_KVX] ** 2 + s[Q_KVY] ** 2 + s[Q_KVZ] ** 2)
        rec[n, REC_ACTION] = float(a)
        n += 1
        if st != RUNNING:
            break
    return n


# ----------------------------------------------------------------------------- Python side
def guidance_params(pc: PumpConfig) -> NDArray[np.float64]:
    """The guidance vector (``GP_*``) of a ``[pump]`` section [rad]."""
    gp = np.zeros(N_GP)
    gp[GP_PHI_T] = math.radians(pc.target_azimuth_deg)
    gp[GP_BETA_T] = math.radians(pc.target_elevation_deg)
    gp[GP_BETA_IN] = math.radians(pc.recovery_elevation_deg)
    return gp


def _grid_index(value: float | str, grid: tuple[float, ...], key: str) -> int:
    if value == "random":
        return -1
    for i, v in enumerate(grid):
        if abs(v - float(value)) < 1e-9:
            return i
    raise ValueError(f"{key} = {value}: not a value of the grid {list(grid)} [deg]")


def start_params(config: Config, offset_range: float) -> NDArray[np.float64]:
    """(L0, theta0, phi0, i_alpha, i_psi, offset range) of an episode start [m, rad, -, s]."""
    pc = config.pump or PumpConfig()
    ini = config.initial
    return np.array(
        [
            pc.initial_length,
            ini.theta0_rad,
            ini.phi0_rad,
            _grid_index(ini.alpha0_deg, config.aero.alpha_deg, "initial.alpha0_deg"),
            _grid_index(ini.psi0_deg, config.control.psi_deg, "initial.psi0_deg"),
            offset_range,
        ],
        dtype=np.float64,
    )


@dataclass
class PumpTrainerState:
    """What changes during pumping training (Q table, visits, counters, random streams).

    Every episode starts from the reset, so no environment state is carried between chunks.
    """

    q: NDArray[np.float64]  # action values [reward units, kJ]
    visits: NDArray[np.int64]  # selection counts [-]
    counters: NDArray[np.int64]  # global decisions t, completed episodes [-]
    agent_rng: NDArray[np.uint64]  # action selection stream
    env_rng: NDArray[np.uint64]  # the environment's stream
    tr_sa: NDArray[np.int64]  # traced pairs (sarsa_lambda)
    tr_val: NDArray[np.float64]  # their traces [-]
    tr_pos: NDArray[np.int64]  # position of each pair in the list, -1 if none
    tr_n: NDArray[np.int64]  # live traces [-]
    seed: int

    @property
    def decisions(self) -> int:
        """Decisions taken so far [-]."""
        return int(self.counters[C_DECISIONS])

    @property
    def episodes(self) -> int:
        """Completed episodes [-]."""
        return int(self.counters[C_EPISODES])

    def arrays(self) -> dict[str, Any]:
        """The fields as arrays (for ``np.savez``)."""
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        d["seed"] = np.array(self.seed)
        return d

    @classmethod
    def from_arrays(cls, d: Any) -> PumpTrainerState:
        """Inverse of :meth:`arrays`."""
        kw: dict[str, Any] = {f.name: np.array(d[f.name]) for f in fields(cls)}
        kw["seed"] = int(kw["seed"])
        return cls(**kw)


class PumpTrainer:
    """Tabular SARSA on the pumping ground station (module docstring).

    Parameters
    ----------
    config
        The configuration: ``[pump]`` (winch, episode length, reward, guidance, observation),
        ``[sarsa]`` (learner and schedules), ``train.budget_decisions``, ``seed`` and the
        shared kite, aero, control, integrator and wind sections.
    wind
        The wind source (:func:`kitetow.wind.make_wind` of ``config.wind`` if omitted).
    """

    def __init__(self, config: Config, wind: Any = None) -> None:
        if wind is None:
            from kitetow.wind import make_wind

            wind = make_wind(config.wind)
        if config.train.n_envs != 1:
            raise ValueError(
                f"train.n_envs = {config.train.n_envs}: the pumping trainer runs one "
                "environment (expected 1)"
            )
        self.config = config
        self.pc: PumpConfig = config.pump or PumpConfig()
        self.wind = wind
        self.arrays: PumpArrays = pack_pump(config)
        self.step = get_pump_integrator(config.integrator.scheme)
        self.gp = guidance_params(self.pc)
        self.l_edges = np.asarray(self.pc.length_edges, dtype=np.float64)
        self.ic = start_params(config, float(wind.time_offset_range))
        self.sp = schedule_params(config)
        self.budget = int(config.train.budget_decisions)
        self.n_actions = N_PUMP_ACTIONS
        self.n_states = n_observations(
            self.arrays.cl.shape[0], self.arrays.psi.shape[0], self.l_edges.shape[0]
        )

    def init_state(self, seed: int | None = None) -> PumpTrainerState:
        """Q0 (1 + noise xi) of ``[sarsa]``, zero visits, fresh streams from ``seed``
        (default ``config.seed``)."""
        seed = self.config.seed if seed is None else int(seed)
        q_ss, agent_ss, env_ss = np.random.SeedSequence(seed).spawn(3)
        sc = self.config.sarsa
        n_s, n_a = self.n_states, self.n_actions
        cap = trace_capacity(self.sp[SP_GAMMA], self.sp[SP_LAMBDA], self.sp[SP_CUTOFF], n_s * n_a)
        return PumpTrainerState(
            q=np.ascontiguousarray(init_q(n_s, n_a, sc.q0, sc.q0_noise, q_ss)),
            visits=np.zeros((n_s, n_a), dtype=np.int64),
            counters=np.zeros(2, dtype=np.int64),
            agent_rng=seed_states(agent_ss, 1)[0].copy(),
            env_rng=seed_states(env_ss, 1)[0].copy(),
            tr_sa=np.zeros(cap, dtype=np.int64),
            tr_val=np.zeros(cap),
            tr_pos=np.full(n_s * n_a, -1, dtype=np.int64),
            tr_n=np.zeros(1, dtype=np.int64),
            seed=seed,
        )

    def run_chunk(self, state: PumpTrainerState, max_episodes: int) -> NDArray[np.float64]:
        """Advance ``state`` by up to ``max_episodes`` whole episodes (fewer when the budget
        runs out); returns their metrics (rows of ``PM_*``)."""
        if max_episodes < 1:
            raise ValueError(f"max_episodes = {max_episodes}: must be >= 1")
        pa = self.arrays
        metrics = np.zeros((int(max_episodes), N_PM))
        s = np.zeros(N_PUMP_STATE)
        g = np.zeros(N_G)
        n = _pump_train_chunk(
            pa.pp, pa.cl, pa.cd, pa.psi, self.step, self.wind.kernel, tuple(self.wind.data),
            self.gp, self.l_edges, self.ic, self.sp, float(self.pc.reward_scale),
            float(self.pc.tether_value), float(self.pc.crash_penalty), self.budget, state.q,
            state.visits, state.counters, state.agent_rng, s, g, state.env_rng, state.tr_sa, state.tr_val, state.tr_pos,
            state.tr_n, int(max_episodes), metrics,
        )  # fmt: skip
        return metrics[:n]

    def rollout(
        self,
        q: NDArray[np.float64] | None = None,
        feedback: NDArray[np.float64] | None = None,
        *,
        seed: int = 0,
        duration: float | None = None,
    ) -> NDArray[np.float64]:
        """One episode (``pump.duration`` or ``duration`` [s]) with the greedy policy of ``q``
        or, if ``feedback`` (``FB_*``) is given, the feedback controller; the ``REC_*`` rows."""
        if (q is None) == (feedback is None):
            raise ValueError("give exactly one of q (greedy policy) or feedback (controller)")
        cfg = self.config
        pa = pack_pump(cfg, duration) if duration is not None else self.arrays
        n_rows = int(pa.pp.n_max // pa.pp.n_sub) + 2
        rec = np.zeros((n_rows, N_REC))
        s = np.zeros(N_PUMP_STATE)
        g = np.zeros(N_G)
        rng = seed_states(np.random.SeedSequence(seed), 1)[0].copy()
        policy = POLICY_GREEDY if q is not None else POLICY_FEEDBACK
        qq = np.zeros((1, N_PUMP_ACTIONS)) if q is None else np.ascontiguousarray(q)
        fb = np.zeros(N_FB) if feedback is None else np.asarray(feedback, dtype=np.float64)
        if q is not None and q.shape != (self.n_states, self.n_actions):
            raise ValueError(
                f"Q table of shape {q.shape}, expected ({self.n_states}, {self.n_actions})"
            )
        n = _rollout_kernel(
            pa.pp, pa.cl, pa.cd, pa.psi, self.step, self.wind.kernel, tuple(self.wind.data),
            self.gp, self.l_edges, self.ic, policy, qq, fb, s, g, rng, rec,
        )  # fmt: skip
        self.last_status = int(_status_of(s, n, rec, pa))
        return rec[:n]


def _status_of(s: NDArray[np.float64], n: int, rec: NDArray[np.float64], pa: PumpArrays) -> int:
    """The end status of a recorded episode: crashed (height), non-finite, or the time limit."""
    if not np.all(np.isfinite(s[:9])):
        return NONFINITE
    if s[Q_KZ] <= pa.pp.z_crash:
        return CRASHED
    return RUNNING if n == 0 else TIME_LIMIT
