"""Shared compiled pieces of an episode: initial conditions and per-episode metric columns.

Used by the trainer (:mod:`kitetow.rl.trainer`) and the small evaluation helpers
(:mod:`kitetow.rl.policies`), so both start episodes the same way (spec 1.7, 3.4):
vehicle at rest at (x0, y0) with x0 ~ U[x_lo, x_hi), y0 ~ U[y_lo, y_hi), tether at
(theta0, phi0), the attack/bank indices fixed or uniformly random, and, when the wind has one,
a flow-time offset drawn uniformly in [0, range). The draws come from the environment's own
generator, in that order (x0, y0, [alpha], [psi], [offset]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee
from kitetow._rng import integer, uniform
from kitetow.config import Config
from kitetow.physics.decision import reset_state

# ----------------------------------------------------------------------------- initial conditions
IC_X_LO, IC_X_HI, IC_Y_LO, IC_Y_HI = 0, 1, 2, 3  # vehicle start ranges [m]
IC_THETA0, IC_PHI0 = 4, 5  # tether angles [rad]
IC_I_ALPHA, IC_I_PSI = 6, 7  # initial indices, -1 = uniformly random [-]
IC_OFFSET_RANGE = 8  # width of the random flow-time offset window, 0 = none [s]
N_IC = 9


def grid_index(value_deg: float, grid_deg: tuple[float, ...], key: str) -> int:
    """Index of ``value_deg`` in ``grid_deg`` (within 1e-9 deg); ``ValueError`` naming ``key``."""
    for i, g in enumerate(grid_deg):
        if abs(g - value_deg) < 1e-9:
            return i
    raise ValueError(f"{key} = {value_deg}: not a value of the grid {list(grid_deg)} [deg]")


def initial_params(
    config: Config,
    offset_range: float = 0.0,
    alpha0_deg: float | str | None = None,
    psi0_deg: float | str | None = None,
) -> NDArray[np.float64]:
    """The initial-condition vector (``IC_*``) of ``config``.

    ``alpha0_deg`` / ``psi0_deg`` override ``config.initial`` (a grid value or ``"random"``);
    ``offset_range`` is the wind's :attr:`~kitetow.wind.base.WindSource.time_offset_range` [s].
    """
    ini = config.initial
    a0 = ini.alpha0_deg if alpha0_deg is None else alpha0_deg
    p0 = ini.psi0_deg if psi0_deg is None else psi0_deg
    ic = np.zeros(N_IC)
    ic[IC_X_LO], ic[IC_X_HI] = ini.vehicle_x_range
    ic[IC_Y_LO], ic[IC_Y_HI] = ini.vehicle_y_range
    ic[IC_THETA0] = ini.theta0_rad
    ic[IC_PHI0] = ini.phi0_rad
    ic[IC_I_ALPHA] = (
        -1.0
        if a0 == "random"
        else grid_index(float(a0), config.aero.alpha_deg, "initial.alpha0_deg")
    )
    ic[IC_I_PSI] = (
        -1.0
        if p0 == "random"
        else grid_index(float(p0), config.control.psi_deg, "initial.psi0_deg")
    )
    if offset_range < 0 or not np.isfinite(offset_range):
        raise ValueError(f"wind time_offset_range = {offset_range}: must be finite and >= 0 s")
    ic[IC_OFFSET_RANGE] = offset_range
    return ic


@njit_callee
def random_index(rng: np.ndarray, n: int) -> int:
    """A uniform integer in [0, n) typed int64 (:func:`kitetow._rng.integer` is uint64 inside
    numba, which would turn mixed integer arithmetic into floats)."""
    return np.int64(integer(rng, n))  # type: ignore[return-value]


@njit_callee
def reset_env(
    s: np.ndarray, p: np.ndarray, ic: np.ndarray, rng: np.ndarray, n_alpha: int, n_psi: int
) -> tuple[float, float]:
    """Start a new episode in ``s``; returns (x0, y0) [m]."""
    x0 = ic[IC_X_LO] + (ic[IC_X_HI] - ic[IC_X_LO]) * uniform(rng)
    y0 = ic[IC_Y_LO] + (ic[IC_Y_HI] - ic[IC_Y_LO]) * uniform(rng)
    ia = int(ic[IC_I_ALPHA])
    if ia < 0:
        ia = random_index(rng, n_alpha)
    ip = int(ic[IC_I_PSI])
    if ip < 0:
        ip = random_index(rng, n_psi)
    t0 = 0.0
    if ic[IC_OFFSET_RANGE] > 0.0:
        t0 = ic[IC_OFFSET_RANGE] * uniform(rng)
    reset_state(s, p, x0, y0, ic[IC_THETA0], ic[IC_PHI0], ia, ip, t0)
    return x0, y0


@njit
def reset_env_py(
    s: np.ndarray, p: np.ndarray, ic: np.ndarray, rng: np.ndarray, n_alpha: int, n_psi: int
) -> tuple[float, float]:
    """:func:`reset_env` callable from Python."""
    return reset_env(s, p, ic, rng, n_alpha, n_psi)


# ----------------------------------------------------------------------------- metric columns
#: Float columns of the per-episode metrics, with units.
FLOAT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("return", "sum of rewards + terminal penalty [m]"),
    ("distance", "final x_v - x0 [m]"),
    ("x_final", "final vehicle x [m]"),
    ("y_final", "final vehicle y [m]"),
    ("x0", "initial vehicle x [m]"),
    ("y0", "initial vehicle y [m]"),
    ("duration", "episode time at the end [s]"),
    ("crash_time", "time of the crash, NaN if none [s]"),
    ("eps", "exploration probability of the last decision [-]"),
    ("eta", "learning rate of the terminal update [-]"),
)
#: Integer columns of the per-episode metrics, with units.
INT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("length", "decisions in the episode [-]"),
    ("crashed", "1 if the kite crashed [-]"),
    ("nonfinite", "1 if the state became non-finite [-]"),
    ("n_fallback", "physics steps with the tension fallback [-]"),
    ("env", "index of the environment [-]"),
    ("episode", "global episode index [-]"),
    ("decisions", "global decision count at the end of the episode [-]"),
)
MF = {name: i for i, (name, _) in enumerate(FLOAT_COLUMNS)}
MI = {name: i for i, (name, _) in enumerate(INT_COLUMNS)}
MF_RETURN, MF_DISTANCE, MF_X, MF_Y, MF_X0, MF_Y0, MF_DURATION, MF_CRASH_TIME, MF_EPS, MF_ETA = (
    range(10)
)
MI_LENGTH, MI_CRASHED, MI_NONFINITE, MI_FALLBACK, MI_ENV, MI_EPISODE, MI_DECISIONS = range(7)
N_MF = len(FLOAT_COLUMNS)
N_MI = len(INT_COLUMNS)


def metrics_dict(mf: NDArray[np.float64], mi: NDArray[np.int64], n: int) -> dict[str, NDArray[Any]]:
    """Columns of the first ``n`` rows of the metric buffers, as a dict of 1-D arrays."""
    out: dict[str, NDArray[Any]] = {}
    for name, i in MF.items():
        out[name] = mf[:n, i].copy()
    for name, i in MI.items():
        out[name] = mi[:n, i].copy()
    return out


def empty_metrics() -> dict[str, NDArray[Any]]:
    """The metrics dict with no rows."""
    return metrics_dict(np.zeros((0, N_MF)), np.zeros((0, N_MI), dtype=np.int64), 0)


@dataclass(frozen=True)
class ColumnDoc:
    """Name and description (with unit) of one metric column."""

    name: str
    doc: str


def column_docs() -> tuple[ColumnDoc, ...]:
    """Every metric column with its description."""
    return tuple(ColumnDoc(n, d) for n, d in FLOAT_COLUMNS + INT_COLUMNS)
