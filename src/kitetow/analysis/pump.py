"""Pumping runs: SARSA training in a run directory, the evaluation against the hand-written
controllers, Loyd's limit, and the figures (``kitetow pump train | evaluate``).

A pumping run directory holds ``config.toml``, ``checkpoint.npz`` (the trainer state and every
episode's metrics so far, written atomically after each chunk: a stopped run continues with
``--resume``, bit-identical to an uninterrupted one), ``q_table.npz`` at the end, and from the
evaluation ``results.json``, ``learning_curve.png`` and ``cycle.png`` / ``cycle_feedback.png``
(one flight: the 3-D path coloured by reel power, L(t) and P(t)).
"""

from __future__ import annotations

import json
import math
import signal
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from kitetow._io import open_npz, write_json
from kitetow._plotting import moving_average
from kitetow._progress import BAR, ELAPSED, REMAINING, Bars
from kitetow._run_files import CHECKPOINT_FILE, CONFIG_FILE, Q_TABLE_FILE
from kitetow.config import Config, PumpConfig, dump_config, load_config
from kitetow.config.wind_spec import WindSpec, wind_json
from kitetow.physics.layout import STATUS_NAMES
from kitetow.pump_baseline import (
    CycleStats,
    FeedbackController,
    PumpController,
    baseline_cycles,
    feedback_cycles,
    record_cycles,
)
from kitetow.rl.pump_trainer import (
    N_PM,
    PM_CRASHED,
    PM_DURATION,
    PM_WORK,
    REC_ENERGY,
    REC_L,
    REC_T,
    REC_X,
    REC_Y,
    REC_Z,
    PumpTrainer,
    PumpTrainerState,
)
from kitetow.rl.trainer import atomic_savez

if TYPE_CHECKING:
    from matplotlib.figure import Figure

RESULTS_FILE = "results.json"
LEARNING_CURVE_PNG = "learning_curve.png"
CYCLE_PNG = "cycle.png"
CYCLE_FEEDBACK_PNG = "cycle_feedback.png"


class PumpRunError(ValueError):
    """A pumping run directory that cannot be used as asked (message names the path)."""


# ----------------------------------------------------------------------------- Loyd
def loyd_limit(config: Config) -> dict[str, float]:
    """Loyd's crosswind limit for the kite of ``config`` in its wind speed at the kite's
    height-independent reference (|wind.velocity| of a constant wind; else ``nan``).

    P = 1/2 rho A C_R (1 + E^2) v_w^3 f (1 - f)^2 at f = 1/3, maximised over the aero table
    (``docs/physics.md``, "Loyd's limit"). Returns the power [W], the attack angle [deg] and
    the wind speed [m/s].
    """
    w = config.wind
    v = float(np.linalg.norm(getattr(w, "velocity", (math.nan,) * 3)))
    rho, area = config.atmosphere.air_density, config.kite.area
    best, best_alpha = -math.inf, math.nan
    for a, cl, cd in zip(config.aero.alpha_deg, config.aero.cl, config.aero.cd, strict=True):
        e = cl / cd
        p = 0.5 * rho * area * math.hypot(cl, cd) * (1.0 + e * e) * v**3 * (4.0 / 27.0)
        if p > best:
            best, best_alpha = p, a
    return {"power_w": best, "alpha_deg": best_alpha, "wind_speed_m_s": v}


# ----------------------------------------------------------------------------- training
def _stats_dict(stats: CycleStats) -> dict[str, Any]:
    d = asdict(stats)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def check_pump_config(config: Config) -> Config:
    """``config`` with a ``[pump]`` section (the defaults if it had none)."""
    if config.pump is None:
        return config.replace(pump=PumpConfig())
    return config


def train_pump(
    run_dir: Path,
    config: Config | None = None,
    *,
    resume: bool = False,
    chunk_episodes: int = 100,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> tuple[str, PumpTrainerState]:
    """Train (or with ``resume`` continue) the pumping SARSA run in ``run_dir``.

    A new run writes ``config.toml`` first. After every chunk of ``chunk_episodes`` episodes
    the state and metrics go to ``checkpoint.npz``; Ctrl-C or SIGTERM stops after the chunk
    in progress (returns ``"interrupted"``). At the end ``q_table.npz`` is written
    (``"complete"``).
    """
    run_dir = Path(run_dir)
    ckpt = run_dir / CHECKPOINT_FILE
    if resume:
        if not (run_dir / CONFIG_FILE).exists():
            raise PumpRunError(f"{run_dir}: no {CONFIG_FILE}; not a pumping run directory")
        config = load_config(run_dir / CONFIG_FILE)
    else:
        if config is None:
            raise PumpRunError("a new pumping run needs a configuration")
        if (run_dir / CONFIG_FILE).exists():
            raise PumpRunError(
                f"{run_dir}: already holds a run; continue it with: kitetow pump train "
                f"--resume {run_dir}"
            )
        config = check_pump_config(config)
        run_dir.mkdir(parents=True, exist_ok=True)
        dump_config(config, run_dir / CONFIG_FILE)
    trainer = PumpTrainer(config)
    parts: list[NDArray[np.float64]] = []
    if resume and ckpt.exists():
        with open_npz(ckpt) as z:
            state = PumpTrainerState.from_arrays(z)
            parts.append(np.array(z["metrics"]).reshape(-1, N_PM))
    else:
        state = trainer.init_state()
    stop = {"flag": False}

    def _handler(signum: int, frame: Any) -> None:
        stop["flag"] = True

    old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    budget = trainer.budget
    t0 = time.monotonic()
    try:
        with Bars(
            progress, "[progress.description]{task.description}", BAR,
            "{task.percentage:>3.0f}%", "{task.fields[power]}", ELAPSED, REMAINING, stderr=True,
        ) as bars:  # fmt: skip
            task = bars.add_task("pump SARSA", total=budget, completed=state.decisions, power="")
            while state.decisions < budget and not stop["flag"]:
                m = trainer.run_chunk(state, chunk_episodes)
                parts.append(m)
                _save_checkpoint(ckpt, state, parts)
                if len(m):
                    p = float(np.sum(m[:, PM_WORK]) / np.sum(m[:, PM_DURATION]))
                    bars.update(task, completed=state.decisions, power=f"{p / 1e3:7.2f} kW")
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    wall = time.monotonic() - t0
    if state.decisions < budget:
        log(f"interrupted after {state.episodes} episodes; continue with --resume {run_dir}")
        return "interrupted", state
    atomic_savez(run_dir / Q_TABLE_FILE, {"q": state.q, "visits": state.visits})
    log(f"trained {state.decisions} decisions, {state.episodes} episodes in {wall:.0f} s")
    return "complete", state


def _save_checkpoint(path: Path, state: PumpTrainerState, parts: list[NDArray[np.float64]]) -> None:
    arrays = state.arrays()
    arrays["metrics"] = np.concatenate(parts) if parts else np.zeros((0, N_PM))
    atomic_savez(path, arrays)


def load_pump_run(run_dir: Path) -> tuple[Config, PumpTrainerState, NDArray[np.float64]]:
    """The configuration, the last checkpointed state and the episode metrics of a run."""
    run_dir = Path(run_dir)
    for name in (CONFIG_FILE, CHECKPOINT_FILE):
        if not (run_dir / name).exists():
            raise PumpRunError(f"{run_dir}: no {name}; not a pumping run directory")
    config = load_config(run_dir / CONFIG_FILE)
    with open_npz(run_dir / CHECKPOINT_FILE) as z:
        state = PumpTrainerState.from_arrays(z)
        metrics = np.array(z["metrics"]).reshape(-1, N_PM)
    return config, state, metrics


# ----------------------------------------------------------------------------- evaluation
def evaluate_pump(
    run_dir: Path,
    *,
    seed: int = 0,
    duration: float | None = None,
    log: Callable[[str], None] = print,
    episodes: int = 1,
) -> dict[str, Any]:
    """Fly the greedy policy, the feedback controller and the static pattern for one episode
    each (``pump.duration`` or ``duration`` [s] long); write ``results.json``, the learning
    curve and the cycle figures into ``run_dir``. With ``episodes`` N > 1 the policy and the
    feedback controller also fly the episodes of seeds ``seed .. seed + N - 1``, summarised
    in ``over_episodes`` (:func:`episodes_summary`). Returns the results."""
    run_dir = Path(run_dir)
    config, state, metrics = load_pump_run(run_dir)
    trainer = PumpTrainer(config)
    dt = config.control.decision_interval
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise PumpRunError(f"duration = {duration!r}: expected a finite number of seconds > 0")
    if episodes < 1:
        raise PumpRunError(f"episodes = {episodes!r}: expected an integer >= 1")
    seeds = [seed + i for i in range(episodes)]

    def fly(**controller: Any) -> list[tuple[CycleStats, NDArray[np.float64]]]:
        flights = []
        for s in seeds:
            r = trainer.rollout(seed=s, duration=duration, **controller)
            flights.append((record_cycles(r, dt, STATUS_NAMES[trainer.last_status]), r))
        return flights

    flights = fly(q=state.q)
    fb_flights = fly(feedback=FeedbackController().as_array())
    learned, rec = flights[0]
    feedback, fb_rec = fb_flights[0]
    static = baseline_cycles(
        config, PumpController(), wind=trainer.wind, seed=seed, duration=duration
    )
    pc = config.pump or PumpConfig()
    results: dict[str, Any] = {
        "decisions": state.decisions,
        "episodes": state.episodes,
        "budget_decisions": trainer.budget,
        "seed": state.seed,
        "episode_duration_s": pc.duration,
        "evaluation_duration_s": pc.duration if duration is None else duration,
        "learned": _stats_dict(learned),
        "learned_episode_mean_power_w": float(np.sum(rec[:, REC_ENERGY]) / rec[-1, REC_T]),
        "feedback": _stats_dict(feedback),
        "feedback_episode_mean_power_w": float(np.sum(fb_rec[:, REC_ENERGY]) / fb_rec[-1, REC_T]),
        "static": _stats_dict(static),
        "loyd": loyd_limit(config),
        "training_crash_fraction_last_100": float(np.mean(metrics[-100:, PM_CRASHED]))
        if len(metrics)
        else None,
    }
    _over_episodes(results, seeds, flights, fb_flights)
    write_json(run_dir / RESULTS_FILE, results)
    _save(learning_curve(metrics, window=max(1, min(200, len(metrics) // 10 or 1))),
          run_dir / LEARNING_CURVE_PNG)  # fmt: skip
    _save(cycle_figure(rec, "learned (greedy SARSA)"), run_dir / CYCLE_PNG)
    _save(cycle_figure(fb_rec, "feedback controller"), run_dir / CYCLE_FEEDBACK_PNG)
    for name, st in (("learned", learned), ("feedback", feedback), ("static", static)):
        log(summary_line(name, st))
    _log_over_episodes(results, log)
    lo = results["loyd"]
    log(f"Loyd's limit: {lo['power_w'] / 1e3:.1f} kW (alpha {lo['alpha_deg']:g} deg, f = 1/3)")
    return results


DEEP_RESULTS_FILE = "pump_results.json"


def evaluate_pump_deep(
    run_dir: Path,
    *,
    seed: int = 0,
    duration: float | None = None,
    log: Callable[[str], None] = print,
    model: str | None = None,
    test_wind: WindSpec | None = None,
    out_dir: str | Path | None = None,
    stochastic: bool | None = None,
    episodes: int = 1,
) -> dict[str, Any]:
    """Evaluate a deep-RL run of the pumping task (``deeprl.task = "pump"``) as
    :func:`evaluate_pump` evaluates a SARSA run: its model flies
    the evaluation episode of ``kitetow pump evaluate`` (same ``seed`` and ``duration`` [s]:
    the same start and wind stream, :func:`kitetow.pump_baseline.fly_policy`), next to the
    feedback controller on that episode and the static pattern; writes ``pump_results.json``
    and ``cycle.png`` into ``run_dir``. ``model``: ``"final"`` or ``"best"``, by default the
    run's ``deeprl.select``; ``stochastic``: draw the model's actions from its distribution
    (:func:`kitetow.deeprl.evaluate.block_actor`), default the run's ``deeprl.stochastic``.
    With ``episodes`` N > 1 the model and the feedback controller also fly the episodes of
    seeds ``seed .. seed + N - 1`` (the model's side by side,
    :func:`kitetow.pump_baseline.fly_policies`) and ``over_episodes`` summarises them
    (:func:`episodes_summary`); the rest describes the first. With ``test_wind`` every
    controller flies that wind instead of
    the run's (the same start and seed) and the files go to ``out_dir`` (required; checked
    with :func:`kitetow.analysis.evaluation.check_eval_dir` by the caller), with
    ``wind.json`` naming the run and the wind. Returns the results (mean cycle power [W],
    ..., ``wind``: the wind flown)."""
    from kitetow.deeprl.evaluate import fly_pump_model, load_deep_policy
    from kitetow.runs import load_run_config
    from kitetow.wind import make_wind

    run_dir = Path(run_dir)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise PumpRunError(f"duration = {duration!r}: expected a finite number of seconds > 0")
    config = load_run_config(run_dir)
    if config.deeprl is None or config.deeprl.task != "pump":
        raise PumpRunError(f"{run_dir}: not a deep-RL run of the pumping task (deeprl.task)")
    algo = config.deeprl.algo
    dest = run_dir
    if test_wind is not None:
        if out_dir is None:
            raise ValueError("out_dir: needed with test_wind (never the run directory)")
        config = test_wind.config_for(config)
        dest = Path(out_dir)
    elif out_dir is not None:
        raise ValueError("out_dir: only with test_wind (the run's own results are in the run)")
    if episodes < 1:
        raise PumpRunError(f"episodes = {episodes!r}: expected an integer >= 1")
    policy = load_deep_policy(run_dir, model=model, stochastic=stochastic)
    seeds = [seed + i for i in range(episodes)]
    wind = make_wind(config.wind)  # built (a gridded flow read) once for every flight
    flights = fly_pump_model(
        config,
        policy.model,
        policy.stochastic,
        policy.action,
        seeds,
        wind=wind,
        duration=duration,
    )
    fb_flights = [feedback_cycles(config, wind=wind, seed=s, duration=duration) for s in seeds]
    learned, rec = flights[0]
    feedback, fb_rec = fb_flights[0]
    static = baseline_cycles(config, PumpController(), wind=wind, seed=seed, duration=duration)
    pc = config.pump or PumpConfig()
    results: dict[str, Any] = {
        "algo": algo,
        "model": policy.meta.get("model"),
        "model_sha256": policy.model_sha256,
        "actions": "stochastic" if policy.stochastic else "deterministic",
        "action": policy.action,
        "seed": seed,
        "evaluation_duration_s": pc.duration if duration is None else duration,
        "learned": _stats_dict(learned),
        "learned_episode_mean_power_w": float(np.sum(rec[:, REC_ENERGY]) / rec[-1, REC_T]),
        "feedback": _stats_dict(feedback),
        "feedback_episode_mean_power_w": float(np.sum(fb_rec[:, REC_ENERGY]) / fb_rec[-1, REC_T]),
        "static": _stats_dict(static),
        "loyd": loyd_limit(config),
        "wind": json.loads(wind_json(config)),
    }
    _over_episodes(results, seeds, flights, fb_flights)
    if test_wind is not None:
        from kitetow.analysis.evaluation import EVAL_WIND_FILE, wind_record

        dest.mkdir(parents=True, exist_ok=True)
        write_json(dest / EVAL_WIND_FILE, wind_record(run_dir, test_wind.name, config))
    write_json(dest / DEEP_RESULTS_FILE, results)
    _save(cycle_figure(rec, f"learned ({algo.upper()})"), dest / CYCLE_PNG)
    for name, st in (("learned", learned), ("feedback", feedback), ("static", static)):
        log(summary_line(name, st))
    _log_over_episodes(results, log)
    return results


Flights = list[tuple[CycleStats, NDArray[np.float64]]]


def _over_episodes(
    results: dict[str, Any], seeds: list[int], learned: Flights, feedback: Flights
) -> None:
    """Add ``over_episodes`` (the seeds, :func:`episodes_summary` of the learned policy's and
    the feedback controller's flights) to ``results`` when there is more than one episode."""
    if len(seeds) > 1:
        t_ep = results["evaluation_duration_s"]
        results["over_episodes"] = {
            "seeds": seeds,
            "learned": episodes_summary(learned, t_ep),
            "feedback": episodes_summary(feedback, t_ep),
        }


def _log_over_episodes(results: dict[str, Any], log: Callable[[str], None]) -> None:
    for name, over in results.get("over_episodes", {}).items():
        if name != "seeds":
            log(episodes_line(name, over))


def episodes_summary(flights: Flights, duration: float) -> dict[str, Any]:
    """What several episodes of one controller show (the columns of docs/pump.md's tables):
    how many flew to the end, the mean reel power over the full ``duration`` [s] (the reel
    energy of the episode divided by ``duration``, so a crash ends the energy, not the time;
    averaged over the episodes) [W], the range of the mean cycle power of the episodes that
    flew to the end [W] and their peak tensions [N], and the crash times [s]."""
    done = [st for st, _ in flights if st.status == "time_limit" and st.n_cycles > 0]
    crashed = [st.flight_time for st, _ in flights if st.status != "time_limit"]

    def span(values: list[float]) -> list[float] | None:
        return [float(min(values)), float(max(values))] if values else None

    return {
        "episodes": len(flights),
        "to_the_end": sum(st.status == "time_limit" for st, _ in flights),
        "mean_power_w": float(
            np.mean([np.sum(rec[:, REC_ENERGY]) / duration for _, rec in flights])
        ),
        "cycle_power_w": span([st.mean_power for st in done]),
        "peak_tension_n": span([st.peak_tension for st in done]),
        "crash_times_s": [float(t) for t in crashed],
    }


def episodes_line(name: str, over: dict[str, Any]) -> str:
    """One line of :func:`episodes_summary`."""
    cyc = over["cycle_power_w"]
    line = (
        f"{name:>9}: {over['to_the_end']}/{over['episodes']} episodes to the end, mean power "
        f"{over['mean_power_w']:9.1f} W over the episode"
    )
    if cyc:
        line += f", cycle power {cyc[0]:.0f}-{cyc[1]:.0f} W"
    crashes = [f"{t:.3g}" for t in sorted(over["crash_times_s"])]
    if crashes:
        at = crashes[0] if crashes[0] == crashes[-1] else f"{crashes[0]}-{crashes[-1]}"
        line += f", {len(crashes)} crashed at {at} s"
    return line


def summary_line(name: str, st: CycleStats) -> str:
    """One line of cycle statistics."""
    return (
        f"{name:>9}: {st.status}, {st.n_cycles} cycles, mean cycle power {st.mean_power:9.1f} W, "
        f"{st.energy_per_cycle:10.0f} J/cycle, peak tension {st.peak_tension:8.0f} N, "
        f"reel out/in {st.reel_out_time:.2f}/{st.reel_in_time:.2f} s per cycle"
    )


def _save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=110)


# ----------------------------------------------------------------------------- figures
def learning_curve(metrics: NDArray[np.float64], window: int = 200) -> Figure:
    """Mean reel power of each training episode [W] (dots, crashes red) and its moving
    average over ``window`` episodes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.add_subplot()
    dur = np.maximum(metrics[:, PM_DURATION], 1e-9)
    p = metrics[:, PM_WORK] / dur / 1e3
    ep = np.arange(1, len(p) + 1)
    bad = metrics[:, PM_CRASHED] == 1
    ax.plot(ep[~bad], p[~bad], ".", ms=1.5, color="C0", alpha=0.4, label="episode")
    ax.plot(ep[bad], p[bad], ".", ms=1.5, color="tab:red", alpha=0.5, label="episode (crash)")
    ax.plot(ep, moving_average(p, window), color="C3", lw=1.8, label=f"moving average ({window})")
    ax.set(xlabel="training episode", ylabel="mean reel power of the episode [kW]")
    ax.set_title("pumping SARSA: learning curve")
    ax.legend(loc="lower right")
    return fig


def cycle_figure(rec: NDArray[np.float64], title: str) -> Figure:
    """One flight: the 3-D path coloured by the reel power, L(t) and P(t)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.6), layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    ax3 = fig.add_subplot(gs[:, 0], projection="3d")
    t = rec[:, REC_T]
    dt = np.diff(np.concatenate([[0.0], t]))
    power = rec[:, REC_ENERGY] / np.maximum(dt, 1e-12) / 1e3
    lim = float(np.max(np.abs(power))) if len(power) else 1.0
    sc = ax3.scatter(
        rec[:, REC_X], rec[:, REC_Y], rec[:, REC_Z], c=power, cmap="coolwarm", s=2,
        vmin=-lim, vmax=lim,
    )  # fmt: skip
    ax3.set(xlabel="x (downwind) [m]", ylabel="y [m]", zlabel="z [m]")
    fig.colorbar(sc, ax=ax3, shrink=0.6, label="reel power P = T v_r [kW]")
    ax_l = fig.add_subplot(gs[0, 1])
    ax_l.plot(t, rec[:, REC_L], color="C0")
    ax_l.set(ylabel="tether length L [m]")
    ax_p = fig.add_subplot(gs[1, 1], sharex=ax_l)
    ax_p.plot(t, power, color="C3", lw=0.8)
    ax_p.axhline(0.0, color="k", lw=0.5)
    ax_p.set(xlabel="time [s]", ylabel="P [kW]")
    fig.suptitle(title)
    return fig


__all__ = [
    "PumpRunError", "cycle_figure", "evaluate_pump", "learning_curve", "load_pump_run",
    "loyd_limit", "summary_line", "train_pump",
]  # fmt: skip
