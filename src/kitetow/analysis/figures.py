"""Figures of the reproduction (paper Figs. 2-4 and the wind). One function per figure: it takes
data (arrays, datasets, tables) and returns a :class:`matplotlib.figure.Figure`; nothing is shown
(no pyplot state), so every function renders headless. Angles are plotted in degrees.

* :func:`learning_curve_figure`: per-episode distance (dots) and its moving average (Fig. 2a;
  drawn by :mod:`kitetow._plotting`, which the run directories share);
* :func:`grouped_learning_curves_figure`: the learning curves of a sweep grouped by one axis,
  median and min-max band over the runs of each group;
* :func:`flight_figure`: 3-D path of kite and vehicle in a time window (the helix), top view
  and kite height of one evaluation episode (Fig. 2b);
* :func:`timeseries_figure`: alpha, psi, beta under a policy, transient and periodic regime
  (Fig. 3);

  both take the finest trajectory they are given: an evaluation episode (samples every 0.5 s,
  decisions every 0.25 s) or the finely sampled re-flight of
  :func:`kitetow.rl.evaluate.flight_episode` (0.025 s), which resolves the helix and beta
  inside the decisions; the animation of a flight is :mod:`kitetow.analysis.animation`;
* :func:`visit_map_figure`: visits in the (beta_{t-1}, psi_t) plane with the correlation
  (Fig. 4a);
* :func:`distilled_rule_figure`: the distilled rule as arrows over the (psi, beta) grid, next to
  the learned policy's greedy moves (Fig. 4b);
* :func:`distance_boxplot_figure`: distances per policy, medians, means and quartiles (Fig. 4c);
* :func:`generalization_figure`: median distance and crashes of trained runs in other winds
  (a heat map, one row per run and one column per wind);
* :func:`occupancy_figure`: marginal visit frequencies of alpha, psi, beta (spec 4.2);
* :func:`wind_figure`: mean and rms profiles of the flow and a vertical slice of u.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np
import xarray as xr
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from kitetow._plotting import learning_curve_figure, moving_average
from kitetow.constants import DEG

_POLICY_COLOURS = {
    "learned": "C0",
    "distilled": "C1",
    "mixed": "C2",
    "random": "0.5",
    "fixed": "C3",
}


def grouped_learning_curves_figure(
    groups: Mapping[str, Sequence[tuple[ArrayLike, ArrayLike]]],
    window: int = 500,
    *,
    n_points: int = 300,
    episode_duration: float | None = None,
    title: str | None = None,
) -> Figure:
    """Learning curves of several groups of runs (a sweep), each with a min-max band.

    Each run's curve is the ``window``-episode moving average of its distance, against the
    decisions trained so far; the runs of a group are interpolated onto a common grid up to
    the shortest of them, drawn as their median and the band between their minimum and
    maximum (over seeds or the other axes of the sweep).

    Parameters
    ----------
    groups
        Label -> runs, each ``(decisions, distance)``: the decisions trained at the end of each
        episode [-] and its distance along x [m].
    window
        Moving-average window [episodes].
    n_points
        Points of the common grid [-].
    episode_duration
        Training episode length [s], for the label.
    """
    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for i, (label, runs) in enumerate(groups.items()):
        curves = [
            (np.asarray(x, dtype=np.float64), moving_average(d, window))
            for x, d in runs
            if np.asarray(d).size
        ]
        if not curves:
            continue
        lo = max(float(x[0]) for x, _ in curves)
        hi = min(float(x[-1]) for x, _ in curves)
        grid = np.linspace(lo, hi, n_points) if hi > lo else np.array([lo])
        ys = np.array([np.interp(grid, x, y) for x, y in curves])
        colour = f"C{i % 10}"
        ax.plot(grid, np.median(ys, axis=0), color=colour, lw=1.8, label=f"{label} (n={len(ys)})")
        if len(ys) > 1:
            ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), color=colour, alpha=0.2, lw=0)
    lab = "distance per episode [m]"
    if episode_duration is not None:
        lab = f"distance per {episode_duration:g} s episode [m]"
    ax.set(xlabel="training decisions", ylabel=f"{lab}\n({window}-episode mean)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "learning curves: median and min-max band")
    return fig


# ----------------------------------------------------------------------------- Fig. 2b
def _episode_arrays(ep: xr.Dataset) -> dict[str, NDArray[np.float64]]:
    t = np.asarray(ep["time"].values, dtype=np.float64)
    ok = np.isfinite(t)
    return {
        k: np.asarray(ep[k].values, dtype=np.float64)[ok]
        for k in ("time", "kite_x", "kite_y", "kite_z", "vehicle_x", "vehicle_y", "tension")
    }


def flight_figure(
    ep: xr.Dataset,
    window: tuple[float, float] | None = None,
    title: str | None = None,
) -> Figure:
    """The flight of one evaluation episode: 3-D kite and vehicle paths in a time window (the
    helix), the top view of the whole episode and the kite height.

    Parameters
    ----------
    ep
        One episode of an evaluation dataset (``ds.isel(episode=i)``), best the finely sampled
        one of :func:`kitetow.rl.evaluate.flight_episode` (no sample markers are drawn then).
    window
        Time window of the 3-D view [s]; default 12 s starting at 1/3 of the episode.
    """
    a = _episode_arrays(ep)
    t = a["time"]
    if t.size < 2:
        raise ValueError("flight_figure: the episode has fewer than 2 samples")
    if window is None:
        t0 = t[-1] / 3.0
        window = (t0, min(t0 + 12.0, t[-1]))
    sel = (t >= window[0]) & (t <= window[1])
    if sel.sum() < 2:
        sel = np.ones_like(t, dtype=bool)
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.4, 1), height_ratios=(1.5, 1))
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    kx, ky, kz = a["kite_x"][sel], a["kite_y"][sel], a["kite_z"][sel]
    vx, vy = a["vehicle_x"][sel], a["vehicle_y"][sel]
    fine = _sample_interval(ep) < 0.1
    ax3.plot(kx, ky, kz, lw=1.0, color="C0", marker=None if fine else ".", ms=2, label="kite")
    ax3.plot(vx, vy, np.zeros_like(vx), lw=2.0, color="C3", label="vehicle")
    for i in np.linspace(0, kx.size - 1, 6).astype(int):
        ax3.plot([vx[i], kx[i]], [vy[i], ky[i]], [0.0, kz[i]], color="0.6", lw=0.6)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax3.set_title(f"{window[0]:.0f}-{window[1]:.0f} s")
    ax3.legend(loc="upper left")
    top = fig.add_subplot(grid[1, 0])
    top.plot(a["kite_x"], a["kite_y"], lw=0.5, color="C0", label="kite")
    top.plot(a["vehicle_x"], a["vehicle_y"], lw=1.5, color="C3", label="vehicle")
    top.plot(kx, ky, lw=1.5, color="C1", label="3-D window")
    top.set(xlabel="x [m]", ylabel="y [m]", title="top view (whole episode)")
    top.legend(loc="best", fontsize=8)
    axz = fig.add_subplot(grid[0, 1])
    axz.plot(t, a["kite_z"], color="C0", lw=0.7)
    axz.axvspan(*window, color="C1", alpha=0.15)
    axz.set(xlabel="time [s]", ylabel="kite height [m]")
    axt = fig.add_subplot(grid[1, 1])
    axt.plot(t, a["tension"], color="C2", lw=0.4)
    axt.axvspan(*window, color="C1", alpha=0.15)
    axt.set(xlabel="time [s]", ylabel="tether tension [N]")
    fig.suptitle(title or "flight of one test episode")
    return fig


# ----------------------------------------------------------------------------- Fig. 3
def _sample_interval(ds: xr.Dataset) -> float:
    """Trajectory sampling interval of an evaluation dataset [s] (attribute, else estimated)."""
    if "sample_interval_s" in ds.attrs:
        return float(ds.attrs["sample_interval_s"])
    t = np.asarray(ds["time"].values, dtype=np.float64).ravel()
    dt = np.diff(t[np.isfinite(t)])
    dt = dt[dt > 0]
    return float(np.median(dt)) if dt.size else float("inf")


def timeseries_figure(
    ds: xr.Dataset,
    episode: int = 0,
    transient: tuple[float, float] = (0.0, 40.0),
    periodic: tuple[float, float] | None = None,
    title: str | None = None,
) -> Figure:
    """Attack angle, bank angle and beta of one episode, in the transient and in a window of
    the periodic regime (paper Fig. 3).

    With a trajectory sampled inside the decisions (:func:`kitetow.rl.evaluate.flight_episode`)
    alpha and psi are drawn from it (constant over each decision interval) and beta as the
    continuous relative-wind angle, with the values the policy observed at the decisions as
    dots; otherwise from the per-decision records (the observation at each decision).
    ``episode`` is a position along the ``episode`` dimension.
    """
    dt = float(ds.attrs.get("decision_interval_s", 0.25))
    e = ds.isel(episode=episode) if "episode" in ds.dims else ds
    ia = np.asarray(e["dec_i_alpha"].values, dtype=np.int64)
    ok = ia >= 0
    n = int(ok.sum())
    if n < 2:
        raise ValueError(f"timeseries_figure: episode {episode} has fewer than 2 decisions")
    t_dec = np.arange(n) * dt
    beta_dec = np.asarray(e["dec_beta"].values[:n], dtype=np.float64) / DEG
    fine = _sample_interval(ds) < dt - 1e-9
    if fine:
        ts = np.asarray(e["time"].values, dtype=np.float64)
        keep = np.isfinite(ts)
        t = ts[keep]
        alpha = np.asarray(e["alpha"].values, dtype=np.float64)[keep] / DEG
        psi = np.asarray(e["psi"].values, dtype=np.float64)[keep] / DEG
        beta = np.asarray(e["beta"].values, dtype=np.float64)[keep] / DEG
        where = "pre"  # sample j holds the controls of the interval that ends at t_j
    else:
        t = np.asarray(t_dec, dtype=np.float64)
        alpha = ds["alpha_grid"].values[ia[:n]] / DEG
        psi = ds["psi_grid"].values[np.asarray(e["dec_i_psi"].values[:n], dtype=np.int64)] / DEG
        beta = beta_dec
        where = "post"
    if periodic is None:
        t1 = min(max(200.0, t[-1] / 2.0), max(t[-1] - 30.0, 0.0))
        periodic = (t1, t1 + 30.0)
    fig = Figure(figsize=(12, 6.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex="col", sharey="row")
    series = ((alpha, "attack angle α [deg]"), (psi, "bank angle ψ [deg]"), (beta, "β [deg]"))
    for col, (lo, hi) in enumerate((transient, periodic)):
        sel = (t >= lo) & (t <= hi)
        for row, (y, lab) in enumerate(series):
            ax = axes[row, col]
            if row < 2:
                ax.step(t[sel], y[sel], where=where, color=f"C{row}")
            else:
                ax.plot(t[sel], y[sel], color="C2", lw=0.9, label="β" if fine else None)
                if fine:
                    sd = (t_dec >= lo) & (t_dec <= hi)
                    ax.plot(t_dec[sd], beta_dec[sd], ".", color="k", ms=2.5,
                            label="observed at the decisions")  # fmt: skip
            if col == 0:
                ax.set_ylabel(lab)
        axes[0, col].set_title(
            ("transient" if col == 0 else "periodic regime") + f" ({lo:.0f}-{hi:.0f} s)"
        )
        axes[2, col].set_xlabel("time [s]")
    if fine:
        axes[2, 1].legend(loc="upper right", fontsize=7)
    head = f"controls and relative-wind angle, episode {episode}"
    if fine:
        head += f" (sampled every {_sample_interval(ds):g} s)"
    fig.suptitle(title or head)
    return fig


# ----------------------------------------------------------------------------- Fig. 4
def visit_map_figure(
    counts: ArrayLike,
    beta_centres_deg: ArrayLike,
    psi_deg: ArrayLike,
    r: float | None = None,
    *,
    target_deg: ArrayLike | None = None,
    title: str | None = None,
) -> Figure:
    """Visits in the (beta_{t-1}, psi_t) plane (log colour), the conditional mean psi per beta
    bin and, if given, the distilled target (paper Fig. 4a)."""
    m = np.asarray(counts, dtype=np.float64)
    bc = np.asarray(beta_centres_deg, dtype=np.float64)
    pg = np.asarray(psi_deg, dtype=np.float64)
    if m.shape != (bc.size, pg.size):
        raise ValueError(f"counts shape {m.shape} != (n_beta, n_psi) = ({bc.size}, {pg.size})")
    fig = Figure(figsize=(6.5, 5), layout="constrained")
    ax = fig.add_subplot()
    db = bc[1] - bc[0] if bc.size > 1 else 20.0
    dp = pg[1] - pg[0] if pg.size > 1 else 3.0
    be = np.append(bc - db / 2, bc[-1] + db / 2)
    pe = np.append(pg - dp / 2, pg[-1] + dp / 2)
    shown = np.where(m > 0, m, np.nan)
    vmax = max(float(np.nanmax(shown)) if np.isfinite(shown).any() else 1.0, 1.0)
    mesh = ax.pcolormesh(be, pe, shown.T, cmap="viridis", norm=LogNorm(vmin=1, vmax=vmax))
    fig.colorbar(mesh, ax=ax, label="visits")
    tot = m.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (m * pg[None, :]).sum(axis=1) / tot
    ax.plot(bc[tot > 0], mean[tot > 0], "w-o", ms=4, lw=1.5, label="mean ψ_t")
    if target_deg is not None:
        ax.step(
            be, np.append(np.asarray(target_deg), np.asarray(target_deg)[-1]), where="post",
            color="C1", lw=2, label="distilled target ψ*",
        )  # fmt: skip
    ax.set(xlabel="β_{t-1} [deg]", ylabel="ψ_t [deg]")
    ax.set_xlim(be[0], be[-1])
    ax.set_ylim(pe[0], pe[-1])
    ax.legend(loc="upper right", fontsize=8)
    head = "visits (β_{t-1}, ψ_t)"
    if r is not None and np.isfinite(r):
        head += f", Pearson r = {r:.2f}"
    ax.set_title(title or head)
    return fig


def distilled_rule_figure(
    psi_target_deg: ArrayLike,
    beta_centres_deg: ArrayLike,
    psi_deg: ArrayLike,
    *,
    learned_moves: ArrayLike | None = None,
    counts: ArrayLike | None = None,
    title: str | None = None,
) -> Figure:
    """The distilled rule over the (psi, beta) grid: right arrow = increase psi, left arrow =
    decrease, circle = hold (paper Fig. 4b); optionally the learned policy's greedy psi moves
    (shape (n_beta, n_psi), values -1/0/+1) in a second panel, marker size ~ visits."""
    tgt = np.asarray(psi_target_deg, dtype=np.float64)
    bc = np.asarray(beta_centres_deg, dtype=np.float64)
    pg = np.asarray(psi_deg, dtype=np.float64)
    moves = np.sign(np.round(tgt[:, None] - pg[None, :], 9)).astype(int)
    panels: list[tuple[str, NDArray[np.int64]]] = [("distilled rule", moves)]
    if learned_moves is not None:
        panels.append(("learned policy (greedy)", np.asarray(learned_moves, dtype=np.int64)))
    fig = Figure(figsize=(5.2 * len(panels), 4.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    size = np.full((bc.size, pg.size), 40.0)
    if counts is not None:
        c = np.asarray(counts, dtype=np.float64)
        size = 12.0 + 80.0 * np.sqrt(c / max(float(c.max()), 1.0))
    pp, bb = np.meshgrid(pg, bc)
    for ax, (name, mv) in zip(axes, panels, strict=True):
        for val, marker, colour in ((1, ">", "C3"), (-1, "<", "C0"), (0, "o", "0.3")):
            sel = mv == val
            ax.scatter(pp[sel], bb[sel], s=size[sel], marker=marker, color=colour,
                       facecolors="none" if val == 0 else colour)  # fmt: skip
        if name == "distilled rule":
            ax.plot(tgt, bc, color="C1", lw=1.5, alpha=0.7, label="target ψ*(β)")
            ax.legend(loc="upper right", fontsize=8)
        ax.set(xlabel="ψ [deg]", ylabel="β [deg]", title=name)
        ax.set_xticks(pg[::2])
        ax.set_yticks(bc)
    fig.suptitle(title or "bank-angle moves: > increase, < decrease, o hold")
    return fig


def distance_boxplot_figure(
    distances: Mapping[str, ArrayLike],
    *,
    duration: float | None = None,
    paper_range: tuple[float, float] | None = None,
    title: str | None = None,
) -> Figure:
    """Box plot of the evaluation distance per policy: boxes are the quartiles, medians red,
    means dotted blue (paper Fig. 4c); the paper's range of the learned policy shaded."""
    names = list(distances)
    data = [np.asarray(distances[n], dtype=np.float64) / 1000.0 for n in names]
    fig = Figure(figsize=(1.6 * len(names) + 3.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.boxplot(
        data, tick_labels=names, showmeans=True, meanline=True, whis=(0, 100),
        medianprops={"color": "red", "lw": 2},
        meanprops={"color": "blue", "ls": ":", "lw": 2},
    )  # fmt: skip
    if paper_range is not None:
        ax.axhspan(paper_range[0] / 1000, paper_range[1] / 1000, color="C2", alpha=0.12,
                   label="paper, learned policy")  # fmt: skip
        ax.legend(loc="lower right", fontsize=8)
    lab = "distance along x [km]"
    if duration is not None:
        lab = f"distance along x in {duration:g} s [km]"
    ax.set_ylabel(lab)
    ax.set_title(title or "test episodes (whiskers: min-max)")
    return fig


def generalization_figure(
    median_m: ArrayLike,
    crashes: ArrayLike,
    episodes: ArrayLike,
    train_labels: Sequence[str],
    test_labels: Sequence[str],
    *,
    duration: float | None = None,
    title: str | None = None,
) -> Figure:
    """Heat map of a generalization matrix: one row per trained run, one column per test wind,
    the median distance [km] in colour and each cell annotated with its median and its crashes
    ("3/20 crashes"); a cell without a result (NaN median, e.g. its wind could not be built)
    is grey and marked "no result".

    ``median_m`` [m], ``crashes`` [-] and ``episodes`` [-] have shape (runs, winds)."""
    med = np.asarray(median_m, dtype=np.float64) / 1000.0
    crash = np.asarray(crashes)
    n_ep = np.asarray(episodes)
    n_r, n_c = med.shape
    fig = Figure(figsize=(2.0 + 1.7 * n_c, 1.6 + 0.75 * n_r), layout="constrained")
    ax = fig.add_subplot()
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    shown = np.ma.masked_invalid(med)
    lo = float(shown.min()) if shown.count() else 0.0
    hi = float(shown.max()) if shown.count() else 1.0
    im = ax.imshow(shown, cmap=cmap, aspect="auto", vmin=lo, vmax=hi if hi > lo else lo + 1e-3)
    for i in range(n_r):
        for j in range(n_c):
            if not np.isfinite(med[i, j]):
                ax.text(j, i, "no result", ha="center", va="center", fontsize=8)
                continue
            level = (med[i, j] - lo) / (hi - lo) if hi > lo else 0.5
            ax.text(
                j, i, f"{med[i, j]:.2f} km\n{int(crash[i, j])}/{int(n_ep[i, j])} crashes",
                ha="center", va="center", fontsize=8, color="black" if level > 0.6 else "white",
            )  # fmt: skip
    ax.set_xticks(range(n_c), list(test_labels), rotation=20, ha="right")
    ax.set_yticks(range(n_r), list(train_labels))
    ax.set_xlabel("test wind")
    ax.set_ylabel("trained run (training wind)")
    lab = "median distance along x [km]"
    if duration is not None:
        lab = f"median distance in {duration:g} s [km]"
    fig.colorbar(im, ax=ax, label=lab)
    ax.set_title(title or "learned policies in other winds")
    return fig


def occupancy_figure(
    occ: Mapping[str, Any],
    paper: Mapping[str, Mapping[float, float]] | None = None,
    title: str | None = None,
) -> Figure:
    """Marginal visit frequencies of alpha, psi and beta (:func:`kitetow.analysis.policy.occupancy`),
    with the paper's values (spec 4.2) as black ticks if given."""
    fig = Figure(figsize=(12, 3.6), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, key, lab in zip(
        axes, ("alpha", "psi", "beta"), ("α", "ψ", "β (bin centre)"), strict=True
    ):
        x = np.asarray(occ[f"{key}_deg"], dtype=np.float64)
        y = 100.0 * np.asarray(occ[key], dtype=np.float64)
        width = 0.8 * (x[1] - x[0]) if x.size > 1 else 1.0
        ax.bar(x, y, width=width, color="C0", label="this run")
        if paper is not None and key in paper:
            px = np.array(list(paper[key].keys()), dtype=np.float64)
            py = 100.0 * np.array(list(paper[key].values()), dtype=np.float64)
            ax.plot(px, py, "k_", ms=14, mew=2, label="paper")
            ax.legend(fontsize=8)
        ax.set(xlabel=f"{lab} [deg]", ylabel="time [%]")
    fig.suptitle(title or "occupancy of the observations")
    return fig


# ----------------------------------------------------------------------------- wind
def wind_figure(
    z: ArrayLike,
    mean: ArrayLike,
    rms: ArrayLike | None = None,
    *,
    slice_x: ArrayLike | None = None,
    slice_z: ArrayLike | None = None,
    slice_u: ArrayLike | None = None,
    label: str = "",
    kite_range: tuple[float, float] | None = (0.0, 50.0),
    title: str | None = None,
) -> Figure:
    """Mean streamwise wind and rms of the three components versus height, and, for a gridded
    flow, a vertical (x, z) slice of u at one instant.

    Parameters
    ----------
    z
        Heights [m].
    mean
        Mean streamwise wind at ``z`` [m/s].
    rms
        rms of (u', v', w') at ``z``, shape (len(z), 3) [m/s], or None (steady wind).
    slice_x, slice_z, slice_u
        Coordinates [m] and values (len(z), len(x)) [m/s] of the slice.
    kite_range
        Heights the kite can reach [m], shaded.
    """
    zz = np.asarray(z, dtype=np.float64)
    has_slice = slice_u is not None and slice_x is not None and slice_z is not None
    fig = Figure(figsize=(12 if has_slice else 8, 4.5), layout="constrained")
    ncol = 3 if has_slice else 2
    axes = fig.subplots(1, ncol, gridspec_kw={"width_ratios": (1, 1, 2.2)[:ncol]})
    ax = axes[0]
    ax.plot(np.asarray(mean, dtype=np.float64), zz, color="C0")
    ax.set(xlabel="mean u [m/s]", ylabel="height z [m]", title="mean profile")
    ax.set_xlim(0.0, 1.15 * max(float(np.nanmax(np.asarray(mean, dtype=np.float64))), 1.0))
    ax = axes[1]
    if rms is not None:
        r = np.asarray(rms, dtype=np.float64)
        for j, name in enumerate(("u'", "v'", "w'")):
            ax.plot(r[:, j], zz, color=f"C{j}", label=name)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "steady wind:\nno fluctuations", ha="center", va="center",
                transform=ax.transAxes)  # fmt: skip
    ax.set(xlabel="rms [m/s]", title="fluctuations")
    for a in axes[:2]:
        if kite_range is not None:
            a.axhspan(*kite_range, color="C1", alpha=0.08)
    if has_slice:
        ax = axes[2]
        mesh = ax.pcolormesh(
            np.asarray(slice_x), np.asarray(slice_z), np.asarray(slice_u), shading="auto",
            cmap="RdYlBu_r",
        )  # fmt: skip
        fig.colorbar(mesh, ax=ax, label="u [m/s]")
        ax.set(xlabel="x [m]", ylabel="z [m]", title="vertical slice of u (one frame)")
        ax.set_aspect("equal", adjustable="box")
    fig.suptitle(title or f"wind: {label}")
    return fig


def save_figure(fig: Figure, stem: str, dpi: int = 130) -> list[str]:
    """Write ``stem.png`` and ``stem.pdf``; returns the paths."""
    paths = [f"{stem}.png", f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=dpi)
    fig.savefig(paths[1])
    return paths


def policy_colour(name: str) -> str:
    """A stable colour per policy name."""
    return _POLICY_COLOURS.get(name, "C4")


__all__: Sequence[str] = (
    "distance_boxplot_figure",
    "distilled_rule_figure",
    "flight_figure",
    "generalization_figure",
    "grouped_learning_curves_figure",
    "learning_curve_figure",
    "moving_average",
    "occupancy_figure",
    "policy_colour",
    "save_figure",
    "timeseries_figure",
    "visit_map_figure",
    "wind_figure",
)
