"""Policy analysis on evaluation records: occupancy, the (beta_{t-1}, psi_t) visit map,
lagged correlations, time at the maximum attack angle, and the greedy moves of a Q table.

The records are those of :func:`kitetow.rl.evaluate.evaluate`: at decision k of an episode the
observation (alpha index, psi index, beta bin, and the continuous beta) *before* the action of
decision k. With that convention the paper's pair (beta_{t-1}, psi_t) is (beta at decision k-1,
psi at decision k): psi_t is the bank angle the policy chose in response to beta_{t-1}
(paper: r = -0.82), while the stored notebook correlated psi_t with beta_t at the same decision
(spec 4.2: r = -0.417). Lagged pairs never straddle two episodes.

Pure numpy on arrays (episode, decision) with -1 / NaN after an episode's end, so the functions
can be checked on synthetic sequences with known answers.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from kitetow.constants import DEG
from kitetow.rl.distill import visit_matrix

BetaValues = Literal["centre", "continuous"]


@dataclass(frozen=True)
class Records:
    """Per-decision records of an evaluation, as (episode, decision) arrays.

    Attributes
    ----------
    i_alpha, i_psi, i_beta, action
        Observed indices and the action (int64, -1 after the end of an episode).
    beta
        Observed relative-wind angle [rad] (NaN after the end).
    alpha_grid, psi_grid
        The control grids [rad].
    beta_edges
        Beta bin edges [rad].
    dt
        Decision interval [s].
    """

    i_alpha: NDArray[np.int64]
    i_psi: NDArray[np.int64]
    i_beta: NDArray[np.int64]
    action: NDArray[np.int64]
    beta: NDArray[np.float64]
    alpha_grid: NDArray[np.float64]
    psi_grid: NDArray[np.float64]
    beta_edges: NDArray[np.float64]
    dt: float

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> Records:
        """The records of an evaluation dataset."""
        return cls(
            i_alpha=ds["dec_i_alpha"].values.astype(np.int64),
            i_psi=ds["dec_i_psi"].values.astype(np.int64),
            i_beta=ds["dec_i_beta"].values.astype(np.int64),
            action=ds["dec_action"].values.astype(np.int64),
            beta=ds["dec_beta"].values.astype(np.float64),
            alpha_grid=ds["alpha_grid"].values.astype(np.float64),
            psi_grid=ds["psi_grid"].values.astype(np.float64),
            beta_edges=ds["beta_edge"].values.astype(np.float64),
            dt=float(ds.attrs.get("decision_interval_s", 0.25)),
        )

    @property
    def valid(self) -> NDArray[np.bool_]:
        """True where a decision was taken."""
        return self.i_psi >= 0

    @property
    def time(self) -> NDArray[np.float64]:
        """Start time of each decision [s], shape (decision,)."""
        return np.arange(self.i_psi.shape[1], dtype=np.float64) * self.dt

    @property
    def beta_centres(self) -> NDArray[np.float64]:
        """Beta bin centres [rad]."""
        return 0.5 * (self.beta_edges[1:] + self.beta_edges[:-1])

    def psi_values(self) -> NDArray[np.float64]:
        """Bank angle at each decision [rad] (NaN after the end)."""
        return _lookup(self.psi_grid, self.i_psi)

    def alpha_values(self) -> NDArray[np.float64]:
        """Attack angle at each decision [rad] (NaN after the end)."""
        return _lookup(self.alpha_grid, self.i_alpha)

    def beta_values(self, kind: BetaValues = "centre") -> NDArray[np.float64]:
        """Observed beta [rad]: the bin centre (what the agent sees) or the continuous value."""
        if kind == "continuous":
            return np.where(self.valid, self.beta, np.nan)
        return _lookup(self.beta_centres, self.i_beta)

    def after(self, t_min: float) -> NDArray[np.bool_]:
        """Mask of the decisions taken at or after ``t_min`` [s] (the periodic regime)."""
        return self.valid & (self.time[None, :] >= t_min - 1e-9)


def _lookup(grid: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
    out = np.full(idx.shape, np.nan)
    ok = (idx >= 0) & (idx < grid.size)
    out[ok] = grid[idx[ok]]
    return out


# ----------------------------------------------------------------------------- statistics
def lagged_pearson(x: ArrayLike, y: ArrayLike, lag: int, mask: ArrayLike | None = None) -> float:
    """Pearson correlation of x_{t-lag} with y_t over all episodes (rows), within episodes.

    Parameters
    ----------
    x, y
        Arrays (episode, time); NaN marks missing values.
    lag
        Steps by which x leads y (0 = same time; negative: y leads) [-].
    mask
        Optional (episode, time) mask on the time of y; pairs whose y is masked out are dropped.

    Returns
    -------
    float
        r in [-1, 1], NaN if fewer than 3 pairs or a constant series.
    """
    xa = np.atleast_2d(np.asarray(x, dtype=np.float64))
    ya = np.atleast_2d(np.asarray(y, dtype=np.float64))
    if xa.shape != ya.shape:
        raise ValueError(f"x and y shapes differ: {xa.shape} != {ya.shape}")
    m = np.ones(ya.shape, dtype=bool) if mask is None else np.atleast_2d(np.asarray(mask, bool))
    n = xa.shape[1]
    if abs(lag) >= n:
        return math.nan
    if lag >= 0:
        xs, ys, ms = xa[:, : n - lag], ya[:, lag:], m[:, lag:]
    else:
        xs, ys, ms = xa[:, -lag:], ya[:, : n + lag], m[:, : n + lag]
    ok = ms & np.isfinite(xs) & np.isfinite(ys)
    xv, yv = xs[ok], ys[ok]
    if xv.size < 3:
        return math.nan
    xv = xv - xv.mean()
    yv = yv - yv.mean()
    den = math.sqrt(float((xv * xv).sum()) * float((yv * yv).sum()))
    return float((xv * yv).sum() / den) if den > 0 else math.nan


def correlations(
    rec: Records,
    lags: Iterable[int] = (0, 1, 2, 3, 4, 8),
    t_min: float = 100.0,
    beta_kind: BetaValues = "centre",
) -> dict[int, float]:
    """r(beta_{t-lag}, psi_t) for each lag, on decisions at t >= ``t_min`` [s]."""
    b = rec.beta_values(beta_kind)
    p = rec.psi_values()
    mask = rec.after(t_min)
    return {int(lag): lagged_pearson(b, p, int(lag), mask) for lag in lags}


def occupancy(rec: Records, t_min: float = 0.0) -> dict[str, NDArray[np.float64]]:
    """Fractions of decisions at each alpha, psi and beta bin (t >= ``t_min`` [s]).

    Returns keys ``alpha``, ``psi``, ``beta`` (fractions summing to 1) and ``alpha_deg``,
    ``psi_deg``, ``beta_deg`` (grid values / bin centres in degrees, for tables and labels).
    """
    m = rec.after(t_min)
    n = max(int(m.sum()), 1)
    out: dict[str, NDArray[np.float64]] = {}
    for key, idx, size, grid in (
        ("alpha", rec.i_alpha, rec.alpha_grid.size, rec.alpha_grid),
        ("psi", rec.i_psi, rec.psi_grid.size, rec.psi_grid),
        ("beta", rec.i_beta, rec.beta_centres.size, rec.beta_centres),
    ):
        out[key] = np.bincount(idx[m], minlength=size)[:size] / n
        out[f"{key}_deg"] = grid / DEG
    return out


def fraction_at_max_alpha(rec: Records, t_min: float = 0.0) -> float:
    """Fraction of decisions (t >= ``t_min`` [s]) observed at the highest attack angle [-]."""
    m = rec.after(t_min)
    if not m.any():
        return math.nan
    return float(np.mean(rec.i_alpha[m] == rec.alpha_grid.size - 1))


def lagged_visits(rec: Records, t_min: float = 100.0, lag: int = 1) -> NDArray[np.int64]:
    """Visit counts of (beta bin at decision k - lag, psi index at k), shape (n_beta, n_psi),
    for decisions k at t >= ``t_min`` [s]."""
    n_beta, n_psi = rec.beta_centres.size, rec.psi_grid.size
    m = rec.after(t_min)
    if lag > 0:
        b = rec.i_beta[:, :-lag]
        p = rec.i_psi[:, lag:]
        mm = m[:, lag:] & (b >= 0)
    else:
        b, p, mm = rec.i_beta, rec.i_psi, m
    return visit_matrix(b[mm], p[mm], n_beta, n_psi)


def conditional_psi(counts: ArrayLike, psi_grid_deg: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Per beta bin: visits, mean psi and most visited psi [deg] of a visit matrix."""
    m = np.asarray(counts, dtype=np.float64)
    g = np.asarray(psi_grid_deg, dtype=np.float64)
    tot = m.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (m * g[None, :]).sum(axis=1) / tot
    mode = np.where(tot > 0, g[np.argmax(m, axis=1)], np.nan)
    return {"visits": tot, "mean_deg": mean, "mode_deg": mode}


def greedy_moves(q: ArrayLike, n_alpha: int, n_psi: int, n_beta: int, i_alpha: int) -> dict[str, NDArray[np.int64]]:  # fmt: skip
    """The greedy action of a Q table at attack-angle index ``i_alpha`` on the (beta bin, psi)
    grid: ``A_psi`` and ``A_alpha`` in {-1, 0, +1}, each of shape (n_beta, n_psi)."""
    qa = np.asarray(q, dtype=np.float64)
    if qa.shape != (n_alpha * n_psi * n_beta, 9):
        raise ValueError(f"Q table shape {qa.shape}, expected ({n_alpha * n_psi * n_beta}, 9)")
    ib, ip = np.meshgrid(np.arange(n_beta), np.arange(n_psi), indexing="ij")
    s = ib + n_beta * (ip + n_psi * i_alpha)
    a = np.argmax(qa[s], axis=-1)
    return {"A_psi": a % 3 - 1, "A_alpha": a // 3 - 1}


def bank_side(rec: Records, t_min: float = 100.0) -> int:
    """The side the kite banks to: the sign of the mean psi at t >= ``t_min`` [s] (+1, -1, or 0).

    The system is symmetric under the mirror y -> -y, which flips psi and leaves beta (the
    vertical angle of the apparent wind) unchanged: a policy that flies banked to psi < 0 is the
    mirror image of one that banks to psi > 0 (the paper's run: psi from +3 to +12 deg), and its
    r(beta, psi) has the opposite sign. :func:`policy_analysis` gives the correlations with that
    sign undone (``correlation_mirrored``), to compare with the paper's value.
    """
    m = rec.after(t_min)
    if not m.any():
        return 0
    return int(np.sign(np.mean(rec.psi_values()[m])))


def policy_analysis(ds: xr.Dataset, t_min: float = 100.0) -> dict[str, Any]:
    """The numbers of the report for one evaluation: correlations at lags 0..8 (bin centres and
    continuous beta), the bank side and the correlations mirrored to psi > 0
    (:func:`bank_side`), occupancy (all decisions and t >= ``t_min``), time at max alpha."""
    rec = Records.from_dataset(ds)
    occ = occupancy(rec, 0.0)
    occ_p = occupancy(rec, t_min)
    corr = correlations(rec, t_min=t_min)
    side = bank_side(rec, t_min)
    return {
        "t_min_s": t_min,
        "correlation": corr,
        "bank_side": side,
        "correlation_mirrored": {k: (-v if side < 0 else v) for k, v in corr.items()},
        "correlation_continuous": correlations(rec, t_min=t_min, beta_kind="continuous"),
        "correlation_all_times": correlations(rec, t_min=0.0),
        "fraction_max_alpha": fraction_at_max_alpha(rec, 0.0),
        "fraction_max_alpha_periodic": fraction_at_max_alpha(rec, t_min),
        "occupancy": {k: v.tolist() for k, v in occ.items()},
        "occupancy_periodic": {k: v.tolist() for k, v in occ_p.items()},
    }


def periodic_start(rec: Records, t_min: float = 100.0) -> float:
    """Start of the periodic regime [s]: ``t_min`` (the paper's 100 s), or half the episode
    length when the episodes are shorter than twice that."""
    return min(float(t_min), 0.5 * rec.i_psi.shape[1] * rec.dt)


#: The flat numbers of :func:`manoeuvre_summary` (columns of a sweep's table).
MANOEUVRE_KEYS: tuple[str, ...] = (
    "alpha_mean_deg",
    "alpha_mode_deg",
    "fraction_max_alpha",
    "psi_mean_deg",
    "r_beta_psi_lag0",
    "r_beta_psi_lag1",
)


def manoeuvre_summary(ds: xr.Dataset | Records, t_min: float = 100.0) -> dict[str, float]:
    """What manoeuvre a policy flies, as flat numbers, on decisions at t >= ``t_min`` [s] of
    an evaluation (its dataset or :class:`Records`).

    ``alpha_mean_deg`` and ``alpha_mode_deg``: mean and most visited attack angle [deg];
    ``fraction_max_alpha``: share of decisions at the highest attack angle [-];
    ``psi_mean_deg``: mean bank angle, mirrored to psi > 0 (:func:`bank_side`) [deg];
    ``r_beta_psi_lag0`` / ``_lag1``: r(beta_{t-lag}, psi_t) with the same mirror [-]
    (the paper: -0.82 at lag 1). NaN where no decision is that late.
    """
    rec = ds if isinstance(ds, Records) else Records.from_dataset(ds)
    m = rec.after(t_min)
    out = dict.fromkeys(MANOEUVRE_KEYS, math.nan)
    if not m.any():
        return out
    side = bank_side(rec, t_min) or 1
    occ = occupancy(rec, t_min)
    corr = correlations(rec, lags=(0, 1), t_min=t_min)
    out["alpha_mean_deg"] = float(np.mean(rec.alpha_values()[m]) / DEG)
    out["alpha_mode_deg"] = float(occ["alpha_deg"][int(np.argmax(occ["alpha"]))])
    out["fraction_max_alpha"] = fraction_at_max_alpha(rec, t_min)
    out["psi_mean_deg"] = float(side * np.mean(rec.psi_values()[m]) / DEG)
    out["r_beta_psi_lag0"] = side * corr[0]
    out["r_beta_psi_lag1"] = side * corr[1]
    return out
