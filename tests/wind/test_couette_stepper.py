"""The batched SBDF2 step of the Couette generator against Dedalus's own SBDF2 loop.

:func:`kitetow.wind.couette.stepper.batched_sbdf2` assembles the per-subproblem gathers,
operators, solves and scatters of Dedalus's step into single sparse maps; it must take the same
steps as the library (to rounding), through changes of the time step (refactorisations) and with
the Smagorinsky term on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from kitetow.wind import couette as cw
from kitetow.wind.couette.solver import Simulation

SMALL: dict[str, Any] = {
    "Re": 800.0, "nx": 8, "ny": 12, "nz": 16, "dt_max": 0.1, "init_amplitude": 0.3, "seed": 3,
}  # fmt: skip


@pytest.fixture
def d3() -> Any:
    pytest.importorskip("dedalus")
    from kitetow.wind.couette.solver import import_dedalus

    return import_dedalus()


def coefficients(sim: Simulation) -> np.ndarray:
    return np.concatenate([np.ravel(sim.u["c"]), np.ravel(sim.pr["c"])])


@pytest.mark.cfd
@pytest.mark.parametrize("sgs", [0.0, 0.17])
def test_batched_step_equals_library_step(d3: Any, sgs: float) -> None:
    p = cw.CouetteParams(**SMALL, sgs_coefficient=sgs)
    sims = [Simulation(p, d3, batched=False), Simulation(p, d3, batched=True)]
    for sim in sims:
        sim.initialise(np.random.default_rng(p.seed))
    dt = p.dt_max / p.time_unit
    start = coefficients(sims[0])
    # a change of the step every few steps: SBDF2 refactorises its left-hand side
    for k, scale in enumerate([1.0, 1.0, 1.0, 0.7, 0.7, 0.7, 1.0, 0.85, 0.85, 0.85, 0.85, 0.85]):
        for sim in sims:
            sim.solver.step(scale * dt)
        ref, got = coefficients(sims[0]), coefficients(sims[1])
        assert np.isfinite(got).all()
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12, err_msg=f"step {k}")
    # the flow did evolve (the comparison is not between two unchanged states)
    assert np.abs(coefficients(sims[1]) - start).max() > 1e-3
    assert sims[0].solver.sim_time == sims[1].solver.sim_time
