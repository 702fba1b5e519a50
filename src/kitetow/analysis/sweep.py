"""The evaluation of a sweep's trials and the sweep report (``kitetow sweep report``).

:func:`evaluate_trial` is the standard evaluation of ``kitetow evaluate RUN`` (the learned
policy on ``evaluate.episodes`` test episodes of ``evaluate.duration``, seed = run seed + 1),
run after training when the sweep file says ``evaluate = true``.

:func:`sweep_table` gathers one row per trial: its name (and, in list mode, the name of its
``[[trial]]`` table), the value of every swept key, its state, the final numbers of
``summary.json``, the learning speed of its training curve (:func:`learning_speed`) and, if
present, the evaluation of ``eval/summary.json``. :func:`write_sweep_report` writes it as
``trials.csv`` (and ``trials.parquet`` when pyarrow is installed), ``report.md`` /
``report.html`` with the table, and the learning curves, median and min-max band over the
trials of a group (the seeds): in grid mode ``figures/learning_curves_<axis>.png/.pdf``
grouped by each swept key but the seed; in list mode grouped by the ``[[trial]]`` tables, one
figure per value of each other axis (``learning_curves_trial_<axis>=<value>``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kitetow._plotting import moving_average
from kitetow._run_files import EVAL_DIR, METRICS_DIR, SUMMARY_FILE
from kitetow.analysis.figures import grouped_learning_curves_figure, save_figure
from kitetow.analysis.policy import MANOEUVRE_KEYS, manoeuvre_summary
from kitetow.analysis.report import figure, h1, h2, para, table, write_report
from kitetow.runs import load_metrics, load_run_config
from kitetow.sweep import TRIALS_DIR, SweepError, read_manifest, trial_status
from kitetow.sweep.spec import UNSAFE_NAME_CHARS

#: What ``write_sweep_report`` writes into its folder (replaced only with ``overwrite``).
REPORT_OUTPUTS: tuple[str, ...] = (
    "trials.csv",
    "trials.parquet",
    "report.md",
    "report.html",
    "figures",
)
#: Columns from the run's ``summary.json`` (written when training completes).
TRAIN_COLUMNS: tuple[str, ...] = (
    "episodes",
    "decisions",
    "wall_time_s",
    "decisions_per_s",
    "final_mean_distance_m",
    "final_mean_return_m",
    "final_crash_fraction",
    "final_mean_length",
    "total_crashes",
)
#: Columns from the ``validation`` of a deep-RL run's ``summary.json`` (``deeprl.validation_
#: episodes`` > 0), prefixed ``validation_``; in the table when a trial has them.
VALIDATION_COLUMNS: tuple[str, ...] = ("best_score", "best_decisions", "score")
#: Columns of :func:`learning_speed` (training distance of a complete run).
SPEED_COLUMNS: tuple[str, ...] = ("plateau_m", "episodes_to_95", "decisions_to_95")
#: Columns from ``eval/summary.json`` (learned policy) and the manoeuvre of ``eval/learned.nc``
#: (:func:`~kitetow.analysis.policy.manoeuvre_summary`), prefixed ``eval_``.
EVAL_COLUMNS: tuple[str, ...] = (
    "episodes",
    "duration_s",
    "distance_median_m",
    "distance_mean_m",
    "distance_q1_m",
    "distance_q3_m",
    "crashes",
    "crash_fraction",
    "mean_power_W",
    "mean_height_m",
    *MANOEUVRE_KEYS,
)


def evaluate_trial(run_dir: Path) -> dict[str, Any]:
    """``kitetow evaluate RUN`` with its defaults (learned policy); returns its summary."""
    from kitetow.analysis.evaluation import EvalSettings, evaluate_run
    from kitetow.rl.evaluate import summary

    settings = EvalSettings.from_config(load_run_config(run_dir))
    out = evaluate_run(run_dir, ["learned"], settings)
    return summary(out["learned"])


def learning_speed(
    distance: Sequence[float] | np.ndarray,
    decisions: Sequence[float] | np.ndarray,
    window: int,
    fraction: float = 0.95,
) -> dict[str, float | int | None]:
    """How fast a training curve learns: ``plateau_m``, the mean distance of the last 10 % of
    the episodes [m]; ``episodes_to_95`` and ``decisions_to_95``, the episode (counted from 1)
    and the decision count at the end of it at which the ``window``-episode moving average
    first reaches ``fraction`` of the plateau (the first ``window - 1`` episodes are skipped:
    their average is of fewer episodes). None where the curve has no finite distance or never
    gets there."""
    d = np.asarray(distance, dtype=np.float64)
    dec = np.asarray(decisions, dtype=np.float64)
    none: dict[str, float | int | None] = dict.fromkeys(SPEED_COLUMNS)
    if d.size == 0 or not np.isfinite(d).all():
        return none
    plateau = float(d[-max(d.size // 10, 1) :].mean())
    out: dict[str, float | int | None] = {**none, "plateau_m": plateau}
    episode = first_episode_at(d, window, fraction * plateau)
    if episode is not None:
        out["episodes_to_95"] = episode
        out["decisions_to_95"] = int(dec[episode - 1])
    return out


def first_episode_at(
    distance: Sequence[float] | np.ndarray, window: int, target: float
) -> int | None:
    """The episode (counted from 1) at which the ``window``-episode moving average of the
    training distance first reaches ``target`` [m] (the first ``window - 1`` episodes are
    skipped: their average is of fewer episodes), or None if it never does."""
    d = np.asarray(distance, dtype=np.float64)
    if d.size == 0:
        return None
    w = max(1, min(int(window), d.size))
    hit = np.nonzero(moving_average(d, w)[w - 1 :] >= target)[0]
    return int(hit[0]) + w if hit.size else None


def _speed(run_dir: Path, status: str | None) -> dict[str, float | int | None]:
    if status != "complete" or not (run_dir / METRICS_DIR).is_dir():
        return dict.fromkeys(SPEED_COLUMNS)
    m = load_metrics(run_dir)
    window = load_run_config(run_dir).train.moving_average_episodes
    return learning_speed(m["distance"], m["decisions"], window)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return data


def _manoeuvre(path: Path) -> dict[str, float]:
    """:func:`~kitetow.analysis.policy.manoeuvre_summary` of an evaluation file, on its
    periodic regime: t >= 100 s as in the paper, or the second half of episodes shorter than
    200 s. {} if the file is missing or unreadable (the table then has empty cells)."""
    import xarray as xr

    from kitetow.analysis.policy import Records, periodic_start

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            rec = Records.from_dataset(ds.load())
    except (OSError, ValueError, KeyError):
        return {}
    return manoeuvre_summary(rec, t_min=periodic_start(rec))


def _cell(value: Any) -> Any:
    if isinstance(value, dict | list):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return value


def sweep_table(sweep_dir: str | Path) -> tuple[list[str], list[dict[str, Any]]]:
    """Columns and rows (one per trial) of the sweep in ``sweep_dir``; a missing number is None.

    Columns: ``trial``, ``listed`` (list mode: the name of the trial's ``[[trial]]`` table),
    every key set by a trial (dotted, as in the sweep file), ``state`` (last state in the
    manifest), ``status`` (of the run directory), :data:`TRAIN_COLUMNS`,
    :data:`SPEED_COLUMNS` and ``eval_*`` (:data:`EVAL_COLUMNS`) when some trial was evaluated.
    """
    sweep_dir = Path(sweep_dir)
    manifest = read_manifest(sweep_dir)
    keys: dict[str, None] = {}
    for entry in manifest["trials"]:
        keys.update(dict.fromkeys(entry["values"]))
    listed = any("listed" in e for e in manifest["trials"])
    rows: list[dict[str, Any]] = []
    any_eval = any_validation = False
    for entry in manifest["trials"]:
        name = entry["name"]
        run_dir = sweep_dir / TRIALS_DIR / name
        row: dict[str, Any] = {"trial": name, "listed": entry.get("listed")}
        for k in keys:
            row[k] = _cell(entry["values"].get(k))
        row["state"] = manifest.get("states", {}).get(name, {}).get("state")
        row["status"] = trial_status(run_dir).get("status")
        summ = _read_json(run_dir / SUMMARY_FILE)
        for c in TRAIN_COLUMNS:
            row[c] = summ.get(c)
        val = summ.get("validation")
        any_validation |= isinstance(val, dict)
        for c in VALIDATION_COLUMNS:
            row[f"validation_{c}"] = val.get(c) if isinstance(val, dict) else None
        row.update(_speed(run_dir, row["status"]))
        ev = _read_json(run_dir / EVAL_DIR / SUMMARY_FILE).get("learned")
        if isinstance(ev, dict):
            any_eval = True
            ev = {**ev, **_manoeuvre(run_dir / EVAL_DIR / "learned.nc")}
        for c in EVAL_COLUMNS:
            row[f"eval_{c}"] = ev.get(c) if isinstance(ev, dict) else None
        rows.append(row)
    columns = ["trial", *(["listed"] if listed else []), *keys, "state", "status"]
    columns += [*TRAIN_COLUMNS, *SPEED_COLUMNS]
    if any_validation:
        columns += [f"validation_{c}" for c in VALIDATION_COLUMNS]
    if any_eval:
        columns += [f"eval_{c}" for c in EVAL_COLUMNS]
    return columns, [{c: r[c] for c in columns} for r in rows]


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.0f}" if abs(v) >= 100 else f"{v:.4g}"
    return str(v)


def write_csv(path: Path, columns: Sequence[str], rows: Sequence[dict[str, Any]]) -> Path:
    """The table as CSV (a missing value is an empty field)."""
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({c: "" if r[c] is None else r[c] for c in columns})
    return path


def write_parquet(path: Path, rows: Sequence[dict[str, Any]]) -> Path | None:
    """The table as Parquet if pyarrow is installed (it is not a dependency); else None."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    pq.write_table(pa.Table.from_pylist(list(rows)), path)
    return path


def learning_curves(
    sweep_dir: Path, names: Sequence[str]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Trial -> (decisions at the end of each episode, distance [m]) from its metrics files."""
    out = {}
    for name in names:
        run_dir = sweep_dir / TRIALS_DIR / name
        if not (run_dir / METRICS_DIR).is_dir():
            continue
        m = load_metrics(run_dir)
        if m["distance"].size:
            out[name] = (np.cumsum(m["length"]).astype(np.float64), m["distance"])
    return out


def _group_axes(manifest: dict[str, Any], group_by: str | None) -> list[str]:
    keys: dict[str, None] = {}
    listed = all("listed" in e for e in manifest["trials"]) and bool(manifest["trials"])
    if listed:
        keys["trial"] = None
    for entry in manifest["trials"]:
        keys.update(dict.fromkeys(entry["values"]))
    if group_by is not None:
        if group_by not in keys:
            raise SweepError(
                f"--group-by {group_by!r}: not a key of the sweep; expected one of "
                f"{', '.join(keys) or '(none)'}"
            )
        return [group_by]
    if listed:  # the [[trial]] tables are the comparison; the seeds make the band
        return ["trial"]
    return [k for k in keys if k != "seed"]


def _facets(manifest: dict[str, Any], axis: str) -> list[tuple[str, list[str]]]:
    """The figures of a grouping by the [[trial]] tables: (stem suffix, trials) for each value
    of each other axis but the seed, or one figure with every trial."""
    entries = manifest["trials"]
    others = [k for k in manifest.get("axes", {}) if k not in ("seed", axis)]
    if axis != "trial" or not others:
        return [("", [e["name"] for e in entries])]
    out: list[tuple[str, list[str]]] = []
    for k in others:
        by: dict[str, list[str]] = {}
        for e in entries:
            label = UNSAFE_NAME_CHARS.sub("-", _fmt(_cell(e["values"].get(k)))).strip("-")
            by.setdefault(f"_{k}={label}", []).append(e["name"])
        out += list(by.items())
    return out


def write_sweep_report(
    sweep_dir: str | Path,
    out: str | Path,
    *,
    group_by: str | None = None,
    window: int | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Path]:
    """Write the sweep report of ``sweep_dir`` into ``out``; returns the files by kind.

    ``group_by``: draw the learning curves grouped by this key only (default: one figure per
    swept key but ``seed``; a sweep over seeds only gets one figure with every trial).
    ``window``: moving-average window [episodes] (default ``train.moving_average_episodes``
    of the first trial).
    """
    sweep_dir, out = Path(sweep_dir), Path(out)
    say = log if log is not None else (lambda _m: None)
    manifest = read_manifest(sweep_dir)
    axes = _group_axes(manifest, group_by)
    columns, rows = sweep_table(sweep_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {"csv": write_csv(out / "trials.csv", columns, rows)}
    pq = write_parquet(out / "trials.parquet", rows)
    if pq is not None:
        files["parquet"] = pq

    names = [r["trial"] for r in rows]
    curves = learning_curves(sweep_dir, names)
    w, duration = 500, None
    if curves:
        cfg = load_run_config(sweep_dir / TRIALS_DIR / next(iter(curves)))
        w, duration = cfg.train.moving_average_episodes, cfg.episode.duration
    w = w if window is None else int(window)
    figs: list[tuple[str, str, str]] = []
    (out / "figures").mkdir(exist_ok=True)
    values = {
        e["name"]: {**e["values"], "trial": e.get("listed", e["name"])} for e in manifest["trials"]
    }
    for axis in axes or ["all"]:
        for suffix, members in _facets(manifest, axis):
            groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
            for name in members:
                if name not in curves:
                    continue
                value = _fmt(_cell(values[name].get(axis)))
                label = "all trials" if axis == "all" else f"{axis} = {value}"
                groups.setdefault(label, []).append(curves[name])
            if not groups:
                continue
            stem = "learning_curves" if axis == "all" else f"learning_curves_{axis}{suffix}"
            title = "learning curves" if axis == "all" else f"learning curves by {axis}"
            fig = grouped_learning_curves_figure(
                groups, w, episode_duration=duration,
                title=title + (f" ({suffix[1:]})" if suffix else ""),
            )  # fmt: skip
            save_figure(fig, str(out / "figures" / stem))
            files[stem] = out / "figures" / f"{stem}.png"
            figs.append((f"figures/{stem}.png", axis, suffix[1:]))

    blocks = [
        h1("Sweep report"),
        para(
            f"Sweep `{manifest.get('sweep_file', '')}` ({manifest.get('mode', '')} mode), "
            f"{len(rows)} trials in `{sweep_dir}`."
        ),
        h2("Trials"),
        table(columns, [[_fmt(r[c]) for c in columns] for r in rows]),
    ]
    if figs:
        blocks.append(h2("Learning curves"))
        for path, axis, facet in figs:
            by = "all trials" if axis == "all" else axis
            where = f" ({facet})" if facet else ""
            blocks.append(
                figure(
                    path,
                    f"{w}-episode moving average of the distance{where}, grouped by {by}: "
                    "median and min-max band over the trials of each group",
                )
            )
    md, html = write_report(blocks, out, "kitetow sweep report")
    files["markdown"], files["html"] = md, html
    say(f"report: {md}")
    return files
