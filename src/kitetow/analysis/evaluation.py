"""Evaluation of a run directory: learned, distilled, mixed and baseline policies on the same
test episodes, the distilled table fitted from the learned policy's visits, and their files.

Files written into the run directory::

    snapshots/q_<decisions>.npz  greedy snapshots of the Q table during training (optional)
    q_selected.npz          the snapshot chosen on validation episodes (optional), see below
    selection.json          the validation results of every snapshot

    eval/<policy>.nc        per-episode results, per-decision records, trajectories (netCDF)
    eval/summary.json       distance statistics per policy (median, mean, quartiles [m]), crashes
    distilled.toml          the distilled table (readable, with the instructions as comments)
    distilled.csv           the same table as CSV (beta_lo_deg, beta_hi_deg, psi_target_deg)

**Snapshot selection** (small budgets). At budgets far below the paper's, the greedy policy
of the Q table swings between flying for the whole test episode and crashing (measured at 3e6
decisions: 0 to 20 crashes in 20 test episodes between checkpoints 2.5e5 decisions apart), so
the final table alone is a lottery. :class:`SnapshotTrainer` saves the Q table at fixed
fractions of the budget, :func:`select_snapshot` rolls out each greedy snapshot on
*validation* episodes (their own seed, distinct from the test episodes) and keeps the one with
the fewest crashes, then the largest median distance. The ``learned`` policy is that table
(:func:`learned_q`); without a selection it is the final table, as in the paper.

**Deep-RL runs** (a ``[deeprl]`` section, :mod:`kitetow.deeprl`): ``learned`` is the run's
stable-baselines3 model, flown on the same test episodes by
:func:`kitetow.deeprl.evaluate.evaluate_deep`; the baselines, distilled tables and Q table
files work as for a tabular run, ``mixed`` (which needs a Q table) is refused.

**Another wind** (:func:`evaluate_run` with ``test_wind``, ``kitetow evaluate RUN --wind W
--out DIR``): the same test episodes flown in the wind ``W`` go to a folder of their own,
never ``eval/``::

    DIR/<policy>.nc         as eval/<policy>.nc, with the wind in its attributes
    DIR/summary.json        as eval/summary.json
    DIR/wind.json           the run and the wind (name and validated [wind] section)

An evaluation file is reused when it was made with the same policy, seed, episodes, length,
protocol, configuration and wind (so an interrupted pipeline continues where it stopped); the
attributes ``wind_name``, ``wind_config_json`` and ``wind_json`` say which wind it flew in.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from kitetow._io import open_npz
from kitetow._run_files import (
    DISTILLED_CSV,
    DISTILLED_TOML,
    EVAL_DIR,
    SELECTED_Q,
    SELECTION_JSON,
    SNAPSHOT_DIR,
    SUMMARY_FILE,
)
from kitetow.config import Config
from kitetow.config.wind_spec import WindSpec, wind_json
from kitetow.constants import DEG
from kitetow.deeprl.evaluate import DeepPolicy, evaluate_deep, load_deep_policy
from kitetow.physics.decision import N_ACTIONS
from kitetow.rl.distill import (
    AlphaRule,
    DistilledPolicy,
    FitMethod,
    fit_distilled,
    load_distilled,
)
from kitetow.rl.evaluate import (
    Policy,
    Protocol,
    evaluate,
    load_evaluation,
    save_evaluation,
    summary,
)
from kitetow.rl.sarsa import load_q
from kitetow.rl.spaces import ObservationSpace
from kitetow.rl.trainer import Trainer, TrainerState, config_hash
from kitetow.runs import load_q_table, load_run_config

#: Named policies :func:`build_policy` understands (anything else is a file).
POLICY_NAMES: tuple[str, ...] = ("learned", "distilled", "mixed", "random", "fixed")
#: Decisions before this time are the transient; the visit map and the fit use t >= it [s].
TRANSIENT_S = 100.0
#: ``wind_name`` of an evaluation in the run's own wind (the one it trained in).
OWN_WIND = "own"
#: The record of an evaluation folder in another wind: the run and the wind (JSON).
EVAL_WIND_FILE = "wind.json"


@dataclass(frozen=True)
class EvalSettings:
    """Test-episode settings shared by every policy of one comparison.

    Attributes
    ----------
    episodes
        Number of test episodes [-].
    duration
        Episode length [s].
    seed
        Seed of the test episodes (same initial conditions for every policy).
    protocol
        ``"random"`` (random flow-time offsets) or ``"paper"`` (flow from its start).
    every
        Trajectory sampling interval [decisions].
    switch_time
        Mixed policy: learned before, distilled after [s].
    """

    episodes: int
    duration: float
    seed: int
    protocol: Protocol = "random"
    every: int = 2
    switch_time: float = 100.0

    def __post_init__(self) -> None:
        """``ValueError`` naming the option (as the command line spells it) and the value."""
        checks = (
            ("--episodes", self.episodes, self.episodes >= 1, "an integer >= 1"),
            ("--length", self.duration, math.isfinite(self.duration) and self.duration > 0,
             "a finite number > 0 [s]"),
            ("--seed", self.seed, self.seed >= 0, "an integer >= 0"),
            ("--protocol", self.protocol, self.protocol in ("random", "paper"),
             "random or paper"),
            ("--every", self.every, self.every >= 1, "an integer >= 1 [decisions]"),
            ("--switch-time", self.switch_time,
             math.isfinite(self.switch_time) and self.switch_time >= 0,
             "a finite number >= 0 [s]"),
        )  # fmt: skip
        for option, value, ok, expected in checks:
            if not ok:
                raise ValueError(f"{option} {value}: expected {expected}")

    @classmethod
    def from_config(
        cls,
        config: Config,
        episodes: int | None = None,
        duration: float | None = None,
        seed: int | None = None,
        protocol: Protocol = "random",
        every: int = 2,
        switch_time: float | None = None,
    ) -> EvalSettings:
        """Defaults from ``config.evaluate`` and ``config.seed + 1``."""
        ev = config.evaluate
        return cls(
            episodes=ev.episodes if episodes is None else int(episodes),
            duration=ev.duration if duration is None else float(duration),
            seed=config.seed + 1 if seed is None else int(seed),
            protocol=protocol,
            every=int(every),
            switch_time=ev.switch_time if switch_time is None else float(switch_time),
        )


def eval_path(run_dir: str | Path, name: str) -> Path:
    """Where the evaluation of policy ``name`` is stored."""
    return Path(run_dir) / EVAL_DIR / f"{name}.nc"


# ----------------------------------------------------------------------------- distillation
def fit_from_evaluation(
    ds: xr.Dataset,
    *,
    method: FitMethod = "linear",
    t_min: float = TRANSIENT_S,
    alpha_rule: AlphaRule = "max",
    alpha_target_deg: float | None = None,
) -> DistilledPolicy:
    """Fit the distilled table to the (beta_{t-1}, psi_t) visits of an evaluation at t >= t_min."""
    from kitetow.analysis.policy import Records, lagged_visits

    rec = Records.from_dataset(ds)
    counts = lagged_visits(rec, t_min=t_min, lag=1)
    if counts.sum() == 0:  # every episode ended before t_min: use what there is
        counts = lagged_visits(rec, t_min=0.0, lag=1)
    a_max = float(rec.alpha_grid[-1] / DEG)
    pol = fit_distilled(
        counts,
        rec.beta_edges / DEG,
        rec.psi_grid / DEG,
        method=method,
        alpha_rule=alpha_rule,
        alpha_target_deg=a_max if alpha_target_deg is None else alpha_target_deg,
    )
    fit = {**pol.fit, "t_min_s": t_min, "source_policy": str(ds.attrs.get("policy", ""))}
    return DistilledPolicy(
        pol.beta_edges_deg, pol.psi_target_deg, pol.alpha_rule, pol.alpha_target_deg, fit
    )


def save_distilled(run_dir: str | Path, table: DistilledPolicy) -> list[Path]:
    """Write ``distilled.toml`` and ``distilled.csv`` into the run directory."""
    run_dir = Path(run_dir)
    return [table.save(run_dir / DISTILLED_TOML), table.save(run_dir / DISTILLED_CSV)]


def load_run_distilled(run_dir: str | Path) -> DistilledPolicy | None:
    """The run's distilled table, or None if it has none yet."""
    path = Path(run_dir) / DISTILLED_TOML
    return load_distilled(path) if path.exists() else None


# ----------------------------------------------------------------------------- snapshots
class SnapshotTrainer(Trainer):
    """A :class:`~kitetow.rl.trainer.Trainer` that also saves the Q table every ``every``
    decisions from ``start`` on, into ``folder/q_<decisions>.npz`` (arrays ``q``, ``visits``).

    Pass it to :func:`kitetow.runs.train_run` (``trainer=``). Snapshots are taken between
    chunks (at most ``train.chunk_decisions`` after each threshold), so they are deterministic
    and a resumed run rewrites the same files.
    """

    def __init__(
        self, config: Config, wind: Any, folder: str | Path, start: int, every: int
    ) -> None:
        super().__init__(config, wind)
        if every < 1 or start < 0:
            raise ValueError(f"snapshots: start = {start}, every = {every}: need >= 0 and >= 1")
        self.folder = Path(folder)
        self.start = int(start)
        self.every = int(every)

    def _next_after(self, decisions: int) -> int:
        if decisions < self.start:
            return self.start
        return self.start + ((decisions - self.start) // self.every + 1) * self.every

    def run_chunk(
        self, state: TrainerState, max_episodes: int, max_decisions: int | None = None
    ) -> dict[str, NDArray[Any]]:
        """:meth:`Trainer.run_chunk`, then a snapshot if a threshold was crossed."""
        before = state.decisions
        m = super().run_chunk(state, max_episodes, max_decisions)
        if self._next_after(before) <= state.decisions < int(state.budget[0]):
            from kitetow.rl.trainer import atomic_savez

            atomic_savez(
                self.folder / f"q_{state.decisions:012d}.npz",
                {"q": state.q, "visits": state.visits},
            )
        return m


def snapshot_paths(run_dir: str | Path) -> list[Path]:
    """The run's Q snapshots, in training order."""
    folder = Path(run_dir) / SNAPSHOT_DIR
    return sorted(folder.glob("q_*.npz")) if folder.is_dir() else []


def learned_q(run_dir: str | Path) -> NDArray[np.float64]:
    """The learned policy's Q table: ``q_selected.npz`` if a snapshot was selected, else the
    final table (or the last checkpoint's)."""
    sel = Path(run_dir) / SELECTED_Q
    if sel.exists():
        with open_npz(sel) as z:
            return np.asarray(z["q"], dtype=np.float64)
    q, _ = load_q_table(run_dir)
    return q


def select_snapshot(
    run_dir: str | Path,
    settings: EvalSettings,
    *,
    finalists: int = 0,
    final_settings: EvalSettings | None = None,
    wind: Any = None,
    progress_factory: Callable[[str], Callable[[int, int], None]] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Roll out every snapshot and the final table greedily on validation episodes
    (``settings``, whose seed must differ from the test episodes'), keep the best as
    ``q_selected.npz`` and write ``selection.json``; returns the selection record.

    Best = fewest crashes, then largest median distance. With ``finalists`` > 0 and
    ``final_settings``, the ``finalists`` best of the first round are flown again on the
    episodes of ``final_settings`` (another seed, also not the test episodes) and the best
    by crashes over both rounds, then median distance in the second, is kept: choosing among
    many candidates on few episodes favours the lucky ones, and the second, independent round
    measures the chosen few without that bias.
    """
    run_dir = Path(run_dir)
    say = log if log is not None else (lambda _m: None)
    config = load_run_config(run_dir)
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    q_final, _ = load_q_table(run_dir)
    candidates: list[tuple[str, NDArray[np.float64]]] = []
    for p in snapshot_paths(run_dir):
        with open_npz(p) as z:
            candidates.append((p.stem, np.asarray(z["q"], dtype=np.float64)))
    candidates.append(("final", q_final))

    def fly(name: str, q: NDArray[np.float64], st: EvalSettings, label: str) -> dict[str, Any]:
        prog = progress_factory(f"{label} {name}") if progress_factory is not None else None
        ds = evaluate(
            config, Policy.learned(q, name=name), n_episodes=st.episodes,
            duration=st.duration, seed=st.seed, protocol=st.protocol,
            wind=wind, every=max(st.every, 8), progress=prog,
        )  # fmt: skip
        s = summary(ds)
        say(f"{label} {name}: {s['crashes']}/{s['episodes']} crashes, median "
            f"{s['distance_median_m']:.0f} m")  # fmt: skip
        return {"crashes": s["crashes"], "distance_median_m": s["distance_median_m"],
                "distance_mean_m": s["distance_mean_m"]}  # fmt: skip

    rows = []
    for name, q in candidates:
        decisions = int(name[2:]) if name.startswith("q_") else int(config.train.budget_decisions)
        rows.append(
            {"snapshot": name, "decisions": decisions, **fly(name, q, settings, "validation")}
        )
    order = sorted(
        range(len(rows)), key=lambda i: (rows[i]["crashes"], -rows[i]["distance_median_m"])
    )
    best = order[0]
    second = final_settings if finalists > 0 else None
    if second is not None:
        for i in order[:finalists]:
            rows[i]["final_round"] = fly(
                rows[i]["snapshot"], candidates[i][1], second, "final round"
            )
        best = min(order[:finalists], key=lambda i: (
            rows[i]["crashes"] + rows[i]["final_round"]["crashes"],
            -rows[i]["final_round"]["distance_median_m"]))  # fmt: skip
    from kitetow.rl.trainer import atomic_savez

    atomic_savez(run_dir / SELECTED_Q, {"q": candidates[best][1]})
    record = {
        "selected": rows[best]["snapshot"],
        "selected_decisions": rows[best]["decisions"],
        "validation_episodes": settings.episodes,
        "validation_duration_s": settings.duration,
        "validation_seed": settings.seed,
        "finalists": finalists if second is not None else 0,
        "final_round_episodes": second.episodes if second is not None else 0,
        "final_round_seed": second.seed if second is not None else None,
        "candidates": rows,
    }
    (run_dir / SELECTION_JSON).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    say(f"learned policy: {rows[best]['snapshot']} ({rows[best]['decisions']} decisions)")
    return record


# ----------------------------------------------------------------------------- policies
def build_policy(
    spec: str,
    config: Config,
    q: NDArray[np.float64],
    distilled: DistilledPolicy | None,
    switch_time: float,
    source: str = "policy",
) -> Policy:
    """The policy named ``spec`` (:data:`POLICY_NAMES`) or read from the file ``spec``:
    a distilled table (``.toml``/``.csv``) or a Q table (``.npy``/``.npz``/other = CSV).

    ``source`` names where ``spec`` came from in the errors about a Q table file (e.g. the
    command-line option ``--policy``; see :func:`kitetow.rl.sarsa.load_q`)."""
    if spec == "learned":
        return Policy.learned(q)
    if spec in ("distilled", "mixed"):
        if distilled is None:
            raise ValueError(f"policy {spec!r} needs a distilled table (none fitted yet)")
        rule = distilled.policy(config, name="distilled")
        return rule if spec == "distilled" else Policy.mixed(q, rule, switch_time)
    if spec == "random":
        return Policy.random()
    if spec == "fixed":
        return Policy.fixed_control(config)
    path = Path(spec)
    if not path.exists():
        raise ValueError(f"policy {spec!r}: not one of {', '.join(POLICY_NAMES)} and no such file")
    if path.suffix.lower() in (".toml", ".csv") and _is_table(path):
        return load_distilled(path).policy(config, name=path.stem)
    n_s = q.shape[0]
    return Policy.learned(load_q(path, n_s, q.shape[1], source=source), name=path.stem)


def _is_table(path: Path) -> bool:
    if path.suffix.lower() == ".toml":
        return True
    first = path.read_text(encoding="utf-8").splitlines()[:1]
    return bool(first) and "psi_target_deg" in first[0]


# ----------------------------------------------------------------------------- evaluation
def _q_hash(q: NDArray[np.float64] | None) -> str | None:
    if q is None:
        return None
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(q, dtype=np.float64).tobytes()).hexdigest()


def _matches(
    ds: xr.Dataset,
    policy: Policy | DeepPolicy,
    settings: EvalSettings,
    config: Config,
    wind: Any,
) -> bool:
    a = ds.attrs
    return (
        a.get("q_sha256") == _q_hash(policy.q)
        and a.get("wind_json") == json.dumps(wind.describe(), default=str)
        and a.get("policy_json") == json.dumps(policy.describe())
        and int(a.get("seed", -1)) == settings.seed
        and int(ds.sizes.get("episode", -1)) == settings.episodes
        and abs(float(a.get("duration_s", -1.0)) - settings.duration) < 1e-9
        and a.get("protocol") == settings.protocol
        and int(a.get("sample_every_decisions", -1)) == settings.every
        and a.get("config_sha256") == config_hash(config)
    )


def evaluate_policy(
    run_dir: str | Path,
    policy: Policy | DeepPolicy,
    settings: EvalSettings,
    *,
    config: Config | None = None,
    wind: Any = None,
    progress: Callable[[int, int], None] | None = None,
    reuse: bool = True,
    eval_dir: str | Path | None = None,
    wind_name: str = OWN_WIND,
) -> xr.Dataset:
    """Evaluate ``policy`` on the run's test episodes; store ``<eval_dir>/<name>.nc`` (or reuse
    it); ``eval_dir`` defaults to the run's ``eval/``.

    ``config`` is the configuration flown (default: the run's; for another wind, the run's
    with that wind, :meth:`~kitetow.config.wind_spec.WindSpec.config_for`) and ``wind`` its
    source (default built from ``config.wind``). The dataset records the wind in its
    attributes: ``wind_name`` (``wind_name``: the run's own wind is :data:`OWN_WIND`),
    ``wind_config_json`` (the validated wind section), ``wind_json`` (the source's
    description); a stored file is reused only if it was made in the same wind.

    A :class:`~kitetow.deeprl.evaluate.DeepPolicy` flies the same test episodes through
    :func:`kitetow.deeprl.evaluate.evaluate_deep`."""
    config = load_run_config(run_dir) if config is None else config
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    folder = Path(run_dir) / EVAL_DIR if eval_dir is None else Path(eval_dir)
    path = folder / f"{policy.name}.nc"
    if reuse and path.exists():
        try:
            old = load_evaluation(path)
        except (OSError, ValueError):
            old = None
        if old is not None and _matches(old, policy, settings, config, wind):
            return old
    q_hash = _q_hash(policy.q)
    fly: Callable[..., xr.Dataset] = evaluate_deep if isinstance(policy, DeepPolicy) else evaluate
    ds = fly(
        config, policy, n_episodes=settings.episodes, duration=settings.duration,
        seed=settings.seed, protocol=settings.protocol, wind=wind, every=settings.every,
        progress=progress,
    )  # fmt: skip
    if q_hash is not None:
        ds.attrs["q_sha256"] = q_hash
    ds.attrs["wind_name"] = wind_name
    ds.attrs["wind_config_json"] = wind_json(config)
    save_evaluation(ds, path)
    return ds


def write_summary(
    run_dir: str | Path,
    summaries: dict[str, dict[str, Any]],
    eval_dir: str | Path | None = None,
) -> Path:
    """Merge per-policy summaries into ``summary.json`` of ``eval_dir`` (default the run's
    ``eval/``)."""
    folder = Path(run_dir) / EVAL_DIR if eval_dir is None else Path(eval_dir)
    path = folder / SUMMARY_FILE
    old: dict[str, Any] = {}
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            old = {}
    old.update(summaries)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(old, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def check_eval_dir(
    run_dir: str | Path, out: str | Path, test_wind: WindSpec, option: str = "--out"
) -> Path:
    """Check, before any work, that ``out`` can receive the evaluation of the run
    ``run_dir`` in the wind ``test_wind``: not the run's own ``eval/``, and new, empty, or an
    earlier evaluation of the same run in the same wind (its :data:`EVAL_WIND_FILE` says
    which). Raises :class:`~kitetow.runs.OutputError` naming ``option`` and ``out``."""
    from kitetow.runs import OutputError, check_output_dir

    run_dir, out = Path(run_dir), Path(out)
    own = run_dir / EVAL_DIR
    if out.resolve() == own.resolve():
        raise OutputError(
            f"{option} {out}: the run's own evaluation folder (its policies in the wind they "
            "trained in); expected another folder for an evaluation in another wind"
        )
    record = out / EVAL_WIND_FILE
    if not record.is_file():
        return check_output_dir(out, option)
    want = wind_record(run_dir, test_wind.name, test_wind.config_for(load_run_config(run_dir)))
    try:
        have = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        have = None
    if have != want:
        what = (
            f"run {have.get('run')} in wind {have.get('wind_name')!r}"
            if isinstance(have, dict)
            else "a damaged record"
        )
        raise OutputError(
            f"{option} {out}: holds the evaluation of {what} ({EVAL_WIND_FILE}); expected a new "
            f"folder, or an earlier evaluation of {run_dir} in wind {test_wind.name!r} to continue"
        )
    return out


def wind_record(run_dir: Path, name: str, config: Config) -> dict[str, Any]:
    """What :data:`EVAL_WIND_FILE` records: the run, the wind's name and its section."""
    return {
        "run": str(run_dir.resolve()),
        "wind_name": name,
        "wind": json.loads(wind_json(config)),
    }


def evaluate_run(
    run_dir: str | Path,
    policies: Sequence[str] = POLICY_NAMES,
    settings: EvalSettings | None = None,
    *,
    wind: Any = None,
    test_wind: WindSpec | None = None,
    eval_dir: str | Path | None = None,
    fit_method: FitMethod = "linear",
    refit: bool = False,
    progress_factory: Callable[[str], Callable[[int, int], None]] | None = None,
    log: Callable[[str], None] | None = None,
    source: str = "policy",
    deep_model: str | None = None,
    deep_stochastic: bool | None = None,
) -> dict[str, xr.Dataset]:
    """Evaluate the named policies (or files) of a run on the same test episodes.

    In a deep-RL run ``learned`` is its model: ``deep_model`` ``"final"`` or ``"best"``
    (:func:`kitetow.deeprl.evaluate.load_deep_policy`), by default the run's
    ``deeprl.select``; ``deep_stochastic`` makes it draw its actions from its distribution
    (default the run's ``deeprl.stochastic``). A SARSA run refuses both.

    ``distilled`` and ``mixed`` use the run's ``distilled.toml``; when it is missing (or with
    ``refit``) it is fitted first from the learned policy's evaluation (made if needed).
    ``source`` names where the policy files came from in errors (:func:`build_policy`).

    **Another wind.** With ``test_wind``, the policies fly the same test episodes (same
    seed, length and protocol) in that wind instead of the run's own, and the files go to
    ``eval_dir`` (required, never the run's ``eval/``; see :func:`check_eval_dir`), which
    also receives :data:`EVAL_WIND_FILE` (the run and the wind). ``distilled`` and ``mixed``
    then need the run's distilled table (it is fitted only in the run's own wind).
    ``wind`` is the source of the wind flown, if already built.

    Returns
    -------
    dict
        Policy name -> evaluation dataset (also written to ``eval/`` or ``eval_dir``, with
        its ``summary.json``).
    """
    run_dir = Path(run_dir)
    say = log if log is not None else (lambda _m: None)
    config = load_run_config(run_dir)
    settings = EvalSettings.from_config(config) if settings is None else settings
    wind_name = OWN_WIND
    if test_wind is not None:
        if eval_dir is None:
            raise ValueError(
                f"wind {test_wind.name!r}: an evaluation in another wind needs its own folder "
                f"(eval_dir); {run_dir / EVAL_DIR} holds the run's own"
            )
        check_eval_dir(run_dir, eval_dir, test_wind, option="eval_dir")
        config = test_wind.config_for(config)
        wind_name = test_wind.name
        if refit:
            raise ValueError(
                f"wind {test_wind.name!r}: the distilled table is refitted only in the run's own "
                "wind (kitetow evaluate RUN -p distilled)"
            )
    elif eval_dir is not None:
        raise ValueError("eval_dir: only with test_wind (the run's own evaluation is in eval/)")
    deep = config.deeprl is not None
    if deep_model is not None and not deep:
        raise ValueError(f"{run_dir}: model {deep_model!r}: only a deep-RL run has models")
    if deep_stochastic is not None and not deep:
        raise ValueError(
            f"{run_dir}: stochastic = {deep_stochastic}: only a deep-RL run has a stochastic "
            "policy (a SARSA run's is greedy)"
        )
    if deep:
        for spec in policies:
            if spec == "mixed":
                raise ValueError(
                    f"{run_dir}: policy 'mixed' needs a Q table; a deep-RL run has none (valid: "
                    "learned, distilled, random, fixed, or a file)"
                )
        space = ObservationSpace.from_config(config)
        q = np.zeros((space.n_states, N_ACTIONS))  # only the shape, for Q table files
    else:
        q = learned_q(run_dir)
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    out: dict[str, xr.Dataset] = {}
    deep_policy: DeepPolicy | None = None

    def learned() -> Policy | DeepPolicy:
        nonlocal deep_policy
        if not deep:
            return Policy.learned(q)
        if deep_policy is None:
            deep_policy = load_deep_policy(run_dir, model=deep_model, stochastic=deep_stochastic)
        return deep_policy

    def build(spec: str) -> Policy | DeepPolicy:
        if spec == "learned":
            return learned()
        return build_policy(spec, config, q, distilled, settings.switch_time, source=source)

    def run(policy: Policy | DeepPolicy) -> xr.Dataset:
        prog = progress_factory(policy.name) if progress_factory is not None else None
        ds = evaluate_policy(
            run_dir, policy, settings, config=config, wind=wind, progress=prog,
            eval_dir=eval_dir, wind_name=wind_name,
        )  # fmt: skip
        s = summary(ds)
        say(
            f"{policy.name}: median {s['distance_median_m']:.0f} m, mean "
            f"{s['distance_mean_m']:.0f} m, crashes {s['crashes']}/{s['episodes']}"
        )
        return ds

    distilled = None if refit else load_run_distilled(run_dir)
    for spec in policies:  # every file and name is checked before the first evaluation
        if spec not in ("distilled", "mixed", "learned"):
            build(spec)
    if "learned" in policies:
        learned()  # the model (or Q table) is read before the first evaluation too
    need_table = any(p in ("distilled", "mixed") for p in policies)
    if need_table and distilled is None and test_wind is not None:
        raise ValueError(
            f"{run_dir}: policies 'distilled' and 'mixed' in wind {test_wind.name!r} need the "
            f"run's distilled table ({DISTILLED_TOML}), fitted in its own wind: run kitetow "
            "evaluate RUN -p distilled first"
        )
    if eval_dir is not None:
        folder = Path(eval_dir)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / EVAL_WIND_FILE).write_text(
            json.dumps(wind_record(run_dir, wind_name, config), indent=2) + "\n",
            encoding="utf-8",
        )
    if need_table and distilled is None:
        out["learned"] = run(learned())
        distilled = fit_from_evaluation(out["learned"], method=fit_method)
        paths = save_distilled(run_dir, distilled)
        say(f"distilled table -> {paths[0]}")
    for spec in policies:
        pol = build(spec)
        if pol.name in out:
            continue
        out[pol.name] = run(pol)
    write_summary(run_dir, {k: summary(v) for k, v in out.items()}, eval_dir)
    return out
