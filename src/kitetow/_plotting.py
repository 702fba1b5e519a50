"""The learning curve and its moving average, drawn once for the run directories
(:func:`kitetow.runs.learning_curve_figure`) and the reports (:mod:`kitetow.analysis.figures`).

Headless: the figure is a :class:`matplotlib.figure.Figure` (no pyplot state); matplotlib is
imported when a figure is made.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def moving_average(x: ArrayLike, window: int) -> NDArray[np.float64]:
    """Trailing moving average; the first ``window - 1`` values average what exists so far
    [same unit as ``x``]."""
    a = np.asarray(x, dtype=np.float64)
    if a.size == 0:
        return a
    w = max(1, int(window))
    c = np.cumsum(np.insert(a, 0, 0.0))
    n = np.arange(1, a.size + 1)
    lo = np.maximum(n - w, 0)
    return (c[n] - c[lo]) / (n - lo)


def learning_curve_figure(
    distance: ArrayLike,
    window: int = 500,
    *,
    crashed: ArrayLike | None = None,
    episode_duration: float | None = None,
    paper_plateau: float | None = None,
    title: str | None = None,
    max_dots: int = 20_000,
) -> Figure:
    """Distance along x per training episode (dots) and its ``window``-episode moving average.

    Parameters
    ----------
    distance
        Final x_v - x0 of each training episode, in episode order [m].
    window
        Moving-average window [episodes] (paper: 500).
    crashed
        1 for each episode that ended in a crash (drawn in red), if given [-].
    episode_duration
        Training episode length [s], for the label.
    paper_plateau
        The paper's plateau [m] (4650 m per 350 s), drawn as a dashed line if given.
    title
        The title (default "learning curve").
    max_dots
        At most this many dots are drawn, evenly thinned, to keep the file small [-].
    """
    from matplotlib.figure import Figure

    d = np.asarray(distance, dtype=np.float64)
    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.add_subplot()
    ep = np.arange(1, d.size + 1)
    stride = max(1, d.size // max_dots)
    if crashed is None:
        ax.plot(ep[::stride], d[::stride], ".", ms=1.5, color="C0", alpha=0.35, label="episode")
    else:
        bad = np.asarray(crashed)[::stride] == 1
        e, v = ep[::stride], d[::stride]
        ax.plot(e[~bad], v[~bad], ".", ms=1.5, color="C0", alpha=0.35, label="episode")
        ax.plot(e[bad], v[bad], ".", ms=1.5, color="tab:red", alpha=0.5, label="episode (crash)")
    ax.plot(ep, moving_average(d, window), color="C3", lw=1.8, label=f"moving average ({window})")
    if paper_plateau is not None:
        ax.axhline(paper_plateau, color="k", ls="--", lw=1, label="paper plateau (Couette flow)")
    lab = "distance along x per episode [m]"
    if episode_duration is not None:
        lab = f"distance along x per {episode_duration:g} s episode [m]"
    ax.set(xlabel="training episode", ylabel=lab)
    ax.set_xlim(0, max(d.size, 1))
    ax.legend(loc="lower right")
    ax.set_title(title or "learning curve")
    return fig


__all__ = ["learning_curve_figure", "moving_average"]
