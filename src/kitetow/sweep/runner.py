"""Running a sweep: every trial an ordinary run directory, on Ray or one after the other.

Each trial calls the library functions of ``kitetow train`` (:func:`kitetow.runs.create_run`
and :func:`kitetow.runs.train_run`), or those of ``kitetow deeprl train`` for a trial whose
configuration has a ``[deeprl]`` section (:func:`kitetow.deeprl.runs.create_deep_run` and
:func:`kitetow.deeprl.runs.train_deep_run`), in a Python process, never a subprocess:

* on Ray, one task per trial with ``num_cpus = cpus_per_trial``. A Ray task runs in a worker
  process of its own, so the worker is the isolation a subprocess would give; the numba thread
  count of the worker is set to ``cpus_per_trial`` for the trial, so trials do not
  oversubscribe the cores. Workers are reused, and with them the kernels they have loaded.
* serially (``--serial``, no Ray needed), in the calling process with numba's default
  threads. The trainer gives the same results whatever the thread count, so both runners
  produce bit-identical run directories.

A trial that is complete is skipped; one with a checkpoint resumes from it
(:func:`kitetow.runs.train_run` with ``resume``); one whose directory was made but never
checkpointed starts again. Ctrl-C (or SIGTERM) stops the sweep cleanly: the running trials
finish their chunk, write a checkpoint and stop (on Ray the driver cancels each task: Ray
calls the worker's SIGINT handler, the one the training loop installed); the next run of the
same command continues them.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import signal
import threading
import tomllib
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, Literal

from kitetow._progress import BAR, ELAPSED, REMAINING, Bars
from kitetow._run_files import CHECKPOINT_JSON, SUMMARY_FILE
from kitetow.config import Config, dump_config, parse_config
from kitetow.runs import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    STATUS_FILE,
    RunError,
    check_config,
    check_output_dir,
    create_run,
    load_run_config,
    threading_is_main,
    train_run,
)
from kitetow.sweep.manifest import (
    MANIFEST_FILE,
    TRIALS_DIR,
    check_against,
    new_manifest,
    read_manifest,
    write_manifest,
)
from kitetow.sweep.spec import SweepError, SweepSpec, Trial, config_digest

#: ``evaluator(run_dir) -> summary``: the evaluation after training (``evaluate = true``).
Evaluator = Callable[[Path], dict[str, Any]]
RunnerName = Literal["ray", "serial"]
RAY_HINT = "pip install 'kitetow[sweep]'"
#: Folder of the sweep directory holding the traceback of each failed trial.
ERRORS_DIR = "errors"


def import_ray() -> Any:
    """``ray``, or an ImportError naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise ImportError(
            f"the Ray runner needs Ray: {RAY_HINT} (or give --serial to run the trials one "
            "after the other without it)"
        ) from None
    return ray


# ----------------------------------------------------------------------------- one trial
@dataclass(frozen=True)
class TrialTask:
    """What one trial needs, in a form that travels to a Ray worker."""

    name: str
    run_dir: str
    config_toml: str
    config_sha256: str
    evaluate: bool = False
    evaluator: Evaluator | None = None
    threads: int | None = None


@dataclass(frozen=True)
class TrialOutcome:
    """How a trial ended: ``status`` is ``"done"``, ``"interrupted"`` or ``"failed"``."""

    name: str
    status: str
    resumed: bool = False
    episodes: int = 0
    decisions: int = 0
    wall_time: float = 0.0
    evaluation: dict[str, Any] | None = None
    error: str | None = None
    traceback: str | None = None


def trial_budget(config: Config) -> int:
    """Decisions a trial trains: ``train.budget_decisions``, or ``deeprl.total_decisions``
    for a deep-RL trial (a ``[deeprl]`` section)."""
    if config.deeprl is not None:
        return int(config.deeprl.total_decisions)
    return int(config.train.budget_decisions)


def has_checkpoint(run_dir: str | Path) -> bool:
    """True if ``run_dir`` holds a checkpoint of either kind of run (tabular or deep-RL)."""
    run_dir = Path(run_dir)
    return (run_dir / CHECKPOINT_FILE).exists() or (run_dir / CHECKPOINT_JSON).exists()


def _error_text(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        return f"{err.filename}: {err.strerror}" if err.filename is not None else err.strerror
    if isinstance(err, ValueError | RunError | ImportError):
        return str(err) or type(err).__name__
    return f"{type(err).__name__}: {err}"


def trial_status(run_dir: str | Path) -> dict[str, Any]:
    """The run's ``status.json`` (``{}`` when there is none or it cannot be read)."""
    path = Path(run_dir) / STATUS_FILE
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return data


def _set_threads(n: int | None) -> None:
    if n is None:
        return
    import numba

    # more threads than numba started with is a ValueError: it keeps all of them
    with contextlib.suppress(ValueError):
        numba.set_num_threads(max(1, int(n)))


def run_trial(task: TrialTask) -> TrialOutcome:
    """Train (or continue) one trial in its run directory, then evaluate it if asked.

    Raises what the run raises; :func:`run_trial_safely` turns it into a failed outcome.
    """
    _set_threads(task.threads)
    run_dir = Path(task.run_dir)
    config = parse_config(tomllib.loads(task.config_toml))
    deep = config.deeprl is not None
    trainer = None
    if not (run_dir / CONFIG_FILE).is_file():
        if has_checkpoint(run_dir):
            raise RunError(
                f"{run_dir}: has a checkpoint but no {CONFIG_FILE}; expected the run directory "
                "the sweep made (restore the file, or remove the directory to run it again)"
            )
        if run_dir.exists():  # made, but stopped before its configuration was written
            shutil.rmtree(run_dir)
        command = ["kitetow", "sweep", "run", task.name]
        if deep:
            from kitetow.deeprl.runs import check_deep_inputs, create_deep_run

            check_deep_inputs(config)
            create_deep_run(config, run_dir, command=command)
        else:
            from kitetow.runs import check_run_inputs

            trainer = check_run_inputs(config)
            create_run(config, run_dir, command=command)
    else:
        stored = load_run_config(run_dir)
        if config_digest(stored) != task.config_sha256:
            raise RunError(
                f"{run_dir / CONFIG_FILE}: not the configuration of trial {task.name} in the "
                "sweep manifest; expected the file the sweep wrote (restore it, or remove the "
                "trial's directory to run it again)"
            )
    resumed = has_checkpoint(run_dir)
    status = trial_status(run_dir)
    if status.get("status") == "complete" and (run_dir / SUMMARY_FILE).is_file():
        episodes, decisions = int(status["episodes"]), int(status["decisions"])
        wall = float(status.get("wall_time_s", 0.0))
    else:
        if deep:
            from kitetow.deeprl.runs import train_deep_run

            res = train_deep_run(run_dir, resume=True, progress=False)
        else:
            res = train_run(run_dir, resume=True, progress=False, trainer=trainer)
        if res.status != "complete":
            return TrialOutcome(
                task.name, "interrupted", resumed, res.episodes, res.decisions, res.wall_time
            )
        episodes, decisions, wall = res.episodes, res.decisions, res.wall_time
    evaluation = None
    if task.evaluate and task.evaluator is not None:
        evaluation = task.evaluator(run_dir)
    return TrialOutcome(task.name, "done", resumed, episodes, decisions, wall, evaluation)


def run_trial_safely(task: TrialTask) -> TrialOutcome:
    """:func:`run_trial`, with an error returned as a ``"failed"`` outcome (with its traceback)
    so that one trial's failure does not stop the others."""
    try:
        return run_trial(task)
    except Exception as err:
        return TrialOutcome(
            task.name, "failed", error=_error_text(err), traceback=traceback.format_exc()
        )


# ----------------------------------------------------------------------------- progress
class _Display:
    """One line per trial state change, and an overall rich bar over the trials' decisions."""

    def __init__(self, enabled: bool, log: Callable[[str], None], total: int, n: int) -> None:
        self.log = log
        self.n = n
        self.done = 0
        self.failed = 0
        self._task: int | None = None
        self._lock = threading.Lock()
        self._bar = Bars(
            enabled, "[bold]sweep[/bold]", BAR, "{task.percentage:>5.1f}%",
            "trials {task.fields[trials]}", ELAPSED, "ETA", REMAINING,
            stderr=True, refresh_per_second=2,
        )  # fmt: skip
        self._total = total

    def __enter__(self) -> _Display:
        self._bar.start()
        self._task = self._bar.add_task("sweep", total=self._total, trials=self._trials())
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def _trials(self) -> str:
        text = f"{self.done}/{self.n} done"
        return text + (f", {self.failed} failed" if self.failed else "")

    def say(self, name: str, state: str, detail: str = "") -> None:
        with self._lock:
            if state == "done" or state == "skipped":
                self.done += 1
            elif state == "failed":
                self.failed += 1
            self.log(f"{name}: {state}" + (f" ({detail})" if detail else ""))
            self.update(None)

    def update(self, decisions: int | None) -> None:
        if decisions is None:
            self._bar.update(self._task, trials=self._trials())
        else:
            self._bar.update(self._task, completed=decisions, trials=self._trials())


# ----------------------------------------------------------------------------- the sweep
@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`: trial names per final state."""

    sweep_dir: Path
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    interrupted: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        """0 when every trial is done, 130 when interrupted, 1 when a trial failed."""
        if self.interrupted:
            return 130
        return 1 if self.failed else 0


class _Stop:
    """Set by SIGINT/SIGTERM in the driver; counts the signals."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1


@contextmanager
def _catching(stop: _Stop) -> Iterator[None]:
    old = {}
    if threading_is_main():
        old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _Sweep:
    """The driver's bookkeeping: manifest, states, messages, the progress bar."""

    def __init__(self, spec: SweepSpec, out: Path, manifest: dict[str, Any], display: _Display):
        self.spec = spec
        self.out = out
        self.manifest = manifest
        self.display = display
        self.result = SweepResult(out)
        self.budgets = {t.name: trial_budget(t.config) for t in spec.trials}
        self.progress: dict[str, int] = {}

    def run_dir(self, name: str) -> Path:
        return self.out / TRIALS_DIR / name

    def set_state(self, name: str, state: str, detail: str = "", **extra: Any) -> None:
        self.manifest["states"][name] = {"state": state, **extra}
        write_manifest(self.out, self.manifest)
        self.display.say(name, state, detail)
        self.display.update(sum(self.progress.values()))

    def poll(self, running: Sequence[str]) -> None:
        for name in running:
            d = trial_status(self.run_dir(name)).get("decisions")
            if isinstance(d, int):
                self.progress[name] = d
        self.display.update(sum(self.progress.values()))

    def finish(self, out: TrialOutcome) -> None:
        name = out.name
        if out.status == "done":
            self.progress[name] = self.budgets[name]
            detail = f"{out.episodes} episodes, {out.decisions} decisions, {out.wall_time:.0f} s"
            if out.evaluation:
                med = out.evaluation.get("distance_median_m")
                if isinstance(med, float | int):
                    detail += f", evaluation median {med:.0f} m"
            self.result.done.append(name)
            self.set_state(name, "done", detail, evaluated=out.evaluation is not None)
        elif out.status == "interrupted":
            self.result.interrupted.append(name)
            self.set_state(name, "interrupted", f"checkpoint at {out.decisions} decisions")
        else:
            err = out.error or "unknown error"
            self.result.failed[name] = err
            if out.traceback:
                folder = self.out / ERRORS_DIR
                folder.mkdir(exist_ok=True)
                (folder / f"{name}.txt").write_text(out.traceback, encoding="utf-8")
            self.set_state(name, "failed", err, error=err)

    def pending(self) -> list[Trial]:
        """Trials to run (the others are reported as skipped)."""
        todo = []
        for t in self.spec.trials:
            st = trial_status(self.run_dir(t.name))
            entry = self.manifest["states"].get(t.name, {})
            complete = st.get("status") == "complete"
            if complete and (not self.spec.evaluate or entry.get("evaluated")):
                self.progress[t.name] = self.budgets[t.name]
                self.result.skipped.append(t.name)
                self.display.say(t.name, "skipped", "done earlier")
            else:
                todo.append(t)
        return todo

    def task(self, t: Trial, evaluator: Evaluator | None, threads: int | None) -> TrialTask:
        return TrialTask(
            t.name,
            str(self.run_dir(t.name)),
            dump_config(t.config.with_absolute_paths()),
            t.config_sha256,
            self.spec.evaluate,
            evaluator,
            threads,
        )

    def started(self, t: Trial) -> None:
        run_dir = self.run_dir(t.name)
        if has_checkpoint(run_dir):
            d = trial_status(run_dir).get("decisions", 0)
            self.set_state(t.name, "resumed", f"from the checkpoint at {d} decisions")
        else:
            self.set_state(t.name, "running")


def prepare_sweep(spec: SweepSpec, out: str | Path) -> dict[str, Any]:
    """Every check before a sweep writes anything: the output directory (new, empty, or this
    sweep's own directory with unchanged trials) and each distinct trial configuration as
    ``kitetow config check`` checks it (files, wind, initial Q table). Returns the manifest."""
    out = Path(out)
    if (out / MANIFEST_FILE).exists():
        manifest = check_against(spec, read_manifest(out), out)
    else:
        check_output_dir(out, "--out")
        manifest = new_manifest(spec)
    checked: set[str] = set()
    for t in spec.trials:
        if t.config_sha256 in checked:
            continue
        if trial_status(out / TRIALS_DIR / t.name).get("status") == "complete":
            continue  # trained already: its inputs were checked when it started
        try:
            if t.config.deeprl is not None:
                from kitetow.deeprl.runs import check_deep_inputs

                check_deep_inputs(t.config)
            else:
                check_config(t.config)
        except (ValueError, OSError, RunError, ImportError) as err:
            raise SweepError(f"{spec.path}: trial {t.name}: {_error_text(err)}") from None
        checked.add(t.config_sha256)
    return manifest


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    runner: RunnerName = "ray",
    address: str | None = None,
    max_concurrent: int | None = None,
    cpus_per_trial: int | None = None,
    evaluator: Evaluator | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run (or continue) the sweep ``spec`` in the directory ``out``.

    Parameters
    ----------
    spec
        The sweep (:func:`kitetow.sweep.load_sweep`).
    out
        Sweep directory: new or empty, or one this sweep started (it is continued).
    runner
        ``"ray"``: one Ray task per trial (``ray.init()`` on this machine with its cores, or
        the cluster at ``address``); ``"serial"``: one trial after the other in this process.
    max_concurrent
        At most this many trials at once (default: the cluster's CPUs / ``cpus_per_trial``).
    cpus_per_trial
        CPUs of a Ray task and numba threads of its trial (default ``spec.cpus_per_trial``).
    evaluator
        ``evaluator(run_dir) -> summary``, called after training when ``spec.evaluate``
        (the command line passes :func:`kitetow.analysis.sweep.evaluate_trial`).
    progress, log
        Show the overall bar; ``log(str)`` receives one line per trial state change.
    """
    out = Path(out)
    say = log if log is not None else (lambda _m: None)
    cpus = spec.cpus_per_trial if cpus_per_trial is None else int(cpus_per_trial)
    if cpus < 1:
        raise SweepError(f"--cpus-per-trial {cpus}: expected an integer >= 1")
    if max_concurrent is not None and max_concurrent < 1:
        raise SweepError(f"--max-concurrent {max_concurrent}: expected an integer >= 1")
    if spec.evaluate and evaluator is None:
        raise SweepError(
            f"{spec.path}: evaluate = true: no evaluator given; expected run_sweep(..., "
            "evaluator=kitetow.analysis.sweep.evaluate_trial)"
        )
    ray = None
    if runner == "ray":
        ray = import_ray()
    elif runner != "serial":
        raise SweepError(f"runner {runner!r}: expected 'ray' or 'serial'")
    manifest = prepare_sweep(spec, out)
    started_ray = False
    if ray is not None and not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING}
        if address is None:
            kwargs["num_cpus"] = os.cpu_count() or 1
        ray.init(address=address, **kwargs)
        started_ray = True
    try:
        if ray is not None:
            cluster_cpus = int(ray.cluster_resources().get("CPU", 1))
            if cpus > cluster_cpus:
                raise SweepError(
                    f"--cpus-per-trial {cpus}: more than the {cluster_cpus} CPUs of the Ray "
                    f"cluster; expected at most {cluster_cpus}"
                )
        (out / TRIALS_DIR).mkdir(parents=True, exist_ok=True)
        write_manifest(out, manifest)
        total = sum(trial_budget(t.config) for t in spec.trials)
        with _Display(progress, say, total, len(spec.trials)) as display:
            sweep = _Sweep(spec, out, manifest, display)
            todo = sweep.pending()
            say(
                f"sweep: {len(todo)} of {len(spec.trials)} trials to run in {out / TRIALS_DIR} "
                f"({'Ray' if ray is not None else 'serial'})"
            )
            for t in todo:
                sweep.set_state(t.name, "queued")
            if ray is not None:
                limit = max_concurrent or max(1, cluster_cpus // cpus)
                _run_ray(ray, sweep, todo, evaluator, cpus, limit)
            else:
                _run_serial(sweep, todo, evaluator)
            sweep.poll([])
    finally:
        if started_ray and ray is not None:
            ray.shutdown()
    return sweep.result


def _run_serial(sweep: _Sweep, todo: Sequence[Trial], evaluator: Evaluator | None) -> None:
    current: list[str] = []
    stop_polling = threading.Event()

    def poll() -> None:
        while not stop_polling.wait(0.5):
            sweep.poll(list(current))

    poller = threading.Thread(target=poll, daemon=True)
    poller.start()
    try:
        for i, t in enumerate(todo):
            sweep.started(t)
            current[:] = [t.name]
            try:
                outcome = run_trial_safely(sweep.task(t, evaluator, None))
            except KeyboardInterrupt:  # Ctrl-C outside the training loop
                outcome = TrialOutcome(t.name, "interrupted")
            current[:] = []
            sweep.finish(outcome)
            if outcome.status == "interrupted":
                for rest in todo[i + 1 :]:
                    sweep.result.interrupted.append(rest.name)
                break
    finally:
        stop_polling.set()
        poller.join()


def _run_ray(
    ray: Any,
    sweep: _Sweep,
    todo: Sequence[Trial],
    evaluator: Evaluator | None,
    cpus: int,
    limit: int,
) -> None:
    remote = ray.remote(run_trial_safely).options(num_cpus=cpus, max_retries=0)
    queue = list(todo)
    running: dict[Any, Trial] = {}
    stop = _Stop()
    cancelled = 0
    with _catching(stop):
        while queue or running:
            while queue and len(running) < limit and not stop.count:
                t = queue.pop(0)
                sweep.started(t)
                running[remote.remote(sweep.task(t, evaluator, cpus))] = t
            if stop.count > cancelled:
                if cancelled == 0:
                    sweep.display.log(
                        "stopping: the running trials write a checkpoint (Ctrl-C again to "
                        "kill them)"
                    )
                for ref in running:
                    ray.cancel(ref, force=stop.count > 1)
                cancelled = stop.count
                for t in queue:
                    sweep.result.interrupted.append(t.name)
                queue = []
            if not running:
                break
            ready, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
            for ref in ready:
                t = running.pop(ref)
                try:
                    outcome = ray.get(ref)
                except ray.exceptions.TaskCancelledError:
                    outcome = TrialOutcome(t.name, "interrupted")
                except ray.exceptions.RayError as err:  # the worker died, or Ray failed
                    outcome = TrialOutcome(t.name, "failed", error=_error_text(err))
                sweep.finish(outcome)
            sweep.poll([t.name for t in running.values()])
