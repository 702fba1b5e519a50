"""The numbers of a reproduction: what :func:`run_numbers` collects from a trained and evaluated
run, as typed records, and how they are written to ``results.json`` (:func:`write_json`).

``results.json`` holds the record of :func:`run_numbers` (:class:`RunNumbers`) and what the
later steps add to it:

* by the figures (:func:`kitetow.analysis.reproduce.figures.make_figures`): ``figures`` (name
  -> PNG path, ``animation`` -> the GIF), ``figure_episode`` (the test episode shown),
  ``flight_sample_interval_s`` and ``eval_sample_interval_s`` [s], ``animation`` (frames,
  window, speed) and ``wind_profile`` (``z_m`` [m], ``mean_u_m_s`` [m/s], ``stats``);
* by :func:`kitetow.analysis.reproduce.reproduce`: ``scale``, ``wind``, ``scale_settings``
  (the :class:`~kitetow.analysis.reproduce.scale.Scale`), ``selection`` (the snapshot
  selection, or None), ``timings_s`` (step -> wall time [s]) and ``wall_time_s`` [s].

Every key is a string and every non-finite float is written as ``null``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import xarray as xr

from kitetow._run_files import SUMMARY_FILE
from kitetow.config import Config


class TrainingNumbers(TypedDict):
    """The training run (metrics and ``summary.json``)."""

    episodes: int  #: training episodes [-]
    decisions: int  #: decisions trained [-]
    budget: int  #: the configured budget [decisions]
    n_envs: int  #: environments sharing the Q table [-]
    episode_duration_s: float  #: training episode length [s]
    lr_n0: float  #: learning-rate visit scale n0 [-]
    eps_c: float  #: epsilon schedule scale [decisions]
    eps_burn: float  #: epsilon burn-in t_b [decisions]
    window: int  #: moving-average window of the plateau [episodes]
    final_mean_distance_m: float  #: mean distance of the last ``window`` episodes [m]
    final_crash_fraction: float  #: crash fraction of the last ``window`` episodes [-]
    wall_time_s: float | None  #: training wall time [s] (None: no summary.json)
    decisions_per_s: float | None  #: training speed [decisions/s]


class SettingsNumbers(TypedDict):
    """The test episodes every policy flew."""

    eval_episodes: int  #: test episodes per policy [-]
    eval_duration_s: float  #: test episode length [s]
    eval_seed: int  #: seed of the test episodes
    protocol: str  #: ``"random"`` or ``"paper"`` flow-time offsets
    switch_time_s: float  #: time the mixed policy switches from learned to distilled [s]
    transient_s: float  #: start of the periodic regime for the analysis [s]


class FlightNumbers(TypedDict):
    """The learned policy's flights in the periodic regime (all test episodes)."""

    height_periodic_mean_m: float  #: mean kite height [m]
    height_periodic_p05_m: float  #: 5th percentile of the kite height [m]
    height_periodic_p95_m: float  #: 95th percentile of the kite height [m]
    y_drift_median_m: float  #: median of abs(y_final - y0) [m]


class RunNumbers(TypedDict):
    """What :func:`run_numbers` collects."""

    run_dir: str
    seed: int  #: the run's seed
    settings: SettingsNumbers
    training: TrainingNumbers
    #: policy -> :func:`kitetow.rl.evaluate.summary` of its test episodes
    evaluation: dict[str, dict[str, Any]]
    #: :func:`kitetow.analysis.policy.policy_analysis` of the learned policy
    analysis: dict[str, Any]
    #: policy -> its ``correlation`` and ``fraction_max_alpha`` (the other policies)
    analysis_other_policies: dict[str, Any]
    flight: FlightNumbers
    #: the distilled table (``table``: its dict, ``instructions``: its text lines), or None
    distilled: dict[str, Any] | None


def run_numbers(
    run_dir: Path, cfg: Config, evals: dict[str, xr.Dataset], settings: Any
) -> RunNumbers:
    """The numbers of a run: its training, the test episodes of every policy in ``evals``
    (flown with ``settings``, an :class:`~kitetow.analysis.evaluation.EvalSettings`), the
    policy analysis, the learned policy's flights and the distilled table."""
    from kitetow.analysis.evaluation import TRANSIENT_S, load_run_distilled
    from kitetow.analysis.policy import policy_analysis
    from kitetow.rl.evaluate import summary
    from kitetow.runs import load_metrics

    metrics = load_metrics(run_dir)
    window = cfg.train.moving_average_episodes
    d = metrics["distance"]
    st_path = run_dir / SUMMARY_FILE
    train_summary = json.loads(st_path.read_text()) if st_path.exists() else {}
    tail = slice(-window, None)
    training: TrainingNumbers = {
        "episodes": int(d.size),
        "decisions": int(metrics["length"].sum()) if d.size else 0,
        "budget": cfg.train.budget_decisions,
        "n_envs": cfg.train.n_envs,
        "episode_duration_s": cfg.episode.duration,
        "lr_n0": cfg.sarsa.lr_n0,
        "eps_c": cfg.sarsa.eps_c(cfg.train.budget_decisions),
        "eps_burn": cfg.sarsa.eps_burn(cfg.train.budget_decisions),
        "window": window,
        "final_mean_distance_m": float(np.mean(d[tail])) if d.size else math.nan,
        "final_crash_fraction": float(np.mean(metrics["crashed"][tail])) if d.size else math.nan,
        "wall_time_s": train_summary.get("wall_time_s"),
        "decisions_per_s": train_summary.get("decisions_per_s"),
    }
    learned = evals["learned"]
    table = load_run_distilled(run_dir)
    analysis = policy_analysis(learned, t_min=TRANSIENT_S)
    others = {
        name: {
            "correlation": policy_analysis(ds, t_min=TRANSIENT_S)["correlation"],
            "fraction_max_alpha": policy_analysis(ds, t_min=TRANSIENT_S)["fraction_max_alpha"],
        }
        for name, ds in evals.items()
        if name != "learned"
    }
    return {
        "run_dir": str(run_dir),
        "seed": cfg.seed,
        "settings": {
            "eval_episodes": settings.episodes,
            "eval_duration_s": settings.duration,
            "eval_seed": settings.seed,
            "protocol": settings.protocol,
            "switch_time_s": settings.switch_time,
            "transient_s": TRANSIENT_S,
        },
        "training": training,
        "evaluation": {name: summary(ds) for name, ds in evals.items()},
        "analysis": _str_keys(analysis),
        "analysis_other_policies": _str_keys(others),
        "flight": _flight_numbers(learned, TRANSIENT_S),
        "distilled": None
        if table is None
        else {
            "table": table.to_dict(),
            "instructions": table.instructions(),
        },
    }


def _flight_numbers(ds: xr.Dataset, t_min: float) -> FlightNumbers:
    t = ds["time"].values
    z = ds["kite_z"].values
    sel = np.isfinite(t) & (t >= t_min)
    drift = np.abs(ds["y_final"].values - ds["y0"].values)
    return {
        "height_periodic_mean_m": float(np.nanmean(np.where(sel, z, np.nan))) if sel.any() else math.nan,
        "height_periodic_p05_m": float(np.nanpercentile(z[sel], 5)) if sel.any() else math.nan,
        "height_periodic_p95_m": float(np.nanpercentile(z[sel], 95)) if sel.any() else math.nan,
        "y_drift_median_m": float(np.median(drift)),
    }  # fmt: skip


def _str_keys(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _str_keys(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_str_keys(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.floating | np.integer):
        return _str_keys(obj.item())
    return obj


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` to ``path`` as JSON (string keys, ``null`` for non-finite floats, sorted
    keys), atomically (a temporary file replaced)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(_str_keys(data), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)
