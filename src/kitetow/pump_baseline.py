"""Hand-written pumping controllers and the cycle statistics of a flight.

Two controllers, both flying the compiled pumping decision:

* :class:`FeedbackController` (the baseline to beat, :func:`feedback_cycles`): a figure eight
  steered by feedback on the kite's heading (the bank follows the heading error towards one
  of two aim points that switch side with hysteresis on the azimuth), high lift-to-drag while
  reeling out, then a depowering hold at the highest attack angle and a slow reel-in, the
  phases switched on the tether length and the kite's speed. It runs in the compiled episode
  loop of :mod:`kitetow.rl.pump_trainer`, so it flies the same episodes as the learned policy
  and its statistics come from the same records (:func:`record_cycles`).
* :class:`PumpController` ("static", :func:`baseline_cycles`): a fixed pattern through
  ``kitetow/KitePump-v0`` (attack angle and bank targets per phase).

:class:`CycleStats` holds the mean cycle power, energy per cycle, peak tension and the
reel-out / reel-in time split.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._rng import seed_states
from kitetow.config import Config, PumpConfig, load_config
from kitetow.physics.layout import RUNNING, STATUS_NAMES
from kitetow.physics.pump import (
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
    Q_VC,
    Q_VR,
    REEL_HOLD,
    REEL_IN,
    REEL_OUT,
    reel_class,
)
from kitetow.pump_env import (
    N_PUMP_OBS,
    N_PV,
    KitePumpEnv,
    grid_angles,
    pump_env_step,
    pump_result,
)
from kitetow.rl.pump_trainer import (
    FB_AMP,
    FB_GAIN,
    FB_IA_IN,
    FB_IA_OUT,
    FB_L_HIGH,
    FB_L_LOW,
    FB_SETTLE,
    FB_V_STALL,
    N_FB,
    N_G,
    N_REC,
    REC_ACTION,
    REC_ENERGY,
    REC_L,
    REC_REEL,
    REC_SPEED,
    REC_T,
    REC_T_MAX,
    REC_TENSION,
    REC_VR,
    REC_X,
    REC_Y,
    REC_Z,
    PumpTrainer,
    start_rollout,
)
from kitetow.wind.base import WindSource


def pump_preset() -> Config:
    """The pumping preset ``kitetow/config/defaults/pump.toml`` (default wind, 0.05 s
    decisions, 1 deg bank steps, reel out 3 m/s, reel in 2 m/s; ``docs/pump.md``)."""
    path = resources.files("kitetow") / "config" / "defaults" / "pump.toml"
    with resources.as_file(path) as p:
        return load_config(p)


@dataclass(frozen=True)
class PumpController:
    """The baseline's fixed pattern. Angles are indices into the aero table (alpha) and the
    bank-angle grid (psi); lengths in m; the phase switches on the tether length.

    Defaults (the best of a few patterns flown in the default 12 m/s wind): a static kite
    (psi = 0) at alpha = 16 deg for reeling out and 6 deg for reeling in, the tether pumped
    between 40 and 70 m at 1 m/s out and 1.5 m/s in: about +28 W net over 300 s. Crosswind loops with a fixed bank (|psi| >= 3 deg) crashed
    within 10 s in every pattern tried: the 1 kg, 5 m^2 kite turns on loops of ~6 m radius at
    3 deg bank and drifts into the ground without feedback.
    """

    alpha_out: int = 5  # attack-angle index while reeling out (16 deg, C_L 1.08)
    alpha_in: int = 0  # attack-angle index while reeling in (6 deg, C_L 0.65)
    psi_out: int = 0  # bank amplitude while reeling out, in grid steps from psi = 0
    psi_in: int = 0  # bank while reeling in, in grid steps from psi = 0
    bank_half_period: int = 0  # decisions between bank sign changes (0: constant bank)
    length_high: float = 70.0  # switch to reel in at this tether length [m]
    length_low: float = 40.0  # switch to reel out at this tether length [m]
    settle_decisions: int = 40  # decisions with the reel held at the start (launch transient)

    def targets(self, reel_out: bool, k: int, psi_zero: int) -> tuple[int, int]:
        """(alpha index, psi index) the pattern aims at in decision ``k`` of a phase."""
        if not reel_out:
            return self.alpha_in, psi_zero + self.psi_in
        sign = 1
        if self.bank_half_period > 0 and (k // self.bank_half_period) % 2 == 1:
            sign = -1
        return self.alpha_out, psi_zero + sign * self.psi_out


@dataclass(frozen=True)
class CycleStats:
    """What :func:`baseline_cycles` measured (complete cycles only, after the settling)."""

    n_cycles: int  # complete reel-out + reel-in cycles [-]
    mean_power: float  # net reel energy of the complete cycles / their duration [W]
    energy_per_cycle: float  # net reel energy per complete cycle [J]
    peak_tension: float  # highest tension after the settling (launch transient excluded) [N]
    reel_out_time: float  # reel-out time per cycle [s]
    reel_in_time: float  # reel-in time per cycle [s]
    flight_time: float  # time flown [s]
    status: str  # how the flight ended ("time_limit", "crashed", ...)


def _toward(target: int, current: int) -> int:
    return int(np.sign(target - current)) + 1


def baseline_cycles(
    config: Config | None = None,
    controller: PumpController | None = None,
    *,
    wind: WindSource | None = None,
    duration: float | None = None,
    reel_out_speed: float = 1.0,
    reel_in_speed: float = 1.5,
    seed: int = 0,
) -> CycleStats:
    """Fly the baseline controller for one episode and return its cycle statistics.

    ``reel_out_speed`` / ``reel_in_speed`` [m/s] replace those of ``config.pump`` (the static
    kite of the default pattern needs slow reeling: at 4 m/s it falls out of the sky). A
    cycle runs from one switch to reel out to the next. Without a complete cycle the means are
    nan (``n_cycles`` = 0).
    """
    cfg = config or Config()
    pump = (cfg.pump or PumpConfig()).model_dump()
    pump.update(reel_out_speed=reel_out_speed, reel_in_speed=reel_in_speed)
    cfg = cfg.replace(pump=pump)
    ctl = controller or PumpController()
    env = KitePumpEnv(cfg, wind=wind, duration=duration)
    psi_zero = int(np.argmin(np.abs(env.arrays.psi)))
    _, info = env.reset(seed=seed)
    dt_dec = cfg.control.decision_interval
    reel_out = True
    k_phase = 0
    peak = 0.0
    starts: list[tuple[float, float]] = []  # (time, reel work) at each switch to reel out
    out_time = 0.0
    in_time = 0.0
    times_at_cycle: list[tuple[float, float]] = []  # cumulative (out, in) time at each start
    k = 0
    status = "running"
    while True:
        s = env.state
        length = s[Q_L]
        if k >= ctl.settle_decisions:
            if k == ctl.settle_decisions:
                starts.append((info["time"], info["reel_work"]))
                times_at_cycle.append((out_time, in_time))
            elif reel_out and length >= ctl.length_high:
                reel_out, k_phase = False, 0
            elif not reel_out and length <= ctl.length_low:
                reel_out, k_phase = True, 0
                starts.append((info["time"], info["reel_work"]))
                times_at_cycle.append((out_time, in_time))
            ta, tp = ctl.targets(reel_out, k_phase, psi_zero)
            reel = REEL_OUT if reel_out else REEL_IN
            k_phase += 1
        else:
            ta, tp, reel = ctl.alpha_out, psi_zero, REEL_HOLD
        steer = 3 * _toward(ta, int(s[Q_IALPHA])) + _toward(tp, int(s[Q_IPSI]))
        _, _, terminated, truncated, info = env.step(9 * reel + steer)
        if k >= ctl.settle_decisions:
            peak = max(peak, info["peak_tension"])
            if reel == REEL_OUT:
                out_time += dt_dec
            else:
                in_time += dt_dec
        k += 1
        if terminated or truncated:
            status = info["status"]
            break
    n = len(starts) - 1
    if n < 1:
        nan = math.nan
        return CycleStats(0, nan, nan, peak, nan, nan, info["time"], status)
    (t_a, w_a), (t_b, w_b) = starts[0], starts[-1]
    (o_a, i_a), (o_b, i_b) = times_at_cycle[0], times_at_cycle[-1]
    return CycleStats(
        n_cycles=n,
        mean_power=(w_b - w_a) / (t_b - t_a),
        energy_per_cycle=(w_b - w_a) / n,
        peak_tension=peak,
        reel_out_time=(o_b - o_a) / n,
        reel_in_time=(i_b - i_a) / n,
        flight_time=info["time"],
        status=status,
    )


# ----------------------------------------------------------------------------- feedback
@dataclass(frozen=True)
class FeedbackController:
    """The feedback figure-eight controller (module docstring); indices into the aero table
    (alpha) and bank steps from psi = 0, lengths in m.

    Defaults: the best of a grid of 768 flown in the pumping preset (12 m/s; alpha in/out,
    bank limit, gain, length range, stall speed): reel out at alpha = 8 deg (C_L E^2 = 86,
    the second highest of the table; 6 deg crashed), bank up to +-5 steps (+-5 deg) at 4
    steps per radian of heading error, between 50 and 75 m; depower and reel in at
    alpha = 20 deg (C_L E^2 = 26, the lowest: in this model a reeled-in kite flies crosswind
    on the reel speed, so the lowest glide ratio costs least) once the kite is slower than
    60 m/s (at once, mostly: waiting for a slow kite cost more time than it saved energy).
    The aim points are the guidance of ``[pump]``.
    """

    alpha_out: int = 1  # attack-angle index while reeling out (8 deg)
    alpha_in: int = 7  # attack-angle index while depowering and reeling in (20 deg)
    bank_amplitude: int = 5  # largest bank in grid steps from psi = 0 [-]
    gain: float = 4.0  # bank steps per radian of heading error [1/rad]
    length_low: float = 50.0  # switch to reel out at this tether length [m]
    length_high: float = 75.0  # switch to depower at this tether length [m]
    stall_speed: float = 60.0  # reel in once the depowered kite is slower than this [m/s]
    settle_decisions: int = 20  # decisions with the reel held at the start [-]

    def as_array(self) -> NDArray[np.float64]:
        """The parameter vector (``FB_*`` of :mod:`kitetow.rl.pump_trainer`)."""
        fb = np.zeros(N_FB)
        fb[FB_IA_OUT], fb[FB_IA_IN] = self.alpha_out, self.alpha_in
        fb[FB_AMP], fb[FB_GAIN] = self.bank_amplitude, self.gain
        fb[FB_L_LOW], fb[FB_L_HIGH] = self.length_low, self.length_high
        fb[FB_V_STALL], fb[FB_SETTLE] = self.stall_speed, self.settle_decisions
        return fb


def cycle_starts(length: NDArray[np.float64], hysteresis: float = 2.0) -> list[int]:
    """Indices where reel-out cycles start: the minima of the tether length L between a rise
    and a fall of at least ``hysteresis`` [m] each (smaller wiggles do not count). The search
    starts as if reeling out, so the launch (L rising from L_0) starts no cycle."""
    starts: list[int] = []
    rising = True
    l_max = l_min = float(length[0]) if len(length) else 0.0
    i_min = 0
    for i, value in enumerate(length):
        v = float(value)
        if rising:
            if v > l_max:
                l_max = v
            elif v < l_max - hysteresis:
                rising, l_min, i_min = False, v, i
        elif v < l_min:
            l_min, i_min = v, i
        elif v > l_min + hysteresis:
            starts.append(i_min)
            rising, l_max = True, v
    return starts


def record_cycles(
    rec: NDArray[np.float64], dt_decision: float, status: str, hysteresis: float = 2.0
) -> CycleStats:
    """Cycle statistics of a recorded episode (``REC_*`` rows, one per decision).

    Cycles run from one minimum of the tether length to the next (:func:`cycle_starts`, so a
    policy that flickers between reel actions is judged by what the tether does); energy,
    peak tension and the time split are over the complete cycles; the reel-out / reel-in
    times count decisions ending with v_r > 0 / v_r < 0. Without a complete cycle the means
    are nan.
    """
    starts = cycle_starts(rec[:, REC_L], hysteresis)
    t_end = float(rec[-1, REC_T]) if len(rec) else 0.0
    n = len(starts) - 1
    peak_all = float(np.max(rec[:, REC_T_MAX])) if len(rec) else math.nan
    if n < 1:
        nan = math.nan
        return CycleStats(0, nan, nan, peak_all, nan, nan, t_end, status)
    a, b = starts[0] + 1, starts[-1] + 1  # the rows after each minimum
    energy = float(np.sum(rec[a:b, REC_ENERGY]))
    t_a = float(rec[a - 1, REC_T])
    t_b = float(rec[b - 1, REC_T])
    vr = rec[a:b, REC_VR]
    return CycleStats(
        n_cycles=n,
        mean_power=energy / (t_b - t_a),
        energy_per_cycle=energy / n,
        peak_tension=float(np.max(rec[a:b, REC_T_MAX])),
        reel_out_time=float(np.sum(vr > 0.0)) * dt_decision / n,
        reel_in_time=float(np.sum(vr < 0.0)) * dt_decision / n,
        flight_time=t_end,
        status=status,
    )


def feedback_cycles(
    config: Config | None = None,
    controller: FeedbackController | None = None,
    *,
    wind: WindSource | None = None,
    duration: float | None = None,
    seed: int = 0,
) -> tuple[CycleStats, NDArray[np.float64]]:
    """Fly the feedback controller for one episode of ``config`` (default: the pumping preset,
    :func:`pump_preset`); its cycle statistics and the decision records."""
    cfg = pump_preset() if config is None else config
    ctl = controller or FeedbackController()
    trainer = PumpTrainer(cfg, wind)
    rec = trainer.rollout(feedback=ctl.as_array(), seed=seed, duration=duration)
    status = STATUS_NAMES[trainer.last_status]
    return record_cycles(rec, cfg.control.decision_interval, status), rec


def fly_policy(
    config: Config,
    act: Callable[[NDArray[np.float32]], int],
    *,
    wind: WindSource | None = None,
    duration: float | None = None,
    seed: int = 0,
) -> tuple[CycleStats, NDArray[np.float64]]:
    """Fly ``act`` (the ``kitetow/KitePump-v0`` observation -> an action 0..26, e.g. a deep
    policy) for one episode of ``config``: the episode of :meth:`PumpTrainer.rollout` with the
    same ``seed`` and ``duration`` [s] (the start and the wind's stream of
    ``kitetow pump evaluate``, so its statistics sit next to the learned SARSA policy's and the
    feedback controller's). :func:`fly_policies` for one episode; returns the cycle
    statistics and the ``REC_*`` rows."""

    def block(obs: NDArray[np.float32], running: NDArray[np.bool_]) -> list[int]:
        return [int(act(obs[0]))]

    return fly_policies(config, block, [seed], wind=wind, duration=duration)[0]


def fly_policies(
    config: Config,
    act: Callable[[NDArray[np.float32], NDArray[np.bool_]], object],
    seeds: Sequence[int],
    *,
    wind: WindSource | None = None,
    duration: float | None = None,
    action: str = "discrete",
) -> list[tuple[CycleStats, NDArray[np.float64]]]:
    """Fly one episode of :func:`fly_policy` per seed, side by side: at every decision
    ``act(obs, running)`` gets the observations of all the episodes (an ``(n, 14)`` float32
    block; a finished episode keeps its last row, ``running`` is False there) and returns
    ``n`` actions 0..26 (those of finished episodes are ignored), so a model makes one forward
    pass per decision for all of them; with ``action="box"`` ``(n, 3)`` continuous targets
    (alpha [rad], psi [rad], reel command [m/s]) of ``KitePumpEnv(action="box")`` instead
    (recorded with ``REC_REEL`` the reel action the command's sign stands for and
    ``REC_ACTION`` NaN). Every decision of every episode is one call of the
    environment's compiled step (:func:`kitetow.pump_env.pump_env_step`) with that episode's
    own state and streams, so an episode flies as it would alone for the same actions.
    Returns (cycle statistics, ``REC_*`` rows) per seed."""
    trainer = PumpTrainer(config, wind)
    env = KitePumpEnv(config, wind=trainer.wind, duration=duration, action=action)
    box = env.action_mode == "box"
    pa = env.arrays
    _, gp, low, high, tk = env.kernel_constants
    data = tuple(trainer.wind.data)
    n_ep = len(seeds)
    if n_ep < 1:
        raise ValueError("seeds: need at least one episode")
    s, g = np.zeros((n_ep, N_PUMP_STATE)), np.zeros((n_ep, N_G))
    out, res = np.zeros((n_ep, N_PUMP_OUT)), np.zeros((n_ep, N_PV))
    rngs = [seed_states(np.random.SeedSequence(int(sd)), 1)[0].copy() for sd in seeds]
    for i in range(n_ep):
        start_rollout(s[i], g[i], trainer.ic, rngs[i], pa.cl.shape[0], pa.psi.shape[0])
        grid_angles(s[i], pa.alpha, pa.psi)
        pump_result(s[i], g[i], gp, pa.pp, out[i], 0.0, 0.0, False, low, high, tk, res[i])
    n_rows = int(pa.pp.n_max // pa.pp.n_sub) + 2
    rec = np.zeros((n_ep, n_rows, N_REC))
    status = np.full(n_ep, RUNNING, dtype=np.int64)
    n = np.zeros(n_ep, dtype=np.int64)
    running = np.ones(n_ep, dtype=np.bool_)
    obs = res[:, :N_PUMP_OBS].astype(np.float32)
    act_row, ap = np.zeros(3), env.action_params
    while running.any():
        actions = _checked_actions(act(obs, running.copy()), n_ep, box)
        for i in np.flatnonzero(running).tolist():
            si, oi = s[i], out[i]
            if box:
                act_row[:] = actions[i]
            else:
                act_row[0] = a = int(actions[i])
                if not 0 <= a < 27:
                    raise ValueError(
                        f"policy action = {actions[i]!r}: expected an integer in 0..26"
                    )
            status[i] = pump_env_step(
                si, g[i], pa.pp, pa.cl, pa.cd, pa.alpha, pa.psi, act_row, ap, trainer.step,
                trainer.wind.kernel, data, rngs[i], oi, gp, low, high, tk, res[i],
            )  # fmt: skip
            row = rec[i, n[i]]
            row[REC_T], row[REC_X], row[REC_Y], row[REC_Z] = si[Q_T], si[Q_KX], si[Q_KY], si[Q_KZ]
            row[REC_L], row[REC_VR], row[REC_TENSION] = si[Q_L], si[Q_VR], si[Q_TENSION]
            row[REC_T_MAX], row[REC_ENERGY] = oi[PO_T_MAX], oi[PO_ENERGY]
            if box:
                row[REC_REEL], row[REC_ACTION] = float(reel_class(si[Q_VC])), math.nan
            else:
                row[REC_REEL], row[REC_ACTION] = float(a // 9), float(a)
            row[REC_SPEED] = math.sqrt(si[Q_KVX] ** 2 + si[Q_KVY] ** 2 + si[Q_KVZ] ** 2)
            n[i] += 1
            obs[i] = res[i, :N_PUMP_OBS]
            if status[i] != RUNNING or n[i] >= n_rows:
                running[i] = False
    dt = config.control.decision_interval
    return [
        (record_cycles(rec[i, : n[i]], dt, STATUS_NAMES[status[i]]), rec[i, : n[i]].copy())
        for i in range(n_ep)
    ]


def _checked_actions(actions: object, n: int, box: bool) -> NDArray[Any]:
    """A policy's actions for ``n`` episodes: ``(n,)`` (discrete) or ``(n, 3)`` finite
    targets (box), else a ``ValueError`` naming the shape."""
    a = np.asarray(actions)
    if box:
        a = a.astype(np.float64).reshape(n, -1) if a.size == 3 * n else a
        if a.shape != (n, 3) or not np.all(np.isfinite(a)):
            raise ValueError(
                f"policy actions of shape {a.shape}: expected ({n}, 3) finite (alpha [rad], psi "
                "[rad], reel command [m/s]) targets"
            )
        return a
    a = a.reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"policy actions of shape {a.shape}: expected ({n},)")
    return a
