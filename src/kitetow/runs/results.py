"""What a finished run gives besides its files: the greedy evaluation of its Q table
(``greedy.json``) and the PNG of its learning curve.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from kitetow import _plotting
from kitetow._io import write_json
from kitetow._run_files import (
    GREEDY_FILE,
)
from kitetow.runs.directory import load_metrics, load_q_table, load_run_config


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
    write_json(run_dir / GREEDY_FILE, out)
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
