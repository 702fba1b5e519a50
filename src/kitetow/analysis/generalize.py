"""The generalization matrix: every run's policy flown in every wind on the same test episodes.

Each cell (run, wind) is an evaluation in another wind
(:func:`kitetow.analysis.evaluation.evaluate_run` with ``test_wind``), stored in its own
folder, so a matrix that stopped (Ctrl-C, a crash) continues where it stopped: a cell whose
file was made with the same policy, test episodes and wind is reused. Files in the output
folder::

    cells/<run>/<wind>/          the cell's evaluation: <policy>.nc, summary.json, wind.json
    generalization.csv           one row per (run, wind): :data:`MATRIX_COLUMNS`
    generalization.md            the same table, readable, with the figure
    generalization.png / .pdf    heat map: median distance in colour, crashes annotated

Runs are named by their folder and winds by :attr:`~kitetow.config.wind_spec.WindSpec.name`;
both must be distinct. A cell whose wind cannot be built (a missing or damaged gridded file, a
synthetic wind without its extra) gets no numbers and an ``error`` naming the wind and the
reason; the other cells are evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kitetow._progress import BAR, COUNT, ELAPSED, Bars
from kitetow.analysis.evaluation import (
    POLICY_NAMES,
    EvalSettings,
    check_eval_dir,
    evaluate_run,
    load_run_distilled,
)
from kitetow.analysis.figures import generalization_figure, save_figure
from kitetow.analysis.report import figure, h1, para, table, to_markdown
from kitetow.analysis.sweep import write_csv
from kitetow.config import Config
from kitetow.config.wind_spec import WindSpec, describe_wind, wind_json
from kitetow.rl.evaluate import Protocol, summary
from kitetow.runs import OutputError, load_run_config

#: Folder of the cells inside the output folder.
CELLS_DIR = "cells"
#: Stem of the table and figure files.
MATRIX_STEM = "generalization"
#: What the matrix writes into its output folder (nothing else may be there).
MATRIX_OUTPUTS = (
    CELLS_DIR,
    f"{MATRIX_STEM}.csv",
    f"{MATRIX_STEM}.md",
    f"{MATRIX_STEM}.png",
    f"{MATRIX_STEM}.pdf",
)
#: Columns of the table, one row per (run, wind); units in the names, see docs/generalization.md.
MATRIX_COLUMNS: tuple[str, ...] = (
    "train_run",
    "train_wind",
    "test_wind",
    "test_wind_description",
    "same_wind",
    "policy",
    "episodes",
    "duration_s",
    "seed",
    "distance_median_m",
    "distance_q1_m",
    "distance_q3_m",
    "crashes",
    "mean_height_m",
    "error",
)
#: The summary numbers copied into a row.
_NUMBERS = ("distance_median_m", "distance_q1_m", "distance_q3_m", "crashes", "mean_height_m")
#: Errors of building a wind source that make one cell fail (the others go on).
_WIND_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, ImportError)


@dataclass(frozen=True)
class Cell:
    """One (run, wind) of the matrix: the run, its configuration, the wind and the folder."""

    run: Path
    run_name: str
    run_config: Config
    wind: WindSpec
    config: Config  # the run's configuration with the wind
    folder: Path
    settings: EvalSettings


@dataclass
class MatrixResult:
    """Rows of the table (one per cell, :data:`MATRIX_COLUMNS`; run by run, each in the winds
    in the order given) and the files written."""

    rows: list[dict[str, Any]]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The rows whose cell has no result (their ``error`` says why)."""
        return [r for r in self.rows if r["error"]]


def _unique(names: Sequence[str], sources: Sequence[str], what: str, fix: str) -> None:
    seen: dict[str, str] = {}
    for name, src in zip(names, sources, strict=True):
        if name in seen:
            raise ValueError(
                f"{what} {seen[name]} and {src}: the same name {name!r}; expected distinct "
                f"names ({fix})"
            )
        seen[name] = src


def check_matrix_dir(out: str | Path, option: str = "--out") -> Path:
    """``OutputError`` unless ``out`` is new, empty, or holds only a matrix's outputs."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{option} {out}: is a file; expected a directory (new or empty)")
    if out.is_dir():
        other = sorted({p.name for p in out.iterdir()} - set(MATRIX_OUTPUTS))
        if other:
            shown = ", ".join(other[:3]) + (f" and {len(other) - 3} more" if len(other) > 3 else "")
            raise OutputError(
                f"{option} {out}: directory is not empty ({shown}); expected a new or empty "
                "directory, or an earlier generalization matrix to continue"
            )
        return out
    from kitetow.runs import check_output_dir

    return check_output_dir(out, option)


def plan_matrix(
    runs: Sequence[str | Path],
    winds: Sequence[WindSpec],
    out: str | Path,
    *,
    policy: str = "learned",
    episodes: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    protocol: Protocol = "random",
) -> list[Cell]:
    """The cells of the matrix, wind by wind, after every check that needs no kernel: the runs
    are run directories with distinct names, the winds have distinct names and are valid
    wind sections for every run, the settings are valid, ``policy`` is one of
    :data:`~kitetow.analysis.evaluation.POLICY_NAMES` (``distilled``/``mixed``: every run has
    its table), and ``out`` and its cells belong to this matrix."""
    if not runs:
        raise ValueError("no run given; expected one or more run directories")
    if not winds:
        raise ValueError("no wind given; expected one or more --wind")
    if policy not in POLICY_NAMES:
        raise ValueError(f"--policy {policy!r}: valid: {', '.join(POLICY_NAMES)}")
    out = check_matrix_dir(out)
    run_dirs = [Path(r) for r in runs]
    names = [p.resolve().name for p in run_dirs]
    _unique(names, [str(p) for p in run_dirs], "runs", "folders of different names")
    _unique([w.name for w in winds], [w.spec for w in winds], "--wind", "rename a file")
    configs = [load_run_config(p) for p in run_dirs]
    if policy in ("distilled", "mixed"):
        for p in run_dirs:
            if load_run_distilled(p) is None:
                raise ValueError(
                    f"{p}: policy {policy!r} needs the run's distilled table; run kitetow "
                    f"evaluate {p} -p distilled first"
                )
    cells = []
    for w in winds:
        for p, name, cfg in zip(run_dirs, names, configs, strict=True):
            settings = EvalSettings.from_config(cfg, episodes, duration, seed, protocol)
            folder = out / CELLS_DIR / name / w.name
            cells.append(Cell(p, name, cfg, w, w.config_for(cfg), folder, settings))
            check_eval_dir(p, folder, w, option="--out")
    return cells


def _row(cell: Cell, policy: str) -> dict[str, Any]:
    return {
        "train_run": cell.run_name,
        "train_wind": describe_wind(cell.run_config.wind),
        "test_wind": cell.wind.name,
        "test_wind_description": describe_wind(cell.config.wind),
        "same_wind": wind_json(cell.config) == wind_json(cell.run_config),
        "policy": policy,
        "episodes": cell.settings.episodes,
        "duration_s": cell.settings.duration,
        "seed": cell.settings.seed,
        **dict.fromkeys(_NUMBERS),
        "error": "",
    }


def generalization_matrix(
    runs: Sequence[str | Path],
    winds: Sequence[WindSpec],
    out: str | Path,
    *,
    policy: str = "learned",
    episodes: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    protocol: Protocol = "random",
    progress: bool = False,
    log: Callable[[str], None] | None = None,
) -> MatrixResult:
    """Fly the policy ``policy`` of every run in every wind; write the table and the heat map.

    Parameters
    ----------
    runs
        Run directories (SARSA or deep-RL), named by their folders.
    winds
        The test winds (:meth:`WindSpec.parse`); include a run's own ``config.toml`` to have
        its training wind as a column.
    out
        Output folder (new, empty, or an earlier matrix, which is continued).
    policy
        Which policy of each run (default its learned one).
    episodes, duration, seed, protocol
        The test episodes [-], their length [s], their seed and protocol; defaults from each
        run's configuration (``evaluate.episodes``, ``evaluate.duration``, seed + 1), as
        ``kitetow evaluate``. The same in every wind, so a row of the heat map compares
        winds on the same episodes; give ``seed`` to use the same episodes for every run.
    progress
        Show rich progress bars (cells, and the episodes of the current cell).
    log
        Called with one line per cell.

    Ctrl-C (``KeyboardInterrupt``) stops after the episodes being flown; the cells already
    evaluated are kept, and the same call continues with the others.
    """
    say = log if log is not None else (lambda _m: None)
    out = Path(out)
    cells = plan_matrix(
        runs, winds, out, policy=policy, episodes=episodes, duration=duration, seed=seed,
        protocol=protocol,
    )  # fmt: skip
    from kitetow.wind import make_wind

    rows: list[dict[str, Any]] = []
    built: dict[str, Any] = {}  # wind section (JSON) -> source or the error, for one wind
    bars = Bars(progress, "[bold]{task.description}", BAR, COUNT, "{task.fields[unit]}", ELAPSED)
    with bars:
        total = bars.add_task("cells", len(cells), unit="cells")
        current = bars.add_task("", None, unit="episodes", visible=False)
        for k, cell in enumerate(cells):
            if k and cell.wind is not cells[k - 1].wind:
                built.clear()  # one wind's sources in memory at a time
            row = _row(cell, policy)
            rows.append(row)
            key = wind_json(cell.config)
            if key not in built:
                try:
                    built[key] = make_wind(cell.config.wind)
                except _WIND_ERRORS as err:
                    built[key] = err
            source = built[key]
            label = f"{cell.run_name} in {cell.wind.name}"
            if isinstance(source, BaseException):
                reason = str(source) or type(source).__name__
                row["error"] = f"wind {cell.wind.name!r} ({cell.wind.spec}): {reason}"
                say(f"{label}: no result: {row['error']}")
                bars.update(total, completed=k + 1)
                continue
            bars.update(current, description=label, completed=0, total=None, visible=True)

            def step(done: int, n: int) -> None:
                bars.update(current, completed=done, total=n)

            ds = evaluate_run(
                cell.run, [policy], cell.settings, wind=source, test_wind=cell.wind,
                eval_dir=cell.folder, progress_factory=lambda _name: step,
            )[policy]  # fmt: skip
            s = summary(ds)
            row.update({n: s[n] for n in _NUMBERS})
            say(
                f"{label}: median {s['distance_median_m']:.0f} m, crashes "
                f"{s['crashes']}/{s['episodes']}, mean height {s['mean_height_m']:.1f} m"
            )
            bars.update(total, completed=k + 1)
    run_order = list(dict.fromkeys(c.run_name for c in cells))
    wind_order = [w.name for w in winds]
    rows.sort(key=lambda r: (run_order.index(r["train_run"]), wind_order.index(r["test_wind"])))
    files = write_matrix(out, rows)
    return MatrixResult(rows, files)


def _fmt(v: Any, column: str) -> str:
    if v is None or v == "":
        return "-" if column != "error" else ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        return f"{v:.1f}" if column == "mean_height_m" else f"{v:.0f}"
    return str(v)


def matrix_arrays(
    rows: Sequence[dict[str, Any]],
) -> tuple[list[str], list[str], dict[str, np.ndarray]]:
    """Runs, winds (in order of first appearance) and the (runs, winds) arrays ``median``
    [m], ``crashes`` [-] and ``episodes`` [-] of the table (NaN / 0 without a result)."""
    runs = list(dict.fromkeys(r["train_run"] for r in rows))
    winds = list(dict.fromkeys(r["test_wind"] for r in rows))
    median = np.full((len(runs), len(winds)), np.nan)
    crashes = np.zeros((len(runs), len(winds)), dtype=np.int64)
    episodes = np.zeros((len(runs), len(winds)), dtype=np.int64)
    for r in rows:
        i, j = runs.index(r["train_run"]), winds.index(r["test_wind"])
        episodes[i, j] = int(r["episodes"])
        if r["distance_median_m"] is not None:
            median[i, j] = float(r["distance_median_m"])
            crashes[i, j] = int(r["crashes"])
    return runs, winds, {"median": median, "crashes": crashes, "episodes": episodes}


def write_matrix(out: str | Path, rows: Sequence[dict[str, Any]]) -> dict[str, Path]:
    """Write ``generalization.csv``, ``.md`` and the heat map ``.png``/``.pdf`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"csv": write_csv(out / f"{MATRIX_STEM}.csv", MATRIX_COLUMNS, rows)}
    runs, winds, arr = matrix_arrays(rows)
    train_wind = {r["train_run"]: r["train_wind"] for r in rows}
    durations = {float(r["duration_s"]) for r in rows}
    fig = generalization_figure(
        arr["median"], arr["crashes"], arr["episodes"],
        [f"{name}\n({train_wind[name]})" for name in runs], winds,
        duration=durations.pop() if len(durations) == 1 else None,
        title=f"{rows[0]['policy']} policy of each run in each wind" if rows else None,
    )  # fmt: skip
    png, pdf = save_figure(fig, str(out / MATRIX_STEM))
    files["figure"], files["pdf"] = Path(png), Path(pdf)
    shown = [c for c in MATRIX_COLUMNS if c != "test_wind_description"]
    n_fail = sum(1 for r in rows if r["error"])
    blocks = [
        h1("Generalization matrix"),
        para(
            f"{len(runs)} trained runs x {len(winds)} test winds, one row per pair: the median "
            "and quartiles of the distance along x [m] on the test episodes, the crashes among "
            "them, and the mean kite height [m]. The test episodes (seed, length, protocol) are "
            "the same in every wind."
            + (f" {n_fail} cells have no result (see `error`)." if n_fail else "")
        ),
        table(shown, [[_fmt(r[c], c) for c in shown] for r in rows]),
        figure(f"{MATRIX_STEM}.png", "median distance in colour, crashes / test episodes"),
    ]
    md = out / f"{MATRIX_STEM}.md"
    md.write_text(to_markdown(blocks), encoding="utf-8")
    files["markdown"] = md
    return files


__all__ = [
    "CELLS_DIR",
    "MATRIX_COLUMNS",
    "MATRIX_OUTPUTS",
    "Cell",
    "MatrixResult",
    "check_matrix_dir",
    "generalization_matrix",
    "matrix_arrays",
    "plan_matrix",
    "write_matrix",
]
