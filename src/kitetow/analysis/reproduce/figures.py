"""The figures of a reproduction: which test episode is shown, which window of it, and which
figure of :mod:`kitetow.analysis.figures` gets which data (:func:`make_figures`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from kitetow.analysis.reproduce.scale import POLICY_ORDER
from kitetow.config import Config
from kitetow.constants import DEG

#: Length of the animated flight [s] (from the start of the flight figure's window).
ANIMATION_S = 20.0


def _best_episode(ds: xr.Dataset) -> int:
    """The median-distance episode among those that lasted longest (a typical flight)."""
    dur = ds["duration"].values
    d = ds["distance"].values
    cand = np.flatnonzero(dur >= dur.max() - 1e-6)
    order = cand[np.argsort(d[cand])]
    return int(order[len(order) // 2])


def make_figures(
    run_dir: Path,
    fig_dir: Path,
    cfg: Config,
    evals: dict[str, xr.Dataset],
    results: dict[str, Any],
    wind: Any,
    *,
    animation: bool = True,
    flight_dt: float | None = None,
) -> dict[str, str]:
    """Render and save every figure; returns name -> PNG path (``animation`` -> the GIF).

    The flight figures and the animation show one test episode of the learned policy flown
    again by the evaluation kernel with its trajectory sampled every ``flight_dt`` seconds
    (:func:`kitetow.rl.evaluate.flight_episode`): the same flight as in the evaluation.
    The numbers behind the figures (the episode shown, the sampling intervals, the animation
    and the wind profile) are added to ``results``."""
    from kitetow.analysis import figures as F
    from kitetow.analysis.evaluation import TRANSIENT_S, learned_q, load_run_distilled
    from kitetow.analysis.policy import Records, greedy_moves, lagged_visits
    from kitetow.analysis.report import PAPER
    from kitetow.analysis.wind import wind_profile_data
    from kitetow.runs import load_metrics

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}

    def save(name: str, fig: Any) -> None:
        paths[name] = F.save_figure(fig, str(fig_dir / name))[0]

    metrics = load_metrics(run_dir)
    save("learning_curve", F.learning_curve_figure(
        metrics["distance"], cfg.train.moving_average_episodes,
        episode_duration=cfg.episode.duration,
        paper_plateau=PAPER["train_plateau_m"] * cfg.episode.duration / PAPER["train_episode_s"],
    ))  # fmt: skip
    learned = evals["learned"]
    ep = _best_episode(learned.isel(episode=slice(0, 10)))
    results["figure_episode"] = ep
    dur = float(learned["duration"].values[ep])
    win = (min(TRANSIENT_S * 2, dur / 3), min(TRANSIENT_S * 2, dur / 3) + 30.0)
    # the figure episode again, sampled inside the decisions (the stored samples are decimated)
    from kitetow.rl.evaluate import FLIGHT_SAMPLE_INTERVAL, Policy, flight_episode

    fine = flight_episode(
        cfg, Policy.learned(learned_q(run_dir)), ep,
        duration=float(learned.attrs["duration_s"]), seed=int(learned.attrs["seed"]),
        protocol=str(learned.attrs["protocol"]), wind=wind,  # type: ignore[arg-type]
        sample_interval=FLIGHT_SAMPLE_INTERVAL if flight_dt is None else flight_dt,
    )  # fmt: skip
    dt_fine = float(fine.attrs["sample_interval_s"])
    results["flight_sample_interval_s"] = dt_fine
    results["eval_sample_interval_s"] = float(
        learned.attrs.get("sample_every_decisions", 2) * cfg.control.decision_interval
    )
    head = f"learned policy, test episode {ep}"
    save("flight", F.flight_figure(
        fine.isel(episode=0), window=(win[0], min(win[0] + 12.0, dur)), title=head,
    ))  # fmt: skip
    save("timeseries", F.timeseries_figure(
        fine, 0, transient=(0.0, min(40.0, dur)), periodic=(win[0], min(win[0] + 30.0, dur)),
        title=f"{head} (sampled every {dt_fine:g} s)",
    ))  # fmt: skip
    if animation:
        from kitetow.analysis.animation import flight_animation

        info = flight_animation(
            fine.isel(episode=0), fig_dir / "flight.gif",
            window=(win[0], min(win[0] + ANIMATION_S, dur)), title=head,
        )  # fmt: skip
        paths["animation"] = info["path"]
        results["animation"] = {k: v for k, v in info.items() if k != "path"}
    rec = Records.from_dataset(learned)
    counts = lagged_visits(rec, t_min=TRANSIENT_S, lag=1)
    if counts.sum() == 0:
        counts = lagged_visits(rec, t_min=0.0, lag=1)
    table = load_run_distilled(run_dir)
    r1 = results.get("analysis", {}).get("correlation", {}).get("1")
    save("visit_map", F.visit_map_figure(
        counts, rec.beta_centres / DEG, rec.psi_grid / DEG, r1,
        target_deg=None if table is None else table.psi_target_deg,
    ))  # fmt: skip
    if table is not None:
        q = learned_q(run_dir)
        occ = results.get("analysis", {}).get("occupancy", {}).get("alpha", [])
        ia = int(np.argmax(occ)) if len(occ) else rec.alpha_grid.size - 1
        mv = greedy_moves(q, rec.alpha_grid.size, rec.psi_grid.size, rec.beta_centres.size, ia)
        save("distilled_rule", F.distilled_rule_figure(
            table.psi_target_deg, rec.beta_centres / DEG, rec.psi_grid / DEG,
            learned_moves=mv["A_psi"], counts=counts,
            title=f"bank-angle moves (learned: greedy at α = {rec.alpha_grid[ia] / DEG:g}°)",
        ))  # fmt: skip
    save("distances", F.distance_boxplot_figure(
        {n: evals[n]["distance"].values for n in POLICY_ORDER if n in evals},
        duration=float(learned.attrs["duration_s"]),
        paper_range=PAPER["learned_range_m"] if abs(float(learned.attrs["duration_s"]) - 600.0) < 1e-6 else None,
    ))  # fmt: skip
    occ_all = results.get("analysis", {}).get("occupancy", {})
    if occ_all:
        save("occupancy", F.occupancy_figure(occ_all, paper={
            "alpha": PAPER["alpha_occupancy"], "psi": PAPER["psi_occupancy"],
            "beta": PAPER["beta_occupancy"],
        }, title="occupancy under the learned policy (all test decisions)"))  # fmt: skip
    wd = wind_profile_data(wind, z_max=cfg.tether.length + 10.0)
    results["wind_profile"] = {"z_m": wd["z"].tolist(), "mean_u_m_s": wd["mean"].tolist(),
                               "stats": wd.get("stats")}  # fmt: skip
    save("wind", F.wind_figure(
        wd["z"], wd["mean"], wd["rms"], slice_x=wd.get("slice_x"), slice_z=wd.get("slice_z"),
        slice_u=wd.get("slice_u"), label=wd["label"], kite_range=(0.0, cfg.tether.length),
    ))  # fmt: skip
    return paths
