"""A hand-written pumping controller and the cycle statistics of its flight.

The controller flies ``kitetow/KitePump-v0`` (one compiled decision per step): a fixed
steering pattern (attack angle and bank angle targets per phase, the bank optionally
alternating every ``bank_half_period`` decisions), reel out until the tether reaches
``length_high``, reel in until it is back at ``length_low``. :func:`baseline_cycles` returns
the mean cycle power, energy per cycle, peak tension and the reel-out / reel-in time split.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kitetow.config import Config, PumpConfig
from kitetow.physics.pump import Q_IALPHA, Q_IPSI, Q_L, REEL_HOLD, REEL_IN, REEL_OUT
from kitetow.pump_env import KitePumpEnv
from kitetow.wind.base import WindSource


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
