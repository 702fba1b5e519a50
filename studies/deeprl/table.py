"""The comparison table and learning-curve figure of a ``compare.toml`` sweep directory.

    python studies/deeprl/table.py out/deeprl [out/deeprl-longer ...] [--figure curves.png]

One row per (learner, wind): over the seeds, the median (and the range of the seeds' medians)
of the test distance in 600 s, the crashes of all test episodes, the plateau of training (the
mean distance of the last 10 % of the training episodes), the decisions and the wall time at
which the moving average of the training distance first reaches 95 % of that plateau, and the
wall time per 10^6 decisions (training only, the evaluation excluded).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from kitetow.analysis.sweep import learning_speed
from kitetow.runs import load_metrics

WINDS = {"linear": "linear shear", "gridded": "Couette flow"}
#: Training plateaus of SARSA at the paper's 6e8 decisions (docs/results.md, sections 4 and
#: 5.1: the linear-shear run of 45f7015, the mean of the two Couette seeds) [m per 350 s].
PAPER_BUDGET_SARSA = {"linear": 3500.0, "gridded": 4360.0}


def _json(path: Path) -> dict[str, Any]:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return data


def trial_numbers(run: Path, window: int) -> dict[str, Any] | None:
    """Training and test numbers of one finished (and evaluated) trial, or None."""
    status = _json(run / "status.json")
    if status.get("status") != "complete":
        return None
    m = load_metrics(run)
    d = m["distance"].astype(float)
    n = d.size
    dec = m["decisions"].astype(float)
    wall = float(status.get("wall_time_s", np.nan))
    if "wall_time" in m and np.isfinite(m["wall_time"]).all():
        t = m["wall_time"].astype(float)
    else:  # tabular runs: wall time in proportion to the decisions
        t = dec / max(float(status["decisions"]), 1.0) * wall
    speed = learning_speed(d, dec, window)
    plateau = float(speed["plateau_m"] or np.nan)
    i95 = int(speed["episodes_to_95"] or n) - 1
    ev = _json(run / "eval" / "summary.json").get("learned", {})
    return {
        "episodes": n,
        "decisions": int(status["decisions"]),
        "wall_s": wall,
        "plateau_m": plateau,
        "dec95": float(dec[i95]),
        "wall95_s": float(t[i95]),
        "wall_per_1e6_s": wall / float(status["decisions"]) * 1e6,
        "median_m": ev.get("distance_median_m"),
        "crashes": ev.get("crashes"),
        "episodes_test": ev.get("episodes"),
    }


def collect(sweep: Path, window: int) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """``(learner, wind) -> [numbers per seed]`` of the trials in ``sweep/trials``."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = {}
    pat = re.compile(r"^(?P<learner>.+)_wind=(?P<wind>[a-z]+)_seed=(?P<seed>\d+)$")
    for run in sorted((sweep / "trials").iterdir()):
        mt = pat.match(run.name)
        if not mt:
            continue
        nums = trial_numbers(run, window)
        if nums is None:
            continue
        nums["seed"] = int(mt["seed"])
        nums["run"] = run
        out.setdefault((mt["learner"], mt["wind"]), []).append(nums)
    return out


def _fmt_s(s: float) -> str:
    return f"{s / 60:.1f} min" if s >= 60 else f"{s:.0f} s"


def table(rows: dict[tuple[str, str], list[dict[str, Any]]]) -> str:
    lines = [
        (
            "| learner | wind | seeds | test median, 600 s (seeds' range) | test crashes | "
            "training plateau per 350 s | 95 % of it at (median over seeds) | "
            "wall time per 10⁶ decisions |"
        ),
        "|---|---|---|---|---|---|---|---|",
    ]
    for (learner, wind), runs in sorted(rows.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        meds = [r["median_m"] for r in runs if r["median_m"] is not None]
        crashes = sum(int(r["crashes"] or 0) for r in runs)
        n_test = sum(int(r["episodes_test"] or 0) for r in runs)
        med = f"{np.median(meds):.0f} m ({min(meds):.0f}–{max(meds):.0f})" if meds else "–"
        plat = np.median([r["plateau_m"] for r in runs])
        d95 = np.median([r["dec95"] for r in runs])
        w95 = np.median([r["wall95_s"] for r in runs])
        per = np.median([r["wall_per_1e6_s"] for r in runs])
        lines.append(
            f"| {learner} | {WINDS.get(wind, wind)} | {len(runs)} | {med} | "
            f"{crashes}/{n_test} | {plat:.0f} m | {d95:.2g} decisions, {_fmt_s(w95)} | "
            f"{_fmt_s(per)} |"
        )
    return "\n".join(lines)


def figure(rows: dict[tuple[str, str], list[dict[str, Any]]], path: Path, window: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    winds = sorted({w for _, w in rows})
    learners = sorted({lr for lr, _ in rows})
    fig, axes = plt.subplots(1, len(winds), figsize=(6.2 * len(winds), 4.4), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    grid = np.logspace(4, 7, 150)
    for ax, wind in zip(axes[0], winds, strict=True):
        for k, learner in enumerate(learners):
            curves = []
            for r in rows.get((learner, wind), []):
                m = load_metrics(r["run"])
                d = m["distance"].astype(float)
                w = min(window, d.size)
                ma = np.convolve(d, np.ones(w) / w, mode="valid")
                x = m["decisions"].astype(float)[w - 1 :]
                curves.append(np.interp(grid, x, ma, left=np.nan, right=np.nan))
            if not curves:
                continue
            c = np.array(curves)
            ok = np.isfinite(c).all(axis=0)
            col = colors[k % len(colors)]
            ax.plot(grid[ok], np.median(c[:, ok], axis=0), color=col, label=learner)
            ax.fill_between(grid[ok], c[:, ok].min(0), c[:, ok].max(0), color=col, alpha=0.2)
        if wind in PAPER_BUDGET_SARSA:
            ax.axhline(PAPER_BUDGET_SARSA[wind], color="k", ls="--", lw=1,
                       label="SARSA at 6e8 decisions (plateau)")  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("training decisions")
        ax.set_ylabel(f"distance per 350 s episode [m], mean of {window}")
        ax.set_title(WINDS.get(wind, wind))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        "Deep RL and SARSA: median and range over the seeds (3; the controls dqn-paper-obs, ppo-5e6: 2)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", type=Path, nargs="+", help="sweep directories")
    ap.add_argument("--figure", type=Path, default=None)
    ap.add_argument("--window", type=int, default=50, help="moving average [episodes]")
    args = ap.parse_args(argv)
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for sweep in args.sweeps:
        rows.update(collect(sweep, args.window))
    if not rows:
        print(f"{args.sweeps}: no finished trials", file=sys.stderr)
        return 1
    print(table(rows))
    if args.figure is not None:
        figure(rows, args.figure, args.window)
    return 0


if __name__ == "__main__":
    sys.exit(main())
