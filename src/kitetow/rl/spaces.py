"""Observation discretisation (spec 3.1): (alpha index, psi index, beta bin) -> one flat index.

The observation of the paper is the triple (i_alpha, i_psi, i_beta) of the current attack-angle
index, the current bank-angle index and the bin of the relative-wind angle
beta = arcsin(v_rel,z / |v_rel|) of the **last physics step** of the interval. Its flat index is

    s = i_beta + n_beta (i_psi + n_psi i_alpha),

so 8 x 11 x 9 = 792 states with the paper's grids. Bin k holds edge_k <= beta < edge_{k+1};
the original code lets beta = +pi/2 (exactly the last edge) index past the beta block (spec 6.15),
here it falls in the **last bin**, and any value outside the edges is clamped to the end bins.
NaN goes to bin 0 (the episode then ends as non-finite anyway).

At an episode start the state holds sin(beta) = 0 (the system is at rest and no step has run),
so the first observation has beta = 0, the bin of 0 rad (bin 4 of the paper's grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_callee
from kitetow.config import Config
from kitetow.physics.layout import S_IALPHA, S_IPSI, S_SINBETA


@njit
def beta_bin(beta: float, edges: np.ndarray) -> int:
    """Bin of ``beta`` [rad] for increasing ``edges`` (n + 1 values): edge_k <= beta < edge_{k+1}.

    Values below ``edges[0]`` (and NaN) give 0; values at or above ``edges[-1]`` give n - 1.
    """
    n = edges.shape[0] - 1
    if not beta >= edges[0]:  # also NaN
        return 0
    if beta >= edges[n]:
        return n - 1
    # bisection: edges[lo] <= beta < edges[hi]
    lo = 0
    hi = n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if beta >= edges[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@njit
def flat_index(i_alpha: int, i_psi: int, i_beta: int, n_psi: int, n_beta: int) -> int:
    """s = i_beta + n_beta (i_psi + n_psi i_alpha)."""
    return i_beta + n_beta * (i_psi + n_psi * i_alpha)


@njit_callee
def observe_beta(s: np.ndarray, beta: float, edges: np.ndarray, n_psi: int) -> int:
    """Flat observation from the physics state ``s`` and the angle ``beta`` [rad] of its last step."""
    n_beta = edges.shape[0] - 1
    return flat_index(int(s[S_IALPHA]), int(s[S_IPSI]), beta_bin(beta, edges), n_psi, n_beta)


@njit
def observe_state(s: np.ndarray, edges: np.ndarray, n_psi: int) -> int:
    """Flat observation from the physics state alone (beta = arcsin of the stored sin beta)."""
    sb = min(1.0, max(-1.0, s[S_SINBETA]))
    return observe_beta(s, np.arcsin(sb), edges, n_psi)


@dataclass(frozen=True)
class ObservationSpace:
    """Sizes and bin edges of the discrete observation.

    Attributes:
        n_alpha: number of attack angles [-].
        n_psi: number of bank angles [-].
        beta_edges: beta bin edges [rad], ``n_beta + 1`` increasing values.
    """

    n_alpha: int
    n_psi: int
    beta_edges: NDArray[np.float64]

    @classmethod
    def from_config(cls, config: Config) -> ObservationSpace:
        """Sizes from the aero table, the bank grid and the observation section of ``config``."""
        return cls(
            n_alpha=len(config.aero.alpha_deg),
            n_psi=len(config.control.psi_deg),
            beta_edges=np.asarray(config.observation.beta_edges_rad, dtype=np.float64),
        )

    @property
    def n_beta(self) -> int:
        """Number of beta bins [-]."""
        return int(self.beta_edges.shape[0] - 1)

    @property
    def n_states(self) -> int:
        """Number of flat observation states [-] (792 by default)."""
        return self.n_alpha * self.n_psi * self.n_beta

    @property
    def beta_centres(self) -> NDArray[np.float64]:
        """Centre of each beta bin [rad]."""
        return 0.5 * (self.beta_edges[1:] + self.beta_edges[:-1])

    def bin(self, beta: float | NDArray[np.float64]) -> int | NDArray[np.int64]:
        """Bin(s) of ``beta`` [rad], same rule as the compiled :func:`beta_bin`."""
        if np.ndim(beta) == 0:
            return int(beta_bin(float(beta), self.beta_edges))
        arr = np.asarray(beta, dtype=np.float64)
        return np.array([beta_bin(float(b), self.beta_edges) for b in arr.ravel()]).reshape(
            arr.shape
        )

    def index(self, i_alpha: int, i_psi: int, i_beta: int) -> int:
        """Flat index of (i_alpha, i_psi, i_beta); raises ``ValueError`` when out of range."""
        for name, v, n in (
            ("i_alpha", i_alpha, self.n_alpha),
            ("i_psi", i_psi, self.n_psi),
            ("i_beta", i_beta, self.n_beta),
        ):
            if not 0 <= v < n:
                raise ValueError(f"{name} = {v} out of range [0, {n})")
        return int(flat_index(i_alpha, i_psi, i_beta, self.n_psi, self.n_beta))

    def observe(self, i_alpha: int, i_psi: int, beta: float) -> int:
        """Flat index of the current indices and the angle ``beta`` [rad]."""
        return self.index(i_alpha, i_psi, int(beta_bin(float(beta), self.beta_edges)))

    def unravel(
        self, s: int | NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], ...] | tuple[int, int, int]:
        """Inverse of :meth:`index`: (i_alpha, i_psi, i_beta) of flat index(es) ``s``."""
        arr = np.asarray(s, dtype=np.int64)
        if np.any(arr < 0) or np.any(arr >= self.n_states):
            raise ValueError(f"state index {s} out of range [0, {self.n_states})")
        i_beta = arr % self.n_beta
        i_psi = (arr // self.n_beta) % self.n_psi
        i_alpha = arr // (self.n_beta * self.n_psi)
        if arr.ndim == 0:
            return int(i_alpha), int(i_psi), int(i_beta)
        return i_alpha, i_psi, i_beta
