"""A short random flight used to compare the compiled kernels with the plain-Python path.

Run as ``python -m tests.physics._flight OUT.npy`` (with ``NUMBA_DISABLE_JIT=1`` for the
reference path); importable for the compiled one.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from kitetow._rng import integer, seed_states
from kitetow.config import Config
from kitetow.physics import layout as L
from kitetow.physics import pack, reset_state, run_decision
from kitetow.physics.integrators import get_integrator
from kitetow.wind import LogNoiseWind


def flight(scheme: str, n_decisions: int = 8, seed: int = 5) -> np.ndarray:
    cfg = Config()
    pa = pack(cfg)
    wind = LogNoiseWind(v_ref=2.4, z0=0.1, sigma=(1.5, 0.3, 0.3))
    rng = seed_states(seed, 1)[0]
    s = np.zeros(L.N_STATE)
    reset_state(s, pa.p, 10.0, -3.0, np.pi / 3, 0.2, 6, 4, 0.0)
    out = np.zeros(L.N_OUT)
    step = get_integrator(scheme)
    rows = []
    for _ in range(n_decisions):
        a = integer(rng, 9)
        status = run_decision(
            s, pa.p, pa.cl, pa.cd, pa.psi, a, step, wind.kernel, wind.data, rng, out
        )
        rows.append(np.concatenate([s, out, [status]]))
    return np.array(rows)


if __name__ == "__main__":
    warnings.simplefilter("ignore")  # uint64 wrap-around in the pure-Python RNG is intended
    np.save(sys.argv[1], flight("semi_implicit_euler"))
