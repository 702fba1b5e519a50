"""Training run directories: create, train with checkpoints, resume, read back.

A run directory holds::

    config.toml            the resolved configuration (every key, defaults included)
    meta.json              seed, package versions, git revision, host, creation time, command
    status.json            "running" | "interrupted" | "complete", decisions, episodes, times
    checkpoint.npz         the latest TrainerState (+ run bookkeeping), written atomically
    metrics/part_NNNNN.npz per-episode metrics, columnar, one part per checkpoint
    q_table.npz            final Q table and visit counts (arrays ``q``, ``visits``)
    q_table.csv            final Q table, n_states rows x 9 columns (text)
    visits.csv             final visit counts, n_states x 9 (text)
    summary.json           final numbers (episodes, decisions/s, moving averages)
    greedy.json            optional greedy evaluation of the final Q table

Consistency after a crash (SIGKILL, power loss): a checkpoint is written after the metrics part
of the episodes it covers, and records how many parts it covers; on resume, parts beyond that
number (written after the last checkpoint) are deleted and their episodes are run again. Because
the trainer only stops between rounds, a resumed run ends with exactly the Q table of an
uninterrupted run with the same seed.

SIGINT (Ctrl-C) and SIGTERM are caught: the current chunk finishes (at most
``train.chunk_decisions`` decisions), a checkpoint is written and :func:`train_run` returns with
status ``"interrupted"``.
"""

from __future__ import annotations

import collections
import datetime as _dt
import json
import os
import platform
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
import zipfile
from collections.abc import Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow import _plotting
from kitetow._io import fsync_dir, open_npz, write_json
from kitetow._plotting import moving_average as moving_average  # re-exported
from kitetow._progress import BAR, ELAPSED, REMAINING, Bars
from kitetow.config import Config, dump_config, load_config, parse_config
from kitetow.rl.episode import empty_metrics
from kitetow.rl.trainer import Trainer, TrainerState, atomic_savez, concat_metrics

CONFIG_FILE = "config.toml"
META_FILE = "meta.json"
STATUS_FILE = "status.json"
CHECKPOINT_FILE = "checkpoint.npz"
METRICS_DIR = "metrics"
_PART_RE = re.compile(r"^part_(\d{5,})\.npz$")


class RunError(RuntimeError):
    """A run directory is missing, incomplete or inconsistent. The message names the path."""


class OutputError(ValueError):
    """An output path cannot be used: it is a file, it cannot be created, or it holds files
    that would be replaced. The message names the option, the path and what was expected."""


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


# ----------------------------------------------------------------------------- metadata
def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that determine results."""
    out = {"python": platform.python_version()}
    for name in ("kitetow", "numpy", "numba", "llvmlite", "pydantic", "scipy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_revision(path: Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``path``
    (default: this package's source)."""
    where = path if path is not None else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=10
        )
        if sha.returncode != 0:
            return {"commit": None, "dirty": None}
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return {"commit": sha.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _read_json(path: Path) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        data: dict[str, Any] = json.load(f)
    return data


# ----------------------------------------------------------------------------- outputs
def _listing(names: Collection[str], n: int = 3) -> str:
    shown = sorted(names)[:n]
    more = len(names) - len(shown)
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")


def _check_creatable(path: Path, option: str) -> None:
    """``OutputError`` unless the nearest existing ancestor of ``path`` is a writable directory."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{option} {path}: cannot be created, {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: cannot be created, {parent} is not writable")


def check_output_dir(
    path: str | Path,
    option: str = "--out",
    *,
    own: Collection[str] = (),
    overwrite: bool = False,
) -> Path:
    """Check, before any work, that the directory ``path`` can receive a command's outputs.

    ``path`` may be missing (it is created later, with its parents) or an empty directory. A
    directory that holds other entries is refused, and one that holds some of the command's
    own outputs ``own`` (names of files or folders) is refused too unless ``overwrite`` is
    given: then those outputs are replaced and the other entries are left alone. Raises
    :class:`OutputError` naming ``option`` and ``path``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file; expected a directory (new or empty)")
    if not path.exists():
        _check_creatable(path, option)
        return path
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: directory is not writable")
    entries = {p.name for p in path.iterdir()}
    if not entries or overwrite:
        return path
    clash = entries & set(own)
    if clash:
        raise OutputError(
            f"{option} {path}: holds outputs of an earlier run ({_listing(clash)}); give "
            "--overwrite to replace them, or another directory"
        )
    raise OutputError(
        f"{option} {path}: directory is not empty ({_listing(entries)}); expected a new or "
        "empty directory (--overwrite writes into it anyway)"
    )


def check_output_file(path: str | Path, option: str = "--out", *, overwrite: bool = False) -> Path:
    """Check, before any work, that the file ``path`` can be written: not a directory, its
    folder can be made, and not an existing file unless ``overwrite``. Raises
    :class:`OutputError` naming ``option`` and ``path``."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a directory; expected a file name")
    if path.exists():
        if not overwrite:
            raise OutputError(
                f"{option} {path}: file exists; give --overwrite to replace it, or another name"
            )
        if not os.access(path, os.W_OK):
            raise OutputError(f"{option} {path}: file is not writable")
        return path
    _check_creatable(path, option)
    return path


@contextmanager
def created_dir(path: str | Path) -> Iterator[Path]:
    """Make ``path`` (with its parents) for the outputs of a command; if the block fails with
    an exception, remove what was made here (nothing is left of a failed command). A
    directory that existed before is kept, whatever happens."""
    path = Path(path)
    top: Path | None = None
    probe = path
    while not probe.exists():
        top = probe
        if probe == probe.parent:
            break
        probe = probe.parent
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except Exception:
        if top is not None:
            shutil.rmtree(top, ignore_errors=True)
        raise


# ----------------------------------------------------------------------------- run directory
def default_run_dir(config_path: Path | None) -> Path:
    """``runs/<config stem>-<UTC time>`` under the current directory."""
    stem = config_path.stem if config_path is not None else "default"
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"{stem}-{stamp}"


def check_run_dir(out: str | Path, option: str = "--out") -> Path:
    """Check that ``out`` can become a new run directory: missing or empty.

    Raises :class:`RunError` if it already holds a run (continue it with ``--resume``) and
    :class:`OutputError` if it is a file, cannot be created or holds other files.
    """
    out = Path(out)
    if (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists():
        raise RunError(f"{out}: already holds a run; continue it with: {resume_hint(out)}")
    return check_output_dir(out, option)


def check_run_inputs(config: Config, wind: Any = None) -> Trainer:
    """Every check a training run makes before its first decision, without writing anything:
    the wind source is built (a gridded file is read and validated), the trainer is set up and
    its initial state made (``sarsa.q_init_path`` is read). Returns the trainer, set up with
    the configuration as :func:`create_run` stores it (pass it to :func:`train_run`)."""
    stored = parse_config(tomllib.loads(dump_config(config.with_absolute_paths())))
    trainer = Trainer(stored, wind)
    trainer.init_state(config.seed)
    return trainer


def check_config(config: Config) -> None:
    """The checks of :func:`check_run_inputs` for ``kitetow config check``: the same, except
    that a synthetic field is not generated (only its optional extra is required)."""
    from kitetow.wind import check_wind

    wind = None
    if config.wind.kind == "synthetic":
        from kitetow.wind import ConstantWind

        check_wind(config.wind)
        wind = ConstantWind((0.0, 0.0, 0.0))  # stands in for the field made when a run starts
    check_run_inputs(config, wind)


def create_run(config: Config, out: Path, command: list[str] | None = None) -> Path:
    """Make the run directory ``out`` with the resolved config and the metadata.

    Relative file names in ``config`` are stored absolute (against the working directory), so
    that the run can be resumed and analysed from anywhere.

    Raises :class:`RunError` if ``out`` already holds a run (use :func:`train_run` with
    ``resume=True`` to continue it) and :class:`OutputError` if ``out`` holds other files.
    """
    out = Path(out)
    check_run_dir(out, "run directory")
    config = config.with_absolute_paths()
    (out / METRICS_DIR).mkdir(parents=True, exist_ok=True)
    dump_config(config, out / CONFIG_FILE)
    meta = {
        "seed": config.seed,
        "created": _now(),
        "versions": package_versions(),
        "git": git_revision(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "command": command if command is not None else sys.argv,
        "format": "kitetow-run-1",
    }
    write_json(out / META_FILE, meta)
    fsync_dir(out)
    return out


def discard_unstarted_run(run_dir: str | Path, *, keep_dir: bool = False) -> bool:
    """Remove a run directory that has no checkpoint yet (a run that failed at its start can
    neither be continued nor made again in the same place); with ``keep_dir`` only its
    contents. Returns True if something was removed; a run with a checkpoint is kept."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir() or (run_dir / CHECKPOINT_FILE).exists():
        return False
    if not keep_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
        return True
    for p in run_dir.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return True


def _parts(run_dir: Path) -> list[tuple[int, Path]]:
    folder = run_dir / METRICS_DIR
    if not folder.is_dir():
        return []
    found = []
    for p in folder.iterdir():
        m = _PART_RE.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def load_metrics(run_dir: str | Path) -> dict[str, NDArray[Any]]:
    """Every per-episode metric of the run, concatenated in episode order.

    Parts written after the last checkpoint (not yet covered by it) are included if present.
    """
    parts = []
    for _, p in _parts(Path(run_dir)):
        with _reading(p, "a metrics part"), open_npz(p) as z:
            parts.append({k: z[k] for k in z.files})
    return concat_metrics(parts) if parts else empty_metrics()


def load_q_table(run_dir: str | Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(Q, visits) of a finished run, or of its last checkpoint when it is not finished."""
    run_dir = Path(run_dir)
    if (run_dir / "q_table.npz").exists():
        path = run_dir / "q_table.npz"
        with _reading(path, "a Q table (arrays q, visits)"), open_npz(path) as z:
            return z["q"].copy(), z["visits"].copy()
    if (run_dir / CHECKPOINT_FILE).exists():
        with _reading(run_dir / CHECKPOINT_FILE, "a trainer checkpoint"):
            st = TrainerState.load(run_dir / CHECKPOINT_FILE)
        return st.q, st.visits
    raise RunError(f"{run_dir}: no q_table.npz and no {CHECKPOINT_FILE}")


@contextmanager
def _reading(path: Path, what: str) -> Iterator[None]:
    """Turn the errors of reading a damaged ``.npz`` (truncated, empty, not a zip, a key
    missing) into one :class:`RunError` naming the file and what it should hold."""
    try:
        yield
    except (zipfile.BadZipFile, EOFError, KeyError, ValueError, OSError) as err:
        detail = f"missing {err}" if isinstance(err, KeyError) else str(err) or type(err).__name__
        raise RunError(f"{path}: damaged or not {what} ({detail})") from None


def load_run_config(run_dir: str | Path) -> Config:
    """The resolved configuration of a run."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.exists():
        raise RunError(f"{run_dir}: not a run directory (no {CONFIG_FILE})")
    return load_config(path)


# ----------------------------------------------------------------------------- signals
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


# ----------------------------------------------------------------------------- training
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
    atomic_savez(run_dir / METRICS_DIR / f"part_{index:05d}.npz", dict(metrics))


def _write_final(run_dir: Path, state: TrainerState) -> None:
    atomic_savez(run_dir / "q_table.npz", {"q": state.q, "visits": state.visits})
    np.savetxt(run_dir / "q_table.csv", state.q, delimiter=",", fmt="%.10g")
    np.savetxt(run_dir / "visits.csv", state.visits, delimiter=",", fmt="%d")


def resume_hint(run_dir: str | Path) -> str:
    """The ``kitetow train`` command that continues the run in ``run_dir``."""
    return shlex.join(["kitetow", "train", "--resume", str(run_dir)])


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
    write_json(run_dir / "summary.json", summary)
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


def greedy_evaluation(
    run_dir: str | Path,
    n_episodes: int,
    duration: float | None = None,
    seed: int | None = None,
    wind: Any = None,
) -> dict[str, Any]:
    """Roll out the greedy policy of the run's final Q table and write ``greedy.json``.

    ``duration`` defaults to ``evaluate.duration`` (600 s); initial alpha and psi are random
    (spec 4.1); ``seed`` defaults to the run's seed + 1 (streams distinct from training).
    """
    from kitetow.rl.policies import greedy_rollout

    run_dir = Path(run_dir)
    config = load_run_config(run_dir)
    q, _ = load_q_table(run_dir)
    t_ep = config.evaluate.duration if duration is None else float(duration)
    res = greedy_rollout(
        config, q, n_episodes=n_episodes, duration=t_ep,
        seed=config.seed + 1 if seed is None else seed, wind=wind,
    )  # fmt: skip
    d = res["distance"]
    out = {
        "episodes": int(n_episodes),
        "duration_s": t_ep,
        "distance_mean_m": float(d.mean()),
        "distance_median_m": float(np.median(d)),
        "distance_min_m": float(d.min()),
        "distance_max_m": float(d.max()),
        "mean_speed_m_s": float(d.mean() / t_ep),
        "crash_fraction": float(res["crashed"].mean()),
        "mean_kite_height_m": float(res["mean_height"].mean()),
        "distances_m": d.tolist(),
    }
    write_json(run_dir / "greedy.json", out)
    return out


def learning_curve_figure(
    run_dir: str | Path,
    path: str | Path,
    window: int | None = None,
    title: str | None = None,
    max_dots: int = 20_000,
) -> Path:
    """PNG of the run's learning curve (:func:`kitetow.analysis.figures.learning_curve_figure`,
    crash episodes in red) at ``path``.

    ``window`` defaults to ``train.moving_average_episodes`` (500, as the paper's Fig. 3);
    at most ``max_dots`` dots are drawn (evenly thinned) to keep the file small.
    """
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    w = cfg.train.moving_average_episodes if window is None else window
    m = load_metrics(run_dir)
    fig = _plotting.learning_curve_figure(
        m["distance"], w, crashed=m["crashed"], episode_duration=cfg.episode.duration,
        title=title or f"{cfg.wind.kind} wind, budget {cfg.train.budget_decisions:.3g} decisions",
        max_dots=max_dots,
    )  # fmt: skip
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
