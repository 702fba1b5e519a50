"""Benchmark: training throughput of the compiled SARSA trainer, single thread and all cores.

Trains on the paper's problem (350 s episodes, 792 states, 1 ms semi-implicit Euler, 12 m/s
constant wind) and prints one JSON line:

* ``decisions_per_s``: batch mode over all cores (``train.n_envs`` = ``--n-envs``, default
  ``BATCH_LANES`` = 16 per thread: one SIMD chunk per thread), wall clock, best of the repeats;
* ``decisions_per_s_gridded`` (and ``paper_scale_hours_gridded``): the same all-core run in
  a gridded wind of the default Couette flow's shape (a random field, 0.9 GB);
* ``cpu_decisions_per_s_1thread_batch``: the same batch mode on one thread, per CPU second;
* ``decisions_per_s_1thread``: the paper's algorithm (one environment) on one thread, from the
  CPU time of that thread (robust to other processes on a shared machine); ``..._wall`` is the
  same run by the wall clock;
* ``cpu_decisions_per_s``: the all-core run divided by the CPU time of the process (how well
  the cores are used: ideal = threads x the single-thread rate);
* ``physics_fraction``: share of a decision spent in the physics (250 steps), from a run with
  the same random actions and no learning;
* ``env_steps_per_s``: Gymnasium environment steps per second, if ``kitetow.env`` exists;
* ``paper_scale_hours`` = 6e8 / decisions_per_s / 3600 (the paper's budget);
* ``peak_rss_mb``: peak resident memory of the process.

Usage::

    python benchmarks/trainer.py --json           # about a minute
    python benchmarks/trainer.py --json --quick   # CI smoke (a few seconds after compiling)
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import resource
import sys
import time
from typing import Any

import numba
import numpy as np

from _fields import benchmark_field
from _timing import best_rate, best_rates
from kitetow._jit import njit
from kitetow._rng import integer, seed_states
from kitetow.config import Config
from kitetow.physics import get_integrator, pack, reset_state, run_decision
from kitetow.physics.batch import BATCH_LANES
from kitetow.physics.layout import N_OUT, N_STATE, RUNNING
from kitetow.rl.trainer import Trainer
from kitetow.wind import ConstantWind

PAPER_BUDGET = 6e8


def _config(n_envs: int) -> Config:
    data = Config().model_dump()
    data["train"]["budget_decisions"] = 10**12  # never reached: eps stays at eps0 as early on
    data["train"]["n_envs"] = n_envs
    return Config.model_validate(data)


def trainer_rate(
    n_envs: int, n_threads: int, decisions: int, repeats: int, wind: Any = None
) -> dict[str, float]:
    """Best rates over ``repeats`` chunks of ``decisions`` decisions (after a warm-up chunk)."""
    numba.set_num_threads(n_threads)
    tr = Trainer(_config(n_envs), wind=wind)
    st = tr.init_state(0)
    tr.run_chunk(st, 10**9, max_decisions=2000)  # compile / load the cache, warm up

    def chunk() -> int:
        d0 = st.decisions
        tr.run_chunk(st, 10**9, max_decisions=decisions)
        return st.decisions - d0

    best = best_rates(chunk, repeats, ("wall", "thread", "process"))
    return {"wall": best["wall"], "thread_cpu": best["thread"], "process_cpu": best["process"]}


@njit
def _physics_only(
    s: np.ndarray, p: np.ndarray, cl: np.ndarray, cd: np.ndarray, psi: np.ndarray,
    n_decisions: int, theta0: float, step: Any, wind: Any, wdata: Any, rng: np.ndarray,
) -> int:  # fmt: skip
    """The trainer's physics with random actions and no learning; returns decisions done."""
    out = np.zeros(N_OUT)
    reset_state(s, p, 50.0, 0.0, theta0, 0.0, 7, 5, 0.0)
    for _ in range(n_decisions):
        a = np.int64(integer(rng, 9))
        if run_decision(s, p, cl, cd, psi, a, step, wind, wdata, rng, out) != RUNNING:
            reset_state(s, p, 50.0, 0.0, theta0, 0.0, 7, 5, 0.0)
    return n_decisions


def physics_rate(decisions: int, repeats: int) -> float:
    """Decisions per CPU second of the bare physics (one thread)."""
    cfg = Config()
    a = pack(cfg)
    w = ConstantWind()
    step = get_integrator(cfg.integrator.scheme)
    rng = seed_states(5, 1)[0]
    s = np.zeros(N_STATE)
    args = (a.p, a.cl, a.cd, a.psi)
    _physics_only(s, *args, 20, cfg.initial.theta0_rad, step, w.kernel, w.data, rng)
    return best_rate(
        lambda: _physics_only(
            s, *args, decisions, cfg.initial.theta0_rad, step, w.kernel, w.data, rng
        ),
        repeats,
        "thread",
    )


def env_rate(steps: int) -> tuple[float | None, str | None]:
    """Steps per second of the Gymnasium environment, or (None, reason)."""
    if importlib.util.find_spec("kitetow.env") is None:
        return None, "kitetow.env does not exist yet"
    try:
        import gymnasium

        import kitetow.env as kenv

        env: Any = None
        if hasattr(kenv, "make_env"):
            env = kenv.make_env(Config())
        else:
            for obj in vars(kenv).values():
                if (
                    isinstance(obj, type)
                    and issubclass(obj, gymnasium.Env)
                    and obj is not gymnasium.Env
                ):
                    env = obj(Config())
                    break
        if env is None:
            return None, "no gymnasium.Env found in kitetow.env"
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(50):  # warm-up / compile
            _, _, term, trunc, _ = env.step(int(rng.integers(9)))
            if term or trunc:
                env.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(int(rng.integers(9)))
            if term or trunc:
                env.reset()
        return steps / (time.perf_counter() - t0), None
    except Exception as err:
        return None, f"{type(err).__name__}: {err}"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json", action="store_true", help="print one JSON line (the default output)")
    ap.add_argument("--quick", action="store_true", help="small measurement (CI smoke)")
    ap.add_argument("--n-envs", type=int, default=None, help="environments of the all-core run")
    args = ap.parse_args()
    n_threads = numba.config.NUMBA_NUM_THREADS
    n_envs = args.n_envs if args.n_envs is not None else BATCH_LANES * n_threads
    decisions = 5_000 if args.quick else 100_000
    repeats = 1 if args.quick else 3

    one = trainer_rate(1, 1, decisions, repeats)
    allc = trainer_rate(n_envs, n_threads, decisions, repeats)
    batch1 = trainer_rate(BATCH_LANES, 1, decisions, repeats)
    # a random field of the default Couette flow's shape (32 x 36 points, 21 levels to 50 m,
    # 600 s of frames every 0.2 s, about 0.9 GB as float32)
    field = benchmark_field(32, 36, 21, 100 if args.quick else 3000, uniform_z=True)
    grid = trainer_rate(n_envs, n_threads, decisions, repeats, wind=field)
    phys = physics_rate(decisions, repeats)
    env_sps, env_note = env_rate(2_000 if args.quick else 20_000)
    rate = allc["wall"]
    result = {
        "benchmark": "trainer",
        "decisions_per_s": rate,
        "decisions_per_s_gridded": grid["wall"],
        "paper_scale_hours_gridded": PAPER_BUDGET / grid["wall"] / 3600.0,
        "decisions_per_s_1thread": one["thread_cpu"],
        "decisions_per_s_1thread_wall": one["wall"],
        "cpu_decisions_per_s": allc["process_cpu"],
        "cpu_decisions_per_s_1thread_batch": batch1["process_cpu"],
        "physics_only_decisions_per_s_1thread": phys,
        "physics_fraction": one["thread_cpu"] / phys if phys > 0 else None,
        "env_steps_per_s": env_sps,
        "env_note": env_note,
        "paper_scale_hours": PAPER_BUDGET / rate / 3600.0 if rate > 0 else None,
        "paper_scale_hours_1thread": PAPER_BUDGET / one["thread_cpu"] / 3600.0,
        "target_decisions_per_s": PAPER_BUDGET / 3600.0,
        "n_threads": n_threads,
        "n_envs": n_envs,
        "threading_layer": numba.threading_layer(),
        "load_average_1min": os.getloadavg()[0],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "quick": bool(args.quick),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "machine": platform.machine(),
    }
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
