"""Learning-rate and exploration schedules (spec 3.5).

* Learning rate, **visit based**: ``eta(n) = eta0 / (1 + (n / n0)^p)`` with ``n`` the visit
  count of the state-action pair being updated (paper: eta0 = 0.1, n0 = 1e4, p = 0.6, so
  eta(1e3) = 0.080, eta(1e4) = 0.050, eta(1e5) = 0.020).
* Exploration, **global-step based**: ``eps(t) = eps0`` for ``t < t_b``, else
  ``eps0 eps_c / (eps_c + (t - t_b)^kappa)`` with ``t`` the number of decisions taken so far in
  the whole training, ``eps_c = N * eps_c_fraction`` and ``t_b = N * eps_burn_fraction`` for a
  budget of ``N`` decisions (paper: eps0 = 0.01, kappa = 1, N = 6e8, eps_c = N/150 = 4e6,
  t_b = N/3 = 2e8, so eps(2.04e8) = 0.005 and eps(6e8) = 9.9e-5).

Both exist as compiled kernels taking a packed parameter vector (``SP_*``, built by
:func:`schedule_params`, shared with :mod:`kitetow.rl.sarsa`) and as plain Python functions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit_callee
from kitetow.config import Config
from kitetow.config.rl import ALGORITHM_NAMES

# ----------------------------------------------------------------------------- parameter vector
SP_LR0 = 0  # eta0 [-]
SP_LR_N0 = 1  # n0 [visits]
SP_LR_POW = 2  # p [-]
SP_EPS0 = 3  # eps0 [-]
SP_EPS_C = 4  # eps_c [decisions]
SP_EPS_TB = 5  # t_b [decisions]
SP_EPS_KAPPA = 6  # kappa [-]
SP_GAMMA = 7  # discount per decision [-]
SP_LAMBDA = 8  # trace decay (sarsa_lambda) [-]
SP_CUTOFF = 9  # trace cutoff (sarsa_lambda) [-]
SP_ALGO = 10  # learner code (index in kitetow.config.rl.ALGORITHM_NAMES)
N_SP = 11


def learning_rate(
    n: float | NDArray[np.float64], eta0: float, n0: float, power: float
) -> float | NDArray[np.float64]:
    """eta(n) = eta0 / (1 + (n / n0)^power) for ``n`` visits (scalar or array) [-]."""
    val = eta0 / (1.0 + (np.asarray(n, dtype=np.float64) / n0) ** power)
    return float(val) if np.ndim(n) == 0 else val


def exploration(
    t: float | NDArray[np.float64], eps0: float, eps_c: float, t_b: float, kappa: float
) -> float | NDArray[np.float64]:
    """eps(t): eps0 for t < t_b, else eps0 eps_c / (eps_c + (t - t_b)^kappa) [-]; ``t`` in decisions."""
    tt = np.asarray(t, dtype=np.float64)
    dt = np.maximum(tt - t_b, 0.0)
    val = np.where(tt < t_b, eps0, eps0 * eps_c / (eps_c + dt**kappa))
    return float(val) if np.ndim(t) == 0 else val


@njit_callee
def lr_kernel(n: float, sp: np.ndarray) -> float:
    """Compiled eta(n) with the parameters of ``sp`` (``SP_*``)."""
    return sp[SP_LR0] / (1.0 + (n / sp[SP_LR_N0]) ** sp[SP_LR_POW])


@njit_callee
def eps_kernel(t: float, sp: np.ndarray) -> float:
    """Compiled eps(t) with the parameters of ``sp`` (``SP_*``)."""
    tb = sp[SP_EPS_TB]
    if t < tb:
        return sp[SP_EPS0]
    c = sp[SP_EPS_C]
    return sp[SP_EPS0] * c / (c + (t - tb) ** sp[SP_EPS_KAPPA])


def schedule_params(config: Config, budget: int | None = None) -> NDArray[np.float64]:
    """The packed learner parameters (``SP_*``) of ``config`` for a budget [decisions].

    ``budget`` defaults to ``config.train.budget_decisions``.
    """
    sc = config.sarsa
    n = config.train.budget_decisions if budget is None else budget
    sp = np.zeros(N_SP)
    sp[SP_LR0] = sc.lr0
    sp[SP_LR_N0] = sc.lr_n0
    sp[SP_LR_POW] = sc.lr_power
    sp[SP_EPS0] = sc.eps0
    sp[SP_EPS_C] = sc.eps_c(n)
    sp[SP_EPS_TB] = sc.eps_burn(n)
    sp[SP_EPS_KAPPA] = sc.eps_kappa
    sp[SP_GAMMA] = sc.gamma
    sp[SP_LAMBDA] = sc.lam
    sp[SP_CUTOFF] = sc.trace_cutoff
    sp[SP_ALGO] = float(ALGORITHM_NAMES.index(sc.algorithm))
    return sp


def make_params(
    *,
    lr0: float = 0.1,
    lr_n0: float = 1e4,
    lr_power: float = 0.6,
    eps0: float = 0.01,
    eps_c: float = 4e6,
    t_b: float = 2e8,
    kappa: float = 1.0,
    gamma: float = 1.0,
    lam: float = 0.9,
    cutoff: float = 1e-3,
    algorithm: int = 0,
) -> NDArray[np.float64]:
    """A packed parameter vector from explicit values (for tests and small problems)."""
    sp = np.zeros(N_SP)
    sp[SP_LR0], sp[SP_LR_N0], sp[SP_LR_POW] = lr0, lr_n0, lr_power
    sp[SP_EPS0], sp[SP_EPS_C], sp[SP_EPS_TB], sp[SP_EPS_KAPPA] = eps0, eps_c, t_b, kappa
    sp[SP_GAMMA], sp[SP_LAMBDA], sp[SP_CUTOFF] = gamma, lam, cutoff
    sp[SP_ALGO] = float(algorithm)
    return sp
