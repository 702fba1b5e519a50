"""Physics speed: physics steps per second on one core, at paper fidelity.

    python benchmarks/physics.py [--json] [--decisions N] [--repeats R]

Paper fidelity: 1 ms semi-implicit Euler, 0.25 s decisions (250 steps), the action drawn at
random every decision (so controls change as in training), constant 12 m/s wind, episodes of
350 s restarted after a crash. The driver loop is compiled, so the figure is the kernel's cost
(no per-decision Python). Rates are per CPU second of the process (``time.process_time``), the
best of ``--repeats`` runs (the machine may be shared). ``steps_per_s_batch`` is the SIMD batch
kernel (``BATCH_LANES`` environments per call, one core): environment-steps per CPU second.
``steps_per_s_batch_all_cores`` runs that measurement in one process per core at the same time
(each pinned to its core) and sums the rates; ``all_cores_scaling`` is that sum over the
one-core rate (the number of cores if they were independent; on a VM whose cores share a
physical core or the host's memory bandwidth, less).
Reference: the original C++ code (built with -O3) does about 6.5e6 steps per CPU second on
the 2-core Intel machine of docs/physics.md (benchmarks/original/README.md: how to measure it;
5.8e6 on the earlier AMD machine); ``speedup_vs_original_cpp`` divides the scalar rate by it
or by ``--original-cpp-steps-per-s``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time
from typing import Any

import numba
import numpy as np

from _timing import best_rate
from kitetow._rng import integer, seed_states, uniform
from kitetow.config import Config, parse_config
from kitetow.physics import layout as L
from kitetow.physics import pack, reset_state, run_decision
from kitetow.physics.batch import BATCH_LANES, batch_wind, batch_wind_data, run_decision_batch
from kitetow.physics.integrators import WIND_AT_START, get_integrator
from kitetow.wind import ConstantWind, LogNoiseWind, WindSource

#: Physics steps per CPU second of the original C++ code, -O3, one thread, on the Intel machine
#: of docs/physics.md (benchmarks/original/README.md).
ORIGINAL_CPP_STEPS_PER_S = 6.5e6


@numba.njit(cache=True)
def random_decisions(s, p, cl, cd, psi, step, wind, wdata, rng, n_decisions):
    """Run ``n_decisions`` random decisions, resetting after each episode; returns physics steps."""
    out = np.zeros(L.N_OUT)
    total = 0
    for _ in range(n_decisions):
        status = run_decision(s, p, cl, cd, psi, integer(rng, 9), step, wind, wdata, rng, out)
        total += int(out[L.O_N_STEPS])
        if status != L.RUNNING:
            x0 = 100.0 * uniform(rng)
            y0 = -20.0 + 40.0 * uniform(rng)
            reset_state(s, p, x0, y0, np.pi / 3, 0.0, 7, 5, 0.0)
    return total


@numba.njit(cache=True)
def random_decisions_batch(
    env, p, cl, cd, psi, step, wind, wdata, env_rng, prefetch, lane_step, rng, n_rounds, outs,
    status,
):  # fmt: skip
    """``n_rounds`` random decisions of every environment of ``env`` through the batch kernel."""
    n_env = env.shape[0]
    rows = np.arange(n_env)
    acts = np.zeros(n_env, dtype=np.int64)
    total = 0
    for _ in range(n_rounds):
        for k in range(n_env):
            acts[k] = integer(rng, 9)
        run_decision_batch(
            env, rows, p, cl, cd, psi, acts, step, wind, wdata, env_rng, prefetch, lane_step,
            outs, status,
        )  # fmt: skip
        for k in range(n_env):
            total += int(outs[k, L.O_N_STEPS])
            if status[k] != L.RUNNING:
                x0 = 100.0 * uniform(rng)
                y0 = -20.0 + 40.0 * uniform(rng)
                reset_state(env[k], p, x0, y0, np.pi / 3, 0.0, 7, 5, 0.0)
    return total


def measure_batch(config: Config, wind: WindSource, n_decisions: int, repeats: int) -> float:
    """Best-of-``repeats`` environment-steps per CPU second of the batch kernel."""
    pa = pack(config)
    step = get_integrator(config.integrator.scheme)
    env = np.zeros((BATCH_LANES, L.N_STATE))
    for k in range(BATCH_LANES):
        reset_state(env[k], pa.p, 50.0, 0.0, np.pi / 3, 0.0, 7, 5, 0.0)
    rng = seed_states(config.seed, 1)[0]
    env_rng = seed_states(config.seed + 1, BATCH_LANES)
    outs = np.zeros((BATCH_LANES, L.N_OUT))
    status = np.zeros(BATCH_LANES, dtype=np.int64)
    wdata = batch_wind_data(wind.data)
    bw = batch_wind(WIND_AT_START[config.integrator.scheme], wind)
    assert bw is not None, "this wind and integrator run the scalar kernel"
    mode, kernel = bw
    args = (pa.p, pa.cl, pa.cd, pa.psi, step, kernel, wdata, env_rng, *mode, rng)
    random_decisions_batch(env, *args, 2, outs, status)
    rounds = max(1, n_decisions // BATCH_LANES)
    return best_rate(lambda: random_decisions_batch(env, *args, rounds, outs, status), repeats)


def measure(config: Config, wind: WindSource, n_decisions: int, repeats: int) -> dict[str, float]:
    """Best-of-``repeats`` physics steps per second, and the first-call (compile) time."""
    pa = pack(config)
    step = get_integrator(config.integrator.scheme)
    s = np.zeros(L.N_STATE)
    rng = seed_states(config.seed, 1)[0]
    reset_state(s, pa.p, 50.0, 0.0, np.pi / 3, 0.0, 7, 5, 0.0)
    t0 = time.perf_counter()
    random_decisions(s, pa.p, pa.cl, pa.cd, pa.psi, step, wind.kernel, wind.data, rng, 4)
    compile_s = time.perf_counter() - t0
    best = best_rate(
        lambda: random_decisions(
            s, pa.p, pa.cl, pa.cd, pa.psi, step, wind.kernel, wind.data, rng, n_decisions
        ),
        repeats,
    )
    return {"steps_per_s": best, "first_call_s": compile_s}


def _batch_on_core(cpu: int, ready: Any, n_decisions: int, repeats: int) -> float:
    """measure_batch pinned to ``cpu``, started when every core's worker is ready."""
    os.sched_setaffinity(0, {cpu})
    numba.set_num_threads(1)
    cfg, wind = Config(), ConstantWind((12.0, 0.0, 0.0))
    measure_batch(cfg, wind, 2 * BATCH_LANES, 1)  # compile or load the cache, warm up
    ready.wait()  # all cores at once, however long each took to load its kernels
    return measure_batch(cfg, wind, n_decisions, repeats)


def measure_all_cores(n_decisions: int, repeats: int) -> float:
    """Sum of the batch kernel's env-steps per CPU second, one process per core at once."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    cpus = sorted(os.sched_getaffinity(0))
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(len(cpus), mp_context=ctx) as ex:
        ready = manager.Barrier(len(cpus))
        futs = [ex.submit(_batch_on_core, c, ready, n_decisions, repeats) for c in cpus]
        return float(sum(f.result() for f in futs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    parser.add_argument("--decisions", type=int, default=8000, help="decisions per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--original-cpp-steps-per-s",
        type=float,
        default=ORIGINAL_CPP_STEPS_PER_S,
        help="the original C++ code's rate on this machine (benchmarks/original/README.md)",
    )
    args = parser.parse_args()
    numba.set_num_threads(1)
    base = Config()
    rk4 = parse_config({**base.model_dump(), "integrator": {"scheme": "rk4", "dt": 1e-3}})
    const = ConstantWind((12.0, 0.0, 0.0))
    noise = LogNoiseWind(v_ref=2.4, z0=0.1, sigma=(1.5, 0.1, 0.1))
    results: dict[str, Any] = {}
    r = measure(base, const, args.decisions, args.repeats)
    results["steps_per_s"] = r["steps_per_s"]
    results["ns_per_step"] = 1e9 / r["steps_per_s"]
    results["first_call_s"] = r["first_call_s"]
    results["steps_per_s_log_noise"] = measure(base, noise, args.decisions, args.repeats)[
        "steps_per_s"
    ]
    results["steps_per_s_rk4"] = measure(rk4, const, args.decisions // 4, args.repeats)[
        "steps_per_s"
    ]
    results["steps_per_s_batch"] = measure_batch(base, const, args.decisions, args.repeats)
    results["ns_per_step_batch"] = 1e9 / results["steps_per_s_batch"]
    results["batch_lanes"] = BATCH_LANES
    results["steps_per_s_batch_all_cores"] = measure_all_cores(args.decisions, args.repeats)
    results["all_cores_scaling"] = (
        results["steps_per_s_batch_all_cores"] / results["steps_per_s_batch"]
    )
    results["decisions_per_s"] = results["steps_per_s"] / 250.0
    results["original_cpp_steps_per_s"] = args.original_cpp_steps_per_s
    results["speedup_vs_original_cpp"] = results["steps_per_s"] / args.original_cpp_steps_per_s
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    results["load_average_1min"] = os.getloadavg()[0]
    results["machine"] = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus"
    results["numba"] = numba.__version__
    if args.json:
        print(json.dumps(results))
    else:
        for k, v in results.items():
            print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")


if __name__ == "__main__":
    main()
