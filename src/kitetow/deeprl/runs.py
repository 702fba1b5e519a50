"""Deep-RL run directories: create, train with checkpoints, resume, read back.

A deep-RL run directory is laid out like a SARSA run (:mod:`kitetow.runs`), so the same
loaders read its configuration and metrics::

    config.toml              the resolved configuration, with its [deeprl] section
    meta.json                seed, package versions (torch, stable-baselines3), git revision, ...
    status.json              "running" | "interrupted" | "complete", decisions, episodes, times
    checkpoint.json          the latest checkpoint: decisions, episodes, metrics parts, files
    checkpoints/model_N.zip  the stable-baselines3 model after N decisions
    checkpoints/replay_N.pkl its replay buffer (DQN, SAC, TD3)
    checkpoints/best_N.zip   the best validated model so far, found after N decisions
    metrics/part_NNNNN.npz   per-episode metrics, the columns of a SARSA run + ``wall_time``
    model.zip                the final model
    best_model.zip           the best validated model (with ``deeprl.validation_episodes``)
    summary.json             final numbers (episodes, decisions/s, moving averages)

A checkpoint is written every ``deeprl.checkpoint_every_decisions`` decisions: first the
metrics part of the episodes since the last one, then the model and the replay buffer under
new names, then ``checkpoint.json`` (atomically) naming them, and only then are the files of
the previous checkpoint removed. A run killed at any moment therefore resumes from a complete
checkpoint; metrics parts written after it are deleted on resume and their decisions run again.

With ``deeprl.validation_episodes`` > 0 every checkpoint (except one written by Ctrl-C or at
the end of a slice) first flies the model's policy (its most likely actions, or draws with
``deeprl.stochastic``) on validation episodes of its own seed (:func:`validation_seed`; not
the test episodes) and scores it (:class:`Validator`); the history of the scores is in ``checkpoint.json`` (and ``summary.json``), and a model that
beats every earlier score is saved as the checkpoint's best model, under a new name, with the
same atomic order. ``deeprl.select = "best"`` makes the evaluations fly it.

A resumed run continues the decision count (stable-baselines3 ``load`` and
``learn(reset_num_timesteps=False)``) with fresh episodes: the environments are reset, seeded
from the run's seed and the decision count. It is reproducible, but not bit-identical to an
uninterrupted run (the environments' mid-episode states are not saved).

SIGINT (Ctrl-C) and SIGTERM are caught: training stops at the next decision, a checkpoint is
written and :func:`train_deep_run` returns with status ``"interrupted"``.
"""

from __future__ import annotations

import json
import math
import shlex
import shutil
import signal
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._io import atomic_write, write_json
from kitetow._run_files import (
    BEST_MODEL_FILE,
    CHECKPOINT_DIR,
    CHECKPOINT_JSON,
    META_FILE,
    MODEL_FILE,
    SUMMARY_FILE,
    part_name,
)
from kitetow.config import Config, PumpConfig
from kitetow.config.deeprl import MODEL_CHOICES
from kitetow.deeprl.algos import (
    OFF_POLICY,
    deeprl_section,
    load_model,
    make_model,
    sb3,
)
from kitetow.deeprl.envs import make_sb3_vec_env
from kitetow.rl.episode import FLOAT_COLUMNS, INT_COLUMNS
from kitetow.rl.trainer import atomic_savez
from kitetow.runs import (
    CONFIG_FILE,
    METRICS_DIR,
    STATUS_FILE,
    RunError,
    RunResult,
    StopFlag,
    TrainingProgress,
    catch_signals,
    check_run_dir,
    create_run,
    final_metrics,
    load_metrics,
    load_run_config,
)

RUN_FORMAT = "kitetow-deeprl-run-1"
#: Mixed with the run's seed into the seed of the validation episodes (:func:`validation_seed`).
VALIDATION_TAG = 0x76616C
#: Per-episode metric columns: those of a SARSA run, then the wall time.
WALL_TIME_COLUMN = ("wall_time", "wall-clock time of the run at the end of the episode [s]")


# ----------------------------------------------------------------------------- small helpers
def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise RunError(f"{path}: damaged or not {what} ({err})") from None
    if not isinstance(data, dict):
        raise RunError(f"{path}: damaged or not {what} (not a JSON object)")
    return data


def _now() -> str:
    import datetime as _dt

    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def is_deep_run(run_dir: str | Path) -> bool:
    """True if ``run_dir`` holds a run whose configuration has a ``[deeprl]`` section."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.exists():
        return False
    return load_run_config(run_dir).deeprl is not None


def resume_hint(run_dir: str | Path) -> str:
    """The command that continues the deep-RL run in ``run_dir``."""
    return shlex.join(["kitetow", "deeprl", "train", "--resume", str(run_dir)])


def check_deep_run_dir(out: str | Path, option: str = "--out") -> Path:
    """:func:`kitetow.runs.check_run_dir`, also refusing a directory with a deep checkpoint."""
    out = Path(out)
    if (out / CHECKPOINT_JSON).exists():
        raise RunError(f"{out}: already holds a run; continue it with: {resume_hint(out)}")
    try:
        return check_run_dir(out, option)
    except RunError:
        raise RunError(
            f"{out}: already holds a run; continue it with: {resume_hint(out)}"
        ) from None


def _make_venv(config: Config, n_envs: int, seed: int) -> Any:
    """The training ``VecEnv`` of the run's ``[deeprl]`` section (task, actions, features)."""
    dc = deeprl_section(config)
    return make_sb3_vec_env(
        config, n_envs, seed, dc.action_kind, dc.observation, features=dc.features, task=dc.task,
        scale_action=dc.scale_action,
    )  # fmt: skip


def check_deep_inputs(config: Config) -> None:
    """Every check of a deep-RL run before it writes anything: the section is present, the
    extra installed, ``deeprl.kwargs`` accepted by the algorithm (a model is built on one
    environment, which also builds the wind and compiles the step)."""
    deeprl_section(config)
    venv = _make_venv(config, 1, config.seed)
    try:
        make_model(config, venv)
    finally:
        venv.close()


def create_deep_run(config: Config, out: Path, command: list[str] | None = None) -> Path:
    """Make the run directory ``out`` (config, metadata) for a deep-RL run of ``config``."""
    deeprl_section(config)
    check_deep_run_dir(out, "run directory")
    create_run(config, out, command)
    meta_path = out / META_FILE
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    meta["format"] = RUN_FORMAT
    for name in ("torch", "stable-baselines3", "gymnasium"):
        try:
            meta["versions"][name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            meta["versions"][name] = "not installed"
    write_json(meta_path, meta)
    return out


# ----------------------------------------------------------------------------- metrics
#: Extra per-episode columns of a pumping run (after ``wall_time``).
PUMP_COLUMNS: tuple[tuple[str, str], ...] = (
    ("reel_work", "net reel energy of the episode [J]"),
    ("mean_power", "net reel energy / episode time [W]"),
)


class _EpisodeLog:
    """Per-episode metrics of the environments, in the columns of a SARSA run.

    Read from the float64 info of every step of the training ``VecEnv``
    (:attr:`kitetow.vector_env.sb3.KiteTowVecEnv.last_info`): ``return`` is the sum of the
    environment's reward terms (``reward_decision`` + ``reward_crash``), ``x0`` and ``y0`` the
    episode's start (its reset info); ``eps`` and ``eta`` (tabular schedules) are NaN and ``n_fallback``
    is -1 (not reported by the environment)."""

    #: Columns after ``wall_time`` (none for the towing task).
    extra_columns: tuple[tuple[str, str], ...] = ()
    #: The column of the progress bar's moving average.
    score = "distance"

    def __init__(self, n_envs: int, episodes: int) -> None:
        self.ret = np.zeros(n_envs)
        self.length = np.zeros(n_envs, dtype=np.int64)
        self.x0 = np.zeros(n_envs)
        self.y0 = np.zeros(n_envs)
        self.episodes = episodes
        self.rows: list[tuple[Any, ...]] = []

    def start(self, info: dict[str, Any]) -> None:
        """The first episodes begin: ``info`` is the vector env's reset info."""
        self.ret[:] = 0.0
        self.length[:] = 0
        self.x0[:] = info["x0"]
        self.y0[:] = info["y0"]

    def step(self, info: dict[str, Any], dones: Any, decisions: int, wall: float) -> list[float]:
        """Account one step of every environment (``info``: the vector env's info of the
        step); returns the distances [m] of the episodes that ended with it."""
        n = self.ret.shape[0]
        ended = np.flatnonzero(np.asarray(dones)).tolist()
        fin = info.get("final_info", {}) if ended else {}

        def terms(d: dict[str, Any]) -> Any:
            zero = np.zeros(n)
            return d.get("reward_decision", zero) + d.get("reward_crash", zero)

        r = terms(info)
        if ended:
            r[ended] = terms(fin)[ended]
        self.ret += r
        self.length += 1
        out = []
        for i in ended:
            status = fin["status"][i]
            x = float(fin["vehicle_x"][i])
            dist = float(fin["distance"][i])
            t = float(fin["time"][i])
            self.rows.append(
                (
                    float(self.ret[i]), dist, x, float(fin["vehicle_y"][i]), float(self.x0[i]),
                    float(self.y0[i]), t, t if status == "crashed" else math.nan, math.nan,
                    math.nan, int(self.length[i]), int(status == "crashed"),
                    int(status == "nonfinite"), -1, i, self.episodes, int(decisions), wall,
                )
            )  # fmt: skip
            out.append(dist)
            self.episodes += 1
            self.ret[i] = 0.0
            self.length[i] = 0
            self.x0[i] = float(info["x0"][i])  # the next episode's start
            self.y0[i] = float(info["y0"][i])
        return out

    def take(self) -> dict[str, NDArray[Any]]:
        """The rows logged since the last call, as metric columns."""
        names = [n for n, _ in FLOAT_COLUMNS] + [n for n, _ in INT_COLUMNS] + [WALL_TIME_COLUMN[0]]
        names += [n for n, _ in self.extra_columns]
        ints = {n for n, _ in INT_COLUMNS}
        cols = list(zip(*self.rows, strict=True)) if self.rows else [()] * len(names)
        out = {
            n: np.asarray(c, dtype=np.int64 if n in ints else np.float64)
            for n, c in zip(names, cols, strict=True)
        }
        self.rows = []
        return out


class _PumpEpisodeLog(_EpisodeLog):
    """Per-episode metrics of the pumping task: ``return`` is the sum of rewards [kJ with the
    default ``pump.reward_scale``], ``duration`` the episode time [s], the crash columns from
    the status, ``reel_work`` [J] and ``mean_power`` [W] after ``wall_time``; the towing
    columns without a pumping meaning (distance, positions, eps, eta) are NaN."""

    extra_columns = PUMP_COLUMNS
    score = "mean_power"

    def start(self, info: dict[str, Any]) -> None:
        self.ret[:] = 0.0
        self.length[:] = 0

    def step(self, info: dict[str, Any], dones: Any, decisions: int, wall: float) -> list[float]:
        """Account one step (``info``: the vector env's float64 info); returns the mean
        powers [W] of the episodes that ended with it."""
        ended = np.flatnonzero(np.asarray(dones)).tolist()
        fin = info.get("final_info", {}) if ended else {}
        energy = info["energy"].copy()
        if ended:  # the ended rows of info hold the new episode's start
            energy[ended] = fin["energy"][ended]
        self.ret += np.where(np.isfinite(energy), energy / self.scale_j, 0.0)
        self.length += 1
        out = []
        nan = math.nan
        for i in ended:
            status = fin["status"][i]
            t = float(fin["time"][i])
            work = float(fin["reel_work"][i])
            power = work / t if t > 0 else nan
            self.rows.append(
                (
                    float(self.ret[i]), nan, nan, nan, nan, nan, t,
                    t if status == "crashed" else nan, nan, nan, int(self.length[i]),
                    int(status == "crashed"), int(status == "nonfinite"), -1, i, self.episodes,
                    int(decisions), wall, work, power,
                )
            )  # fmt: skip
            out.append(power)
            self.episodes += 1
            self.ret[i] = 0.0
            self.length[i] = 0
        return out

    scale_j = 1000.0  # set from pump.reward_scale by the run


def _episode_log(config: Config, n_envs: int, episodes: int) -> _EpisodeLog:
    """The episode log of the run's task."""
    if deeprl_section(config).task != "pump":
        return _EpisodeLog(n_envs, episodes)
    log = _PumpEpisodeLog(n_envs, episodes)
    log.scale_j = float((config.pump or PumpConfig()).reward_scale)
    return log


# ----------------------------------------------------------------------------- checkpoints
@dataclass
class Checkpoint:
    """What ``checkpoint.json`` records: decisions and episodes done, metrics parts covered,
    wall time [s] so far, and the model / replay-buffer files (relative to the run)."""

    decisions: int
    episodes: int
    n_parts: int
    wall_time: float
    model: str
    replay_buffer: str | None
    #: Validation scores so far: ``{"decisions", "score", "wall_time_s"}`` per validation.
    validation: list[dict[str, float]] = field(default_factory=list)
    #: The best validated model so far (relative to the run), or None.
    best_model: str | None = None

    @property
    def best(self) -> dict[str, float] | None:
        """The validation of the best model (the first of equal scores), or None."""
        best = None
        for v in self.validation:
            if best is None or v["score"] > best["score"]:
                best = v
        return best

    @classmethod
    def load(cls, run_dir: Path) -> Checkpoint:
        path = run_dir / CHECKPOINT_JSON
        d = _read_json(path, "a deep-RL checkpoint record")
        try:
            ck = cls(
                int(d["decisions"]), int(d["episodes"]), int(d["n_parts"]),
                float(d["wall_time_s"]), str(d["model"]),
                None if d.get("replay_buffer") is None else str(d["replay_buffer"]),
                [
                    {"decisions": int(v["decisions"]), "score": float(v["score"]),
                     "wall_time_s": float(v["wall_time_s"])}
                    for v in d.get("validation", [])
                ],
                None if d.get("best_model") is None else str(d["best_model"]),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as err:
            raise RunError(f"{path}: damaged or not a deep-RL checkpoint record ({err})") from None
        for name in (ck.model, ck.replay_buffer, ck.best_model):
            if name is not None and not (run_dir / name).exists():
                raise RunError(f"{path}: names {name}, which is missing")
        return ck

    def save(self, run_dir: Path) -> None:
        write_json(
            run_dir / CHECKPOINT_JSON,
            {
                "decisions": self.decisions, "episodes": self.episodes, "n_parts": self.n_parts,
                "wall_time_s": self.wall_time, "model": self.model,
                "replay_buffer": self.replay_buffer, "validation": self.validation,
                "best_model": self.best_model, "format": RUN_FORMAT,
            },
        )  # fmt: skip


def _parts(run_dir: Path) -> list[tuple[int, Path]]:
    folder = run_dir / METRICS_DIR
    out = []
    if folder.is_dir():
        for p in folder.glob("part_*.npz"):
            try:
                out.append((int(p.stem[5:]), p))
            except ValueError:
                continue
    return sorted(out)


def latest_model_path(run_dir: str | Path) -> Path:
    """The final model of a run, or the model of its last checkpoint if it is not finished."""
    run_dir = Path(run_dir)
    if (run_dir / MODEL_FILE).exists():
        return run_dir / MODEL_FILE
    if (run_dir / CHECKPOINT_JSON).exists():
        return run_dir / Checkpoint.load(run_dir).model
    raise RunError(f"{run_dir}: no {MODEL_FILE} and no {CHECKPOINT_JSON} (not trained yet)")


def best_model_path(run_dir: str | Path) -> Path:
    """The best validated model of a run: ``best_model.zip`` of a finished run, or the last
    checkpoint's best model; :class:`~kitetow.runs.RunError` if the run has none."""
    run_dir = Path(run_dir)
    if (run_dir / BEST_MODEL_FILE).exists():
        return run_dir / BEST_MODEL_FILE
    if (run_dir / CHECKPOINT_JSON).exists():
        best = Checkpoint.load(run_dir).best_model
        if best is not None:
            return run_dir / best
    raise RunError(
        f"{run_dir}: no validated model (deeprl.validation_episodes = 0, or no checkpoint yet)"
    )


def selected_model_path(run_dir: str | Path, config: Config, which: str | None = None) -> Path:
    """The model that evaluations of the run fly: ``which`` (``"final"`` or ``"best"``),
    by default the run's ``deeprl.select``; the best validated one (:func:`best_model_path`)
    or the final one (:func:`latest_model_path`)."""
    which = deeprl_section(config).select if which is None else which
    if which not in MODEL_CHOICES:
        raise ValueError(f"model = {which!r}: valid: {', '.join(MODEL_CHOICES)}")
    if which == "best":
        return best_model_path(run_dir)
    return latest_model_path(run_dir)


def resume_seed(seed: int, decisions: int) -> int:
    """Seed of the environments and of stable-baselines3 when a run resumes after
    ``decisions`` decisions (distinct from the start's, the same for the same checkpoint)."""
    return int(np.random.SeedSequence([seed, decisions]).generate_state(1)[0])


def validation_seed(seed: int) -> int:
    """Seed of the validation episodes of a run with ``seed``: drawn from ``(seed,``
    :data:`VALIDATION_TAG` ``)``, so not the test episodes' ``seed + 1``."""
    return int(np.random.SeedSequence([seed, VALIDATION_TAG]).generate_state(1)[0])


class Validator:
    """Flies a model's policy (deterministic, or with ``deeprl.stochastic`` drawn from its
    distribution) on the run's validation episodes and scores it.

    Towing: ``deeprl.validation_episodes`` episodes of the tabular evaluation
    (:func:`kitetow.deeprl.evaluate.evaluate_deep`, random protocol, seed
    :func:`validation_seed`), scored by their mean distance [m]. Pumping: as many episodes of
    ``kitetow pump evaluate`` (seeds ``validation_seed + i``, flown side by side with one
    forward pass per decision for all: :func:`kitetow.deeprl.evaluate.fly_pump_model`), scored by
    the reel energy over their full length, crashes included, as a mean power [W]. ``wind``
    is the training environments' source (not built twice); the episodes last ``deeprl.validation_duration`` [s] or the evaluation's length.
    """

    def __init__(self, config: Config, wind: Any) -> None:
        dc = deeprl_section(config)
        self.config = config
        self.wind = wind
        self.n_episodes = int(dc.validation_episodes)
        self.seed = validation_seed(config.seed)
        self.pump = dc.task == "pump"
        default = (config.pump or PumpConfig()).duration if self.pump else config.evaluate.duration
        self.duration = float(default if dc.validation_duration is None else dc.validation_duration)

    @property
    def unit(self) -> str:
        """What the score measures."""
        return "mean reel power [W]" if self.pump else "mean distance [m]"

    def score(self, model: Any) -> float:
        """The validation score of ``model`` (anything with ``predict``; with
        ``deeprl.stochastic`` a model with an action distribution, whose draws come from each
        episode's own stream, :func:`kitetow.deeprl.evaluate.action_stream`)."""
        dc = deeprl_section(self.config)
        if self.pump:
            from kitetow.deeprl.evaluate import fly_pump_model
            from kitetow.rl.pump_trainer import REC_ENERGY

            seeds = [self.seed + i for i in range(self.n_episodes)]
            flights = fly_pump_model(
                self.config, model, dc.stochastic, dc.action_kind, seeds, wind=self.wind,
                duration=self.duration,
            )  # fmt: skip
            energy = sum(float(np.sum(rec[:, REC_ENERGY])) for _, rec in flights)
            return energy / (self.n_episodes * self.duration)
        from kitetow.deeprl.evaluate import DeepPolicy, evaluate_deep

        policy = DeepPolicy(
            "validation", model, dc.algo, dc.observation, dc.features, dc.action_kind,
            stochastic=dc.stochastic,
        )  # fmt: skip
        ds = evaluate_deep(
            self.config, policy, n_episodes=self.n_episodes, duration=self.duration,
            seed=self.seed, wind=self.wind,
        )  # fmt: skip
        return float(np.mean(ds["distance"].values))


# ----------------------------------------------------------------------------- training
def train_deep_run(
    run_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    max_decisions: int | None = None,
) -> RunResult:
    """Train the deep-RL run in ``run_dir`` (made by :func:`create_deep_run`) to
    ``deeprl.total_decisions``, checkpointing; with ``resume`` continue from its checkpoint.

    ``max_decisions`` stops this call (status ``"interrupted"``, resumable) once that many
    more decisions were taken, as Ctrl-C does: for training in slices.
    """
    run_dir = Path(run_dir)
    say = log if log is not None else (lambda _m: None)
    config = load_run_config(run_dir)
    dc = deeprl_section(config)
    sb3()
    from stable_baselines3.common.callbacks import BaseCallback

    ckpt: Checkpoint | None = None
    if (run_dir / CHECKPOINT_JSON).exists():
        if not resume:
            raise RunError(f"{run_dir}: has a checkpoint; continue it with: {resume_hint(run_dir)}")
        ckpt = Checkpoint.load(run_dir)
        for idx, p in _parts(run_dir):
            if idx >= ckpt.n_parts:
                p.unlink()
        seed = resume_seed(config.seed, ckpt.decisions)
        venv = _make_venv(config, dc.n_envs, seed)
        model = load_model(config, run_dir / ckpt.model, venv)
        model.set_random_seed(seed)
        if ckpt.replay_buffer is not None:
            model.load_replay_buffer(run_dir / ckpt.replay_buffer)
        say(f"resuming at {ckpt.decisions} decisions, {ckpt.episodes} episodes")
    else:
        for _, p in _parts(run_dir):
            p.unlink()
        venv = _make_venv(config, dc.n_envs, config.seed)
        model = make_model(config, venv)

    validator = Validator(config, venv.vector_env.wind) if dc.validation_episodes else None
    n_parts = ckpt.n_parts if ckpt else 0
    wall_before = ckpt.wall_time if ckpt else 0.0
    episodes0 = ckpt.episodes if ckpt else 0
    decisions0 = int(model.num_timesteps)
    window = config.train.moving_average_episodes
    recent: deque[float] = deque(maxlen=window)
    elog = _episode_log(config, dc.n_envs, episodes0)
    if n_parts:
        recent.extend(load_metrics(run_dir)[elog.score][-window:].tolist())
    flag = StopFlag()
    t_start = time.perf_counter()
    every = dc.checkpoint_every_decisions
    stop_at = None if max_decisions is None else decisions0 + int(max_decisions)

    def wall() -> float:
        return wall_before + time.perf_counter() - t_start

    def write_status(status: str, decisions: int) -> None:
        write_json(
            run_dir / STATUS_FILE,
            {
                "status": status, "decisions": decisions, "budget": dc.total_decisions,
                "episodes": elog.episodes, "wall_time_s": wall(), "updated": _now(),
            },
        )  # fmt: skip

    def checkpoint(decisions: int) -> None:
        nonlocal n_parts, ckpt
        part = elog.take()
        if part["return"].size:
            atomic_savez(run_dir / METRICS_DIR / part_name(n_parts), part)
            n_parts += 1
        model_name = f"{CHECKPOINT_DIR}/model_{decisions:012d}.zip"
        atomic_write(run_dir / model_name, lambda tmp: model.save(tmp))
        replay = None
        if dc.algo in OFF_POLICY:
            replay = f"{CHECKPOINT_DIR}/replay_{decisions:012d}.pkl"
            atomic_write(run_dir / replay, lambda tmp: model.save_replay_buffer(tmp))
        old = ckpt
        validation = list(old.validation) if old is not None else []
        best_model = old.best_model if old is not None else None
        if validator is not None and not flag.stop:
            score = validator.score(model)
            best = old.best if old is not None else None
            validation.append({"decisions": decisions, "score": score, "wall_time_s": wall()})
            if best is None or score > best["score"]:
                best_model = f"{CHECKPOINT_DIR}/best_{decisions:012d}.zip"
                atomic_write(run_dir / best_model, lambda tmp: model.save(tmp))
            say(f"validation at {decisions} decisions: {validator.unit} {score:.6g}")
        ckpt = Checkpoint(
            decisions, elog.episodes, n_parts, wall(), model_name, replay, validation, best_model
        )
        ckpt.save(run_dir)
        if old is not None:
            kept = (ckpt.model, ckpt.replay_buffer, ckpt.best_model)
            for name in (old.model, old.replay_buffer, old.best_model):
                if name is not None and name not in kept:
                    (run_dir / name).unlink(missing_ok=True)
        write_status("running", decisions)

    class RunCallback(BaseCallback):
        """Logs episodes, checkpoints, updates the progress bar, stops on a signal."""

        def __init__(self, bar: TrainingProgress) -> None:
            super().__init__(verbose=0)
            self.bar = bar
            self.next_ckpt = (decisions0 // every + 1) * every
            self.t_shown = 0.0
            self.d_shown = decisions0

        def _on_training_start(self) -> None:
            elog.start(venv.last_info)

        def _on_step(self) -> bool:
            n = int(self.num_timesteps)
            recent.extend(elog.step(venv.last_info, self.locals["dones"], n, wall()))
            now = time.perf_counter()
            if now - self.t_shown >= 0.5:
                rate = (n - self.d_shown) / (now - self.t_shown) if self.t_shown else 0.0
                self.bar.update(n, elog.episodes, rate, float(np.mean(recent)) if recent else None)
                self.t_shown, self.d_shown = now, n
            if n >= self.next_ckpt:
                checkpoint(n)
                self.next_ckpt = (n // every + 1) * every
            if stop_at is not None and n >= stop_at:
                flag.stop = True
            return not flag.stop

    remaining = dc.total_decisions - decisions0
    write_status("running", decisions0)
    with (
        catch_signals(flag),
        TrainingProgress(progress, dc.total_decisions, decisions0, window, label="deeprl") as bar,
    ):
        if remaining > 0 and (stop_at is None or stop_at > decisions0):
            model.learn(
                total_timesteps=remaining,
                callback=RunCallback(bar),
                reset_num_timesteps=ckpt is None,
                progress_bar=False,
            )
        decisions = int(model.num_timesteps)
        if ckpt is None or ckpt.decisions != decisions or elog.rows:
            checkpoint(decisions)
    venv.close()
    episodes = elog.episodes
    if flag.stop and decisions < dc.total_decisions:
        write_status("interrupted", decisions)
        if flag.signum is not None:
            say(
                f"interrupted by {signal.Signals(flag.signum).name} at {decisions} decisions; "
                f"continue with: {resume_hint(run_dir)}"
            )
        return RunResult(run_dir, "interrupted", episodes, decisions, wall())
    atomic_write(run_dir / MODEL_FILE, lambda tmp: model.save(tmp))
    assert ckpt is not None  # the last checkpoint above
    if ckpt.best_model is not None:
        best_src = run_dir / ckpt.best_model
        atomic_write(run_dir / BEST_MODEL_FILE, lambda tmp: shutil.copyfile(best_src, tmp))
    metrics = load_metrics(run_dir)
    total_wall = wall()
    summary = {
        "algo": dc.algo,
        "episodes": episodes,
        "decisions": decisions,
        "wall_time_s": total_wall,
        "decisions_per_s": decisions / total_wall if total_wall > 0 else None,
        **final_metrics(metrics, window),
    }
    if dc.task == "pump":  # no distance; the mean power of the last episodes instead
        del summary["final_mean_distance_m"]
        tail = metrics["mean_power"][-window:]
        summary["final_mean_power_w"] = float(np.mean(tail)) if tail.size else None
    if validator is not None:
        best = ckpt.best
        summary["validation"] = {
            "episodes": validator.n_episodes, "duration_s": validator.duration,
            "seed": validator.seed, "score": validator.unit, "select": dc.select,
            "best_decisions": None if best is None else best["decisions"],
            "best_score": None if best is None else best["score"],
            "history": ckpt.validation,
        }  # fmt: skip
        if best is not None:
            say(
                f"best validation: {validator.unit} {best['score']:.6g} after "
                f"{int(best['decisions'])} decisions ({BEST_MODEL_FILE})"
            )
    write_json(run_dir / SUMMARY_FILE, summary)
    write_status("complete", decisions)
    return RunResult(run_dir, "complete", episodes, decisions, total_wall)
