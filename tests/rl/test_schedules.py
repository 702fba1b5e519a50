"""Learning-rate and exploration schedules against the values printed in spec 3.5."""

from __future__ import annotations

import numpy as np
import pytest

from kitetow.config import Config
from kitetow.rl.schedules import (
    eps_kernel,
    exploration,
    learning_rate,
    lr_kernel,
    make_params,
    schedule_params,
)

PAPER = Config().replace(train={"budget_decisions": 600_000_000})


@pytest.mark.parametrize(
    ("n", "eta", "tol"),
    [(0, 0.1, 1e-12), (1e3, 0.080, 5e-4), (1e4, 0.050, 1e-12), (1e5, 0.020, 5e-4),
     (1e6, 0.0059, 5e-5), (1e7, 0.0016, 5e-5)],
)  # fmt: skip
def test_learning_rate_spec_values(n: float, eta: float, tol: float) -> None:
    sp = schedule_params(PAPER)
    assert learning_rate(n, 0.1, 1e4, 0.6) == pytest.approx(eta, abs=tol)
    assert lr_kernel(float(n), sp) == pytest.approx(eta, abs=tol)


@pytest.mark.parametrize(
    ("t", "eps", "tol"),
    [(0, 0.01, 0), (1.999e8, 0.01, 0), (2e8, 0.01, 1e-15), (2.04e8, 0.005, 1e-9),
     (3e8, 3.8e-4, 1e-5), (6e8, 9.9e-5, 1e-6)],
)  # fmt: skip
def test_exploration_spec_values(t: float, eps: float, tol: float) -> None:
    sp = schedule_params(PAPER)
    assert exploration(t, 0.01, 4e6, 2e8, 1.0) == pytest.approx(eps, abs=tol)
    assert eps_kernel(float(t), sp) == pytest.approx(eps, abs=tol)


def test_budget_scaling_of_eps_constants() -> None:
    sc = PAPER.sarsa
    assert sc.eps_c(600_000_000) == pytest.approx(4e6)
    assert sc.eps_burn(600_000_000) == pytest.approx(2e8)
    sp = schedule_params(Config().replace(train={"budget_decisions": 10_000_000}))
    assert eps_kernel(10_000_000 / 3 - 1, sp) == 0.01
    assert eps_kernel(10_000_000.0, sp) == pytest.approx(0.01 / 101, rel=1e-9)


def test_vectorised_python_matches_kernel() -> None:
    sp = make_params(lr0=0.3, lr_n0=50.0, lr_power=0.8, eps0=0.2, eps_c=10.0, t_b=5.0, kappa=0.7)
    n = np.arange(0, 500, 7, dtype=float)
    np.testing.assert_allclose(
        learning_rate(n, 0.3, 50.0, 0.8), [lr_kernel(x, sp) for x in n], rtol=1e-14
    )
    np.testing.assert_allclose(
        exploration(n, 0.2, 10.0, 5.0, 0.7), [eps_kernel(x, sp) for x in n], rtol=1e-14
    )


def test_monotone() -> None:
    n = np.logspace(0, 9, 50)
    assert np.all(np.diff(learning_rate(n, 0.1, 1e4, 0.6)) < 0)
    assert np.all(np.diff(exploration(n, 0.01, 4e6, 2e8, 1.0)) <= 0)
