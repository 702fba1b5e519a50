"""The faster-learning table of a ``fast.toml`` sweep directory (docs/results.md).

    python studies/fast/table.py out/fast [out/fast-preset ...]

One row per (listed trial, wind), over the seeds: the median (and the range) of the seeds'
test medians over 600 s, the test crashes of all seeds, the seeds whose greedy policy never
crashed, the training plateau (mean distance of the last 10 % of the episodes), the episodes
and decisions at which the 200-episode moving average first reached 95 % of it, and the
episodes at which it first reached 95 % of the plateau of SARSA at the paper's 6e8 decisions
(linear shear 3.5 km, Couette flow 4.36 km per 350 s; docs/results.md 4 and 5.1).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

import numpy as np

from kitetow.analysis.sweep import first_episode_at, sweep_table
from kitetow.runs import load_metrics, load_run_config
from kitetow.sweep import TRIALS_DIR

WINDS = {"constant": "constant 12 m/s", "linear": "linear shear", "gridded": "Couette flow"}
PAPER_BUDGET_PLATEAU = {"linear": 3500.0, "gridded": 4360.0}
_SUFFIX = re.compile(r"(_wind=(?P<wind>[a-z]+))?_seed=\d+$")


def episodes_to(run: Path, target: float) -> int | None:
    """First episode (from 1) at which the training moving average reaches ``target`` [m]."""
    w = load_run_config(run).train.moving_average_episodes
    return first_episode_at(load_metrics(run)["distance"], w, target)


def collect(
    sweep: Path, out: dict[tuple[str, str], list[dict[str, Any]]]
) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Add the finished, evaluated trials of ``sweep`` to ``out`` by (listed trial, wind)."""
    _, rows = sweep_table(sweep)
    for r in rows:
        mt = _SUFFIX.search(r["trial"])
        if r["status"] != "complete" or r.get("eval_crashes") is None or not mt:
            continue
        listed = r.get("listed") or r["trial"][: mt.start()]
        wind = mt["wind"] or load_run_config(sweep / TRIALS_DIR / r["trial"]).wind.kind
        if wind in PAPER_BUDGET_PLATEAU:
            r["episodes_to_paper"] = episodes_to(
                sweep / TRIALS_DIR / r["trial"], 0.95 * PAPER_BUDGET_PLATEAU[wind]
            )
        out.setdefault((listed, wind), []).append(r)
    return out


def _med(rows: list[dict[str, Any]], key: str) -> str:
    vals = [r[key] for r in rows if r.get(key) is not None]
    if len(vals) < len(rows):  # a seed never got there: the median is over those that did
        return f"{np.median(vals):.2g} ({len(vals)}/{len(rows)})" if vals else "never"
    return f"{np.median(vals):.2g}"


def table(groups: dict[tuple[str, str], list[dict[str, Any]]], order: list[str]) -> str:
    lines = [
        (
            "| trial | wind | seeds | test median, 600 s (range) | test crashes | crash-free "
            "seeds | plateau per 350 s | 95 % of it at: episodes / decisions | 95 % of the "
            "6e8 plateau at: episodes |"
        ),
        "|---|---|---|---|---|---|---|---|---|",
    ]
    winds = [w for w in WINDS if any(k[1] == w for k in groups)]
    for wind in winds:
        for name in order:
            rows = groups.get((name, wind))
            if not rows:
                continue
            meds = [float(r["eval_distance_median_m"]) for r in rows]
            crashes = [int(r["eval_crashes"]) for r in rows]
            n_test = sum(int(r["eval_episodes"]) for r in rows)
            plat = np.median([float(r["plateau_m"]) for r in rows])
            paper = _med(rows, "episodes_to_paper") if wind in PAPER_BUDGET_PLATEAU else "–"
            lines.append(
                f"| {name} | {WINDS[wind]} | {len(rows)} | {np.median(meds):.0f} m "
                f"({min(meds):.0f}–{max(meds):.0f}) | {sum(crashes)}/{n_test} | "
                f"{sum(c == 0 for c in crashes)}/{len(rows)} | {plat:.0f} m | "
                f"{_med(rows, 'episodes_to_95')} / {_med(rows, 'decisions_to_95')} | {paper} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweeps", type=Path, nargs="+", help="sweep directories")
    args = ap.parse_args()
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for sweep in args.sweeps:
        collect(sweep, groups)
    order: list[str] = []
    for name, _ in groups:
        if name not in order:
            order.append(name)
    print(table(groups, order))


if __name__ == "__main__":
    main()
