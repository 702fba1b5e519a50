"""Benchmark: cost of the gridded wind inside the physics loop, memory, generation speed.

Runs the paper's physics (1 ms semi-implicit Euler, one random action per 0.25 s decision,
episodes restarted on a crash) from a compiled loop that calls
:func:`kitetow.physics.run_decision`, with the constant wind and with a gridded wind of
realistic size (64 x 64 horizontal points, the 33 Chebyshev levels of a 64-level channel that
lie below 52 m, 300 frames, about 520 MB as float32; hold and linear in time), and with a field
shaped like the Couette default (32 x 36 points, 21 uniform levels to 50 m), on one core. Rates
are physics steps per CPU second of the process (``time.process_time``), best of the repeats,
the winds interleaved. ``steps_per_s_batch_*`` are the SIMD batch kernel's environment-steps
per CPU second (16 environments, one core; the gridded winds sampled for the lanes before
each step). Prints one JSON line.

Usage::

    python benchmarks/wind.py --json            # the full measurement (about a minute)
    python benchmarks/wind.py --json --quick    # a smaller field and fewer steps (CI smoke)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from _fields import benchmark_field
from _timing import best_rate
from kitetow._jit import njit
from kitetow._rng import integer, seed_states
from kitetow.config import Config
from kitetow.physics import get_integrator, pack, reset_state, run_decision
from kitetow.physics.layout import N_OUT, N_STATE, O_N_STEPS, RUNNING
from kitetow.wind import ConstantWind
from physics import measure_batch


@njit
def drive(
    s: np.ndarray,
    p: np.ndarray,
    cl: np.ndarray,
    cd: np.ndarray,
    psi: np.ndarray,
    n_decisions: int,
    theta0: float,
    i_alpha0: int,
    i_psi0: int,
    step: Any,
    wind: Any,
    wdata: Any,
    wrng: np.ndarray,
    arng: np.ndarray,
) -> int:
    """Run ``n_decisions`` random decisions, restarting episodes; return physics steps done."""
    out = np.zeros(N_OUT)
    total = 0
    x0 = 0.0
    reset_state(s, p, x0, 0.0, theta0, 0.0, i_alpha0, i_psi0, 0.0)
    for _ in range(n_decisions):
        a = integer(arng, 9)
        status = run_decision(s, p, cl, cd, psi, a, step, wind, wdata, wrng, out)
        total += int(out[O_N_STEPS])
        if status != RUNNING:
            x0 += 37.0  # start the next episode elsewhere in the box
            reset_state(s, p, x0, 0.0, theta0, 0.0, i_alpha0, i_psi0, 0.0)
    return total


def steps_per_second(wind: Any, n_decisions: int, repeats: int) -> float:
    """Best of ``repeats`` runs of :func:`drive`: physics steps per CPU second of the process
    (one core; CPU time is robust to other processes' load), each run from the same start."""
    cfg = Config()
    arrays = pack(cfg)
    step = get_integrator(cfg.integrator.scheme)
    alpha = np.asarray(cfg.aero.alpha_rad)
    i_alpha0 = int(np.argmin(np.abs(alpha - math.radians(20.0))))
    i_psi0 = int(np.argmin(np.abs(arrays.psi)))
    theta0 = cfg.initial.theta0_rad

    def run(n_dec: int) -> int:
        rngs = seed_states(1234, 2)
        return int(
            drive(
                np.zeros(N_STATE), arrays.p, arrays.cl, arrays.cd, arrays.psi, n_dec, theta0,
                i_alpha0, i_psi0, step, wind.kernel, wind.data, rngs[0], rngs[1],
            )
        )  # fmt: skip

    run(20)  # compiles (or loads the cache) and warms up
    return best_rate(lambda: run(n_decisions), repeats)


def couette_generation() -> float | None:
    """Wall seconds per simulated second of the Couette generator, or None if unavailable."""
    try:
        import dedalus  # noqa: F401

        from kitetow.wind import couette  # type: ignore[attr-defined]
    except ImportError:
        return None
    result = couette.benchmark_generation("default")
    return None if result is None else float(result)


def synthetic_generation(quick: bool) -> float | None:
    """Wall seconds to generate the default synthetic field (not cached), or None."""
    try:
        import hipersim  # noqa: F401
    except ImportError:
        return None
    from kitetow.config.wind import SyntheticParams
    from kitetow.wind.synthetic import generate_synthetic

    params = SyntheticParams.preset("small" if quick else "default", seed=987654321)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate_synthetic(params, out=Path(tmp) / "synthetic.nc")
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON line")
    ap.add_argument("--quick", action="store_true", help="small field, few steps (smoke test)")
    ap.add_argument("--no-generation", action="store_true", help="skip the generation timings")
    args = ap.parse_args(argv)
    if args.quick:
        grid, n_dec, repeats = (32, 32, 32, 20), 2000, 2
    else:
        grid, n_dec, repeats = (64, 64, 64, 300), 40000, 5
    wind = benchmark_field(*grid)
    # the Couette default's output held to 50 m: 32 x 36 points, 21 uniform levels
    uniform = benchmark_field(32, 36, 21, grid[3], uniform_z=True)
    winds = {
        "const": ConstantWind((15.0, 0.0, 0.0)),
        "gridded": wind,
        "gridded_linear": wind.with_options(time_interpolation="linear"),  # shares the frames
        "gridded_uniform_z": uniform,
    }
    rates: dict[str, list[float]] = {k: [] for k in winds}
    for _ in range(2):  # interleave, so that load from other processes hits all alike
        for k, w in winds.items():
            rates[k].append(steps_per_second(w, n_dec, repeats))
    best = {k: max(v) for k, v in rates.items()}
    # the SIMD batch kernel, 16 environments on one core: constant wind fused into the step,
    # gridded winds sampled for the lanes before each step
    cfg = Config()
    batch: dict[str, list[float]] = {k: [] for k in ("const", "gridded", "gridded_uniform_z")}
    for _ in range(2):
        for k in batch:
            batch[k].append(measure_batch(cfg, winds[k], n_dec, repeats))
    best_b = {k: max(v) for k, v in batch.items()}
    result = {
        "benchmark": "wind",
        "grid_tzyx": [grid[3], int(wind.z.size), grid[1], grid[0]],
        "steps_per_s_const": round(best["const"]),
        "steps_per_s_gridded": round(best["gridded"]),
        "steps_per_s_gridded_linear": round(best["gridded_linear"]),
        "cost_ratio_gridded_vs_const": round(best["const"] / best["gridded"], 3),
        "cost_ratio_linear_vs_const": round(best["const"] / best["gridded_linear"], 3),
        "steps_per_s_gridded_uniform_z": round(best["gridded_uniform_z"]),
        "cost_ratio_uniform_z_vs_const": round(best["const"] / best["gridded_uniform_z"], 3),
        "ns_per_step_const": round(1e9 / best["const"], 1),
        "ns_per_step_gridded": round(1e9 / best["gridded"], 1),
        "steps_per_s_batch_const": round(best_b["const"]),
        "steps_per_s_batch_gridded": round(best_b["gridded"]),
        "steps_per_s_batch_gridded_uniform_z": round(best_b["gridded_uniform_z"]),
        "cost_ratio_batch_gridded_vs_const": round(best_b["const"] / best_b["gridded"], 3),
        "cost_ratio_batch_uniform_z_vs_const": round(
            best_b["const"] / best_b["gridded_uniform_z"], 3
        ),
        "ns_per_step_batch_const": round(1e9 / best_b["const"], 1),
        "ns_per_step_batch_gridded": round(1e9 / best_b["gridded"], 1),
        "resident_wind_bytes": wind.resident_bytes,
        "generation_s_per_sim_s": None if args.no_generation else couette_generation(),
        "synthetic_generation_s": None if args.no_generation else synthetic_generation(args.quick),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
