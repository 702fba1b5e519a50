"""Training in a run directory: chunks, checkpoints, signals, the progress bar, resume."""

from __future__ import annotations

import collections
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._io import open_npz, write_json
from kitetow._progress import BAR, ELAPSED, REMAINING, Bars
from kitetow._run_files import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    METRICS_DIR,
    Q_TABLE_CSV,
    Q_TABLE_FILE,
    STATUS_FILE,
    SUMMARY_FILE,
    VISITS_CSV,
    part_name,
)
from kitetow.rl.trainer import Trainer, TrainerState, atomic_savez, concat_metrics
from kitetow.runs.directory import (
    RunError,
    _now,
    _parts,
    _reading,
    load_metrics,
    load_run_config,
    resume_hint,
)


@dataclass(frozen=True)
class RunResult:
    """Outcome of :func:`train_run`."""

    run_dir: Path
    status: str
    episodes: int
    decisions: int
    wall_time: float

    @property
    def exit_code(self) -> int:
        """0 when complete, 130 when interrupted."""
        return 0 if self.status == "complete" else 130


class StopFlag:
    """Set by SIGINT/SIGTERM (``signum``, ``stop``); a training loop checks it between chunks."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.stop = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum
        self.stop = True


@contextmanager
def catch_signals(flag: StopFlag) -> Iterator[None]:
    """SIGINT and SIGTERM set ``flag`` inside the block (main thread only), then the old
    handlers come back."""
    if threading_is_main():
        old = {s: signal.signal(s, flag) for s in (signal.SIGINT, signal.SIGTERM)}
    else:  # pragma: no cover - signals can only be handled in the main thread
        old = {}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def threading_is_main() -> bool:
    """True in the main thread (where signal handlers can be installed)."""
    import threading

    return threading.current_thread() is threading.main_thread()


class TrainingProgress:
    """Rich progress bar (or nothing) of a training run: decisions done of ``total``, episodes,
    rate [decisions/s] and the moving-average distance [m] over ``window`` episodes; ``label``
    names the bar."""

    def __init__(
        self, enabled: bool, total: int, completed: int, window: int, label: str = "train"
    ) -> None:
        self.enabled = enabled
        self.label = label
        self.window = window
        self.total = total
        self.completed = completed
        self._task: int | None = None
        self._bar = Bars(
            enabled, f"[bold]{label}[/bold]", BAR, "{task.percentage:>5.1f}%",
            "ep {task.fields[episodes]}", "{task.fields[rate]} dec/s",
            "MA{task.fields[window]} dist {task.fields[ma]} m", ELAPSED, "ETA", REMAINING,
            refresh_per_second=2,
        )  # fmt: skip

    def __enter__(self) -> TrainingProgress:
        self._bar.start()
        self._task = self._bar.add_task(
            self.label, total=self.total, completed=self.completed, episodes=0, rate="-", ma="-",
            window=self.window,
        )  # fmt: skip
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def update(self, decisions: int, episodes: int, rate: float, ma: float | None) -> None:
        """Show ``decisions`` done, ``episodes``, the ``rate`` [decisions/s] and the moving
        average ``ma`` of the distance [m] (None: not yet)."""
        self._bar.update(
            self._task,
            completed=decisions,
            episodes=episodes,
            rate=f"{rate:.3g}",
            ma="-" if ma is None else f"{ma:.0f}",
        )


def _save_checkpoint(run_dir: Path, state: TrainerState, n_parts: int, wall: float) -> None:
    arrays: dict[str, Any] = state.as_arrays()
    arrays["run_n_parts"] = np.array(n_parts, dtype=np.int64)
    arrays["run_wall_time"] = np.array(wall)
    atomic_savez(run_dir / CHECKPOINT_FILE, arrays)


def _load_checkpoint(run_dir: Path) -> tuple[TrainerState, int, float]:
    path = run_dir / CHECKPOINT_FILE
    with _reading(path, "a trainer checkpoint"):
        state = TrainerState.load(path)
        with open_npz(path) as z:
            n_parts = int(z["run_n_parts"]) if "run_n_parts" in z.files else 0
            wall = float(z["run_wall_time"]) if "run_wall_time" in z.files else 0.0
    return state, n_parts, wall


def _write_part(run_dir: Path, index: int, metrics: dict[str, NDArray[Any]]) -> None:
    atomic_savez(run_dir / METRICS_DIR / part_name(index), dict(metrics))


def _write_final(run_dir: Path, state: TrainerState) -> None:
    atomic_savez(run_dir / Q_TABLE_FILE, {"q": state.q, "visits": state.visits})
    np.savetxt(run_dir / Q_TABLE_CSV, state.q, delimiter=",", fmt="%.10g")
    np.savetxt(run_dir / VISITS_CSV, state.visits, delimiter=",", fmt="%d")


def train_run(
    run_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    trainer: Trainer | None = None,
    wind: Any = None,
    log: Any = None,
    resume_command: str | None = None,
) -> RunResult:
    """Train in the run directory ``run_dir`` (made by :func:`create_run`) to the end of its
    budget, checkpointing; with ``resume`` continue from its last checkpoint.

    Parameters
    ----------
    run_dir
        The run directory.
    resume
        Continue from ``checkpoint.npz`` (metrics parts it does not cover are deleted). Without a
        checkpoint the run starts from the beginning.
    progress
        Show a rich progress bar.
    trainer, wind
        Reuse a trainer (must match the run's config) or pass a wind source.
    log
        ``callable(str)`` for one-line messages (default: nothing).
    resume_command
        The command that continues this run, named in the messages after an interruption or
        when a checkpoint exists but ``resume`` is off (default ``kitetow train --resume
        RUN_DIR``; ``kitetow reproduce`` passes its own command line).
    """
    run_dir = Path(run_dir)
    how = resume_command if resume_command is not None else resume_hint(run_dir)
    say = log if log is not None else (lambda _msg: None)
    config = load_run_config(run_dir)
    trainer = trainer if trainer is not None else Trainer(config, wind)
    tc = config.train
    n_parts = 0
    wall_before = 0.0
    if (run_dir / CHECKPOINT_FILE).exists():
        if not resume:
            raise RunError(f"{run_dir}: has a checkpoint; continue it with: {how}")
        state, n_parts, wall_before = _load_checkpoint(run_dir)
        try:
            trainer.check_state(state)
        except ValueError as err:
            raise RunError(
                f"{run_dir / CONFIG_FILE}: does not match {run_dir / CHECKPOINT_FILE} ({err}); "
                "a run continues with the configuration it started with: restore that file, "
                "or start a new run"
            ) from None
        for idx, p in _parts(run_dir):
            if idx >= n_parts:
                p.unlink()  # episodes after the checkpoint: they are run again
        say(f"resuming at {state.decisions} decisions, {state.episodes} episodes")
    else:
        state = trainer.init_state(config.seed)
        for _, p in _parts(run_dir):
            p.unlink()
    recent: collections.deque[float] = collections.deque(maxlen=tc.moving_average_episodes)
    if n_parts:
        dist = load_metrics(run_dir)["distance"]
        recent.extend(dist[-tc.moving_average_episodes :].tolist())

    flag = StopFlag()
    buffer: list[dict[str, NDArray[Any]]] = []
    buffered = 0
    t_start = time.perf_counter()
    t_ckpt = t_start
    rate = 0.0

    def checkpoint() -> None:
        nonlocal n_parts, buffer, buffered, t_ckpt
        if buffer:
            _write_part(run_dir, n_parts, concat_metrics(buffer))
            n_parts += 1
        _save_checkpoint(run_dir, state, n_parts, wall_before + time.perf_counter() - t_start)
        buffer, buffered, t_ckpt = [], 0, time.perf_counter()
        write_status("running")

    def write_status(status: str) -> None:
        wall = wall_before + time.perf_counter() - t_start
        write_json(
            run_dir / STATUS_FILE,
            {
                "status": status,
                "decisions": state.decisions,
                "budget": int(state.budget[0]),
                "episodes": state.episodes,
                "wall_time_s": wall,
                "updated": _now(),
            },
        )

    write_status("running")
    with (
        catch_signals(flag),
        TrainingProgress(
            progress, int(state.budget[0]), state.decisions, tc.moving_average_episodes
        ) as bar,
    ):
        while not state.done and flag.signum is None:
            t0 = time.perf_counter()
            d0 = state.decisions
            m = trainer.run_chunk(state, tc.chunk_episodes, tc.chunk_decisions)
            el = time.perf_counter() - t0
            rate = (state.decisions - d0) / el if el > 0 else 0.0
            if m["distance"].size:
                buffer.append(m)
                buffered += int(m["distance"].size)
                recent.extend(m["distance"].tolist())
            bar.update(
                state.decisions,
                state.episodes,
                rate,
                float(np.mean(recent)) if recent else None,
            )
            if (
                buffered >= tc.checkpoint_every_episodes
                or time.perf_counter() - t_ckpt >= tc.checkpoint_every_seconds
            ):
                checkpoint()
        checkpoint()
    wall = wall_before + time.perf_counter() - t_start
    if flag.signum is not None and not state.done:
        write_status("interrupted")
        say(
            f"interrupted by {signal.Signals(flag.signum).name} at {state.decisions} decisions; "
            f"continue with: {how}"
        )
        return RunResult(run_dir, "interrupted", state.episodes, state.decisions, wall)
    _write_final(run_dir, state)
    metrics = load_metrics(run_dir)
    window = tc.moving_average_episodes
    summary = {
        "episodes": state.episodes,
        "decisions": state.decisions,
        "wall_time_s": wall,
        "decisions_per_s": state.decisions / wall if wall > 0 else None,
        "last_chunk_decisions_per_s": rate,
        **final_metrics(metrics, window),
    }
    write_json(run_dir / SUMMARY_FILE, summary)
    write_status("complete")
    return RunResult(run_dir, "complete", state.episodes, state.decisions, wall)


def _mean(x: NDArray[Any]) -> float | None:
    return float(np.mean(x)) if x.size else None


def final_metrics(metrics: dict[str, NDArray[Any]], window: int) -> dict[str, Any]:
    """The ``summary.json`` figures of the last ``window`` episodes of a run's metrics (means;
    None without episodes) and the crash and non-finite totals."""
    tail = slice(-window, None)
    return {
        "moving_average_window": window,
        "final_mean_distance_m": _mean(metrics["distance"][tail]),
        "final_mean_return_m": _mean(metrics["return"][tail]),
        "final_crash_fraction": _mean(metrics["crashed"][tail]),
        "final_mean_length": _mean(metrics["length"][tail]),
        "total_crashes": int(metrics["crashed"].sum()),
        "total_nonfinite": int(metrics["nonfinite"].sum()),
    }
