"""The distilled policy (paper Fig. 4b, spec 4.3): a readable rule table fitted to visits.

The rule: the attack angle is held at the highest admissible value (its index moves one step per
decision towards ``alpha_target_deg``; ``alpha_rule = "hold"`` keeps whatever it is), and at every
decision the bank angle psi moves one grid step (3 deg) towards a target psi*(beta) that depends
on the beta bin of the current observation, or stays if it is already there.

The table is data: :class:`DistilledPolicy` holds one target per beta bin (degrees, on the psi
grid), is written as TOML (``distilled.toml``: readable, commented) and CSV (``distilled.csv``),
read back by :func:`load_distilled`, turned into a compiled rule by :meth:`DistilledPolicy.policy`
and printed as the paper's list of manoeuvring instructions by
:meth:`DistilledPolicy.instructions`.

Fitting (:func:`fit_distilled`) uses the learned policy's visits in the (beta_{t-1}, psi_t)
plane: psi_t is the bank angle the learned policy chose in response to the observed
beta_{t-1}. Methods:

* ``"linear"`` (default, spec 4.3): weighted least squares psi_t = psi_c - k beta_{t-1} on
  bin-centre values, then psi*(beta) = clip(psi_c - k beta_c, psi_lo, psi_hi) snapped to the
  psi grid, with (psi_lo, psi_hi) the 5th and 95th percentiles of the visited psi (so the target
  stays within the range the learned policy uses);
* ``"mean"``: the conditional mean of psi_t in each beta bin, snapped to the grid;
* ``"mode"``: the most visited psi_t in each beta bin.

Bins with fewer than ``min_visits`` visits take the linear fit's value.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tomli_w
from numpy.typing import ArrayLike, NDArray

from kitetow.config import Config
from kitetow.constants import DEG
from kitetow.rl.evaluate import Policy

FitMethod = Literal["linear", "mean", "mode"]
AlphaRule = Literal["max", "hold"]
TABLE_FORMAT = "kitetow-distilled-1"


@dataclass(frozen=True)
class DistilledPolicy:
    """A rule table: target bank angle per beta bin, and the attack-angle rule.

    Attributes
    ----------
    beta_edges_deg
        Beta bin edges [deg], n_beta + 1 increasing values (the observation's bins).
    psi_target_deg
        Target bank angle per beta bin [deg], each a value of the psi grid.
    alpha_rule
        ``"max"``: move the attack angle one step per decision towards ``alpha_target_deg``
        (the highest admissible value); ``"hold"``: keep the current attack angle.
    alpha_target_deg
        The attack angle the rule steers to with ``alpha_rule = "max"`` [deg].
    fit
        How the table was made (method, psi_c [deg], k [-], correlation, visits per bin, ...).
    """

    beta_edges_deg: tuple[float, ...]
    psi_target_deg: tuple[float, ...]
    alpha_rule: AlphaRule = "max"
    alpha_target_deg: float = 20.0
    fit: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.beta_edges_deg) - 1
        if n < 1:
            raise ValueError(f"beta_edges_deg = {list(self.beta_edges_deg)}: need >= 2 edges")
        if any(b <= a for a, b in zip(self.beta_edges_deg, self.beta_edges_deg[1:], strict=False)):
            raise ValueError(
                f"beta_edges_deg = {list(self.beta_edges_deg)}: must be strictly increasing"
            )
        if len(self.psi_target_deg) != n:
            raise ValueError(
                f"psi_target_deg has {len(self.psi_target_deg)} entries for {n} beta bins"
            )
        if self.alpha_rule not in ("max", "hold"):
            raise ValueError(f"alpha_rule = {self.alpha_rule!r}; valid: max, hold")

    # ------------------------------------------------------------------ derived
    @property
    def n_beta(self) -> int:
        """Number of beta bins [-]."""
        return len(self.psi_target_deg)

    @property
    def beta_centres_deg(self) -> NDArray[np.float64]:
        """Bin centres [deg]."""
        e = np.asarray(self.beta_edges_deg)
        return 0.5 * (e[1:] + e[:-1])

    def check_grids(self, config: Config) -> None:
        """``ValueError`` if the table does not fit the grids of ``config``."""
        edges = np.asarray(config.observation.beta_edges_rad) / DEG
        if edges.shape != (self.n_beta + 1,) or not np.allclose(edges, self.beta_edges_deg):
            raise ValueError(
                f"distilled table beta edges {list(self.beta_edges_deg)} deg do not match the "
                f"configuration's {np.round(edges, 6).tolist()} deg (observation.*)"
            )
        grid = np.asarray(config.control.psi_deg)
        for i, v in enumerate(self.psi_target_deg):
            if np.min(np.abs(grid - v)) > 1e-6:
                raise ValueError(
                    f"distilled table psi_target_deg[{i}] = {v}: not a value of the psi grid "
                    f"{list(grid)} [deg]"
                )
        if self.alpha_rule == "max":
            ga = np.asarray(config.aero.alpha_deg)
            if np.min(np.abs(ga - self.alpha_target_deg)) > 1e-6:
                raise ValueError(
                    f"distilled table alpha_target_deg = {self.alpha_target_deg}: not a value "
                    f"of the attack-angle grid {list(ga)} [deg]"
                )

    def psi_target_index(self, config: Config) -> NDArray[np.int64]:
        """Target bank-angle index per beta bin on the grid of ``config``."""
        self.check_grids(config)
        grid = np.asarray(config.control.psi_deg)
        return np.array([int(np.argmin(np.abs(grid - v))) for v in self.psi_target_deg])

    def alpha_target_index(self, config: Config) -> int:
        """Target attack-angle index on the grid of ``config``, -1 for ``hold``."""
        if self.alpha_rule == "hold":
            return -1
        ga = np.asarray(config.aero.alpha_deg)
        return int(np.argmin(np.abs(ga - self.alpha_target_deg)))

    def policy(self, config: Config, name: str = "distilled") -> Policy:
        """The compiled rule policy (:class:`kitetow.rl.evaluate.Policy`) for ``config``."""
        return Policy.rule(
            self.psi_target_index(config),
            self.alpha_target_index(config),
            name=name,
            meta={"psi_target_deg": list(self.psi_target_deg), "alpha_rule": self.alpha_rule},
        )

    def action_map(self, psi_grid_deg: ArrayLike) -> NDArray[np.int64]:
        """Bank-angle move A_psi in {-1, 0, +1} on the (beta bin, psi) grid, shape (n_beta, n_psi)."""
        grid = np.asarray(psi_grid_deg, dtype=np.float64)
        tgt = np.asarray(self.psi_target_deg)[:, None]
        return np.sign(np.round(tgt - grid[None, :], 9)).astype(np.int64)

    # ------------------------------------------------------------------ text
    def instructions(self) -> list[str]:
        """The rule as the paper's list of manoeuvring instructions (one string each)."""
        if self.alpha_rule == "max":
            lines = [
                (
                    "Keep the attack angle at its highest admissible value, "
                    f"{self.alpha_target_deg:g} deg (if it is lower, raise it by one step per "
                    "decision)."
                )
            ]
        else:
            lines = ["Keep the attack angle where it is."]
        lines.append(
            "At every decision, read the relative-wind angle beta and move the bank angle psi by "
            "one step (3 deg) towards the target below; hold it if it is already there:"
        )
        e = self.beta_edges_deg
        groups: list[tuple[int, int, float]] = []
        for i, v in enumerate(self.psi_target_deg):
            if groups and groups[-1][2] == v:
                groups[-1] = (groups[-1][0], i, v)
            else:
                groups.append((i, i, v))
        for i0, i1, v in groups:
            if i0 == 0 and i1 == self.n_beta - 1:
                where = "any beta"
            elif i0 == 0:
                where = f"beta below {e[i1 + 1]:+g} deg"
            elif i1 == self.n_beta - 1:
                where = f"beta above {e[i0]:+g} deg"
            else:
                where = f"beta from {e[i0]:+g} to {e[i1 + 1]:+g} deg"
            lines.append(f"  {where}: target psi = {v:+g} deg")
        k = self.fit.get("k")
        if k is not None and math.isfinite(float(k)):
            # the fit is psi* = psi_c - k beta: k > 0 lowers the target as beta grows
            trend = "falls" if float(k) >= 0 else "rises"
            lines.append(
                f"(The target {trend} with beta: about {abs(float(k)):.2f} deg of bank per deg "
                f"of beta, psi* = {self.fit.get('psi_c_deg', 0.0):+.1f} deg at beta = 0.)"
            )
        return lines

    def to_dict(self) -> dict[str, Any]:
        """The table as plain data (what the TOML file holds)."""
        return {
            "format": TABLE_FORMAT,
            "alpha": {"rule": self.alpha_rule, "target_deg": float(self.alpha_target_deg)},
            "table": {
                "beta_lo_deg": [float(v) for v in self.beta_edges_deg[:-1]],
                "beta_hi_deg": [float(v) for v in self.beta_edges_deg[1:]],
                "psi_target_deg": [float(v) for v in self.psi_target_deg],
            },
            "fit": _jsonable(self.fit),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> DistilledPolicy:
        """Inverse of :meth:`to_dict`; ``ValueError`` naming ``source`` and the key."""
        try:
            fmt = data.get("format", TABLE_FORMAT)
            if fmt != TABLE_FORMAT:
                raise ValueError(f"format = {fmt!r}, expected {TABLE_FORMAT!r}")
            tab = data["table"]
            lo = [float(v) for v in tab["beta_lo_deg"]]
            hi = [float(v) for v in tab["beta_hi_deg"]]
            tgt = tuple(float(v) for v in tab["psi_target_deg"])
            if len(lo) != len(hi) or len(lo) != len(tgt):
                raise ValueError(
                    f"table: beta_lo_deg, beta_hi_deg, psi_target_deg have {len(lo)}, {len(hi)}, "
                    f"{len(tgt)} entries"
                )
            for i in range(1, len(lo)):
                if abs(lo[i] - hi[i - 1]) > 1e-9:
                    raise ValueError(
                        f"table: bin {i} starts at {lo[i]} deg but bin {i - 1} ends at {hi[i - 1]}"
                    )
            alpha = data.get("alpha", {})
            return cls(
                beta_edges_deg=(*lo, hi[-1]),
                psi_target_deg=tgt,
                alpha_rule=alpha.get("rule", "max"),
                alpha_target_deg=float(alpha.get("target_deg", 20.0)),
                fit=dict(data.get("fit", {})),
            )
        except KeyError as err:
            raise ValueError(f"{source}: distilled table: missing key {err}") from None
        except (TypeError, ValueError) as err:
            raise ValueError(f"{source}: distilled table: {err}") from None

    def to_toml(self) -> str:
        """TOML text with a header comment and the instructions."""
        head = "\n".join(f"# {line}" for line in self.instructions())
        return (
            "# kitetow distilled policy (paper Fig. 4b): target bank angle per beta bin.\n"
            f"{head}\n\n{tomli_w.dumps(self.to_dict())}"
        )

    def to_csv(self) -> str:
        """CSV text: beta_lo_deg, beta_hi_deg, psi_target_deg (one row per beta bin)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["beta_lo_deg", "beta_hi_deg", "psi_target_deg"])
        e = self.beta_edges_deg
        for i, v in enumerate(self.psi_target_deg):
            w.writerow([f"{e[i]:.12g}", f"{e[i + 1]:.12g}", f"{v:.12g}"])
        return buf.getvalue()

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (``.toml`` or ``.csv``; the CSV drops the alpha rule and fit)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        text = self.to_csv() if path.suffix.lower() == ".csv" else self.to_toml()
        path.write_text(text, encoding="utf-8")
        return path


def load_distilled(path: str | Path, alpha_target_deg: float = 20.0) -> DistilledPolicy:
    """Read a distilled table from TOML (full) or CSV (alpha rule ``max`` at
    ``alpha_target_deg``). Errors name the file and the key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"{path}: cannot read distilled table ({err.strerror})") from None
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(io.StringIO(text)))
        need = ("beta_lo_deg", "beta_hi_deg", "psi_target_deg")
        if not rows or any(k not in rows[0] for k in need):
            raise ValueError(f"{path}: distilled table CSV needs the columns {', '.join(need)}")
        try:
            data = {
                "table": {k: [float(r[k]) for r in rows] for k in need},
                "alpha": {"rule": "max", "target_deg": alpha_target_deg},
            }
        except ValueError as err:
            raise ValueError(f"{path}: distilled table CSV: {err}") from None
        return DistilledPolicy.from_dict(data, source=str(path))
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML: {err}") from None
    return DistilledPolicy.from_dict(data, source=str(path))


# ----------------------------------------------------------------------------- fitting
def visit_matrix(
    i_beta_prev: ArrayLike, i_psi: ArrayLike, n_beta: int, n_psi: int
) -> NDArray[np.int64]:
    """Counts of (beta bin at t-1, psi index at t) pairs, shape (n_beta, n_psi)."""
    b = np.asarray(i_beta_prev, dtype=np.int64).ravel()
    p = np.asarray(i_psi, dtype=np.int64).ravel()
    if b.shape != p.shape:
        raise ValueError(f"i_beta_prev and i_psi differ in size: {b.size} != {p.size}")
    ok = (b >= 0) & (b < n_beta) & (p >= 0) & (p < n_psi)
    m = np.zeros((n_beta, n_psi), dtype=np.int64)
    np.add.at(m, (b[ok], p[ok]), 1)
    return m


def _snap(values: NDArray[np.float64], grid: NDArray[np.float64]) -> NDArray[np.float64]:
    idx = np.argmin(np.abs(values[:, None] - grid[None, :]), axis=1)
    return grid[idx]


def fit_distilled(
    counts: ArrayLike,
    beta_edges_deg: ArrayLike,
    psi_grid_deg: ArrayLike,
    *,
    method: FitMethod = "linear",
    min_visits: int = 20,
    alpha_rule: AlphaRule = "max",
    alpha_target_deg: float = 20.0,
    psi_range_deg: tuple[float, float] | None = None,
) -> DistilledPolicy:
    """Fit a distilled table to the visit counts of the (beta_{t-1} bin, psi_t) plane.

    Parameters
    ----------
    counts
        Visits, shape (n_beta, n_psi) (:func:`visit_matrix`), typically of the learned policy in
        its periodic regime.
    beta_edges_deg
        Beta bin edges [deg] (n_beta + 1).
    psi_grid_deg
        The bank-angle grid [deg] (n_psi).
    method
        ``"linear"``, ``"mean"`` or ``"mode"`` (module docstring).
    min_visits
        Bins with fewer visits take the linear fit's target [-].
    alpha_rule, alpha_target_deg
        The attack-angle rule of the table (see :class:`DistilledPolicy`).
    psi_range_deg
        Clip range of the linear target [deg]; default the 5-95 % range of the visited psi.

    Returns
    -------
    DistilledPolicy
        With ``fit`` holding psi_c [deg], k [deg/deg], the weighted correlation r, the visits per
        bin and the method.
    """
    m = np.asarray(counts, dtype=np.float64)
    edges = np.asarray(beta_edges_deg, dtype=np.float64)
    grid = np.asarray(psi_grid_deg, dtype=np.float64)
    n_beta, n_psi = edges.size - 1, grid.size
    if m.shape != (n_beta, n_psi):
        raise ValueError(f"counts shape {m.shape}, expected (n_beta, n_psi) = ({n_beta}, {n_psi})")
    if method not in ("linear", "mean", "mode"):
        raise ValueError(f"method = {method!r}; valid: linear, mean, mode")
    total = m.sum()
    if total <= 0:
        raise ValueError("no visits to fit a distilled policy to (all counts are 0)")
    bc = 0.5 * (edges[1:] + edges[:-1])
    bb, pp = np.meshgrid(bc, grid, indexing="ij")
    w = m / total
    mb, mp = float((w * bb).sum()), float((w * pp).sum())
    vb = float((w * (bb - mb) ** 2).sum())
    vp = float((w * (pp - mp) ** 2).sum())
    cov = float((w * (bb - mb) * (pp - mp)).sum())
    slope = cov / vb if vb > 0 else 0.0
    r = cov / math.sqrt(vb * vp) if vb > 0 and vp > 0 else math.nan
    psi_c = mp - slope * mb  # value at beta = 0
    if psi_range_deg is None:
        marg = m.sum(axis=0) / total
        cdf = np.cumsum(marg)
        lo = float(grid[int(np.searchsorted(cdf, 0.05))])
        hi = float(grid[min(int(np.searchsorted(cdf, 0.95)), n_psi - 1)])
    else:
        lo, hi = (float(v) for v in psi_range_deg)
    linear = _snap(np.clip(psi_c + slope * bc, lo, hi), grid)
    per_bin = m.sum(axis=1)
    if method == "linear":
        target = linear
    elif method == "mean":
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = (m * grid[None, :]).sum(axis=1) / per_bin
        target = np.where(per_bin >= min_visits, _snap(np.nan_to_num(mean), grid), linear)
    else:
        mode = grid[np.argmax(m, axis=1)]
        target = np.where(per_bin >= min_visits, mode, linear)
    fit = {
        "method": method,
        "psi_c_deg": psi_c,
        "k": -slope,
        "weighted_r": r,
        "clip_deg": [lo, hi],
        "visits_per_bin": [int(v) for v in per_bin],
        "visits": int(total),
        "min_visits": int(min_visits),
    }
    return DistilledPolicy(
        beta_edges_deg=tuple(round(float(v), 9) for v in edges),
        psi_target_deg=tuple(float(v) for v in target),
        alpha_rule=alpha_rule,
        alpha_target_deg=float(alpha_target_deg),
        fit=fit,
    )


def linear_distilled(
    config: Config,
    psi_c_deg: float = 6.0,
    k: float = 0.15,
    psi_range_deg: tuple[float, float] = (3.0, 12.0),
) -> DistilledPolicy:
    """The spec's inferred family psi* = clip(psi_c - k beta_c, lo, hi) snapped to the grid
    (spec 4.3; the defaults give 12 deg for beta <= -40 deg, 9 at -20, 6 at 0, 3 for >= +20)."""
    edges = np.asarray(config.observation.beta_edges_rad) / DEG
    grid = np.asarray(config.control.psi_deg, dtype=np.float64)
    bc = 0.5 * (edges[1:] + edges[:-1])
    tgt = _snap(np.clip(psi_c_deg - k * bc, *psi_range_deg), grid)
    return DistilledPolicy(
        beta_edges_deg=tuple(round(float(v), 9) for v in edges),
        psi_target_deg=tuple(float(v) for v in tgt),
        alpha_rule="max",
        alpha_target_deg=float(config.aero.alpha_deg[-1]),
        fit={"method": "spec-4.3", "psi_c_deg": psi_c_deg, "k": k, "clip_deg": list(psi_range_deg)},
    )


def _jsonable(obj: Any) -> Any:
    """Plain TOML/JSON types (floats for numpy scalars, lists for arrays, NaN -> string)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else str(f)
    return obj
