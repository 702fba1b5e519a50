"""Benchmark: Gymnasium steps per second of ``kitetow/KiteTow-v0`` (one env, random actions).

Steps the environment made by ``gymnasium.make`` (with its default wrappers) on the paper's
problem (350 s episodes, 1 ms semi-implicit Euler, 12 m/s constant wind), with uniformly random
actions drawn beforehand (a random policy crashes after ~120 decisions, so resets are included),
and prints one JSON line:

* ``env_steps_per_s``: Discrete(792) observation, wall clock, best of the repeats;
* ``env_steps_per_s_cpu``: the same from the CPU time of the thread (robust to other processes
  on a shared machine);
* ``box_env_steps_per_s`` / ``box_env_steps_per_s_cpu``: the Box observation with every feature;
* ``kernel_decisions_per_s_cpu``: the compiled step alone (decision + reward + observation, no
  Python), the ceiling of the env;
* ``api_overhead_us``: CPU time per step spent outside the compiled step (Gymnasium wrappers,
  argument checks, the info dict) [us];
* ``vector_env_steps_per_s``: decisions per second of the compiled vector env
  (``gym.make_vec(..., vectorization_mode="vector_entry_point")``, 64 environments, constant
  wind, random actions, autoresets included), wall clock with 2 numba threads, best of the
  repeats; ``vector_env_steps_per_s_cpu`` the same per CPU second of the process and
  ``vector_env_steps_per_s_1thread`` with one thread (CPU time);
* ``vector_env_gridded_steps_per_s``: the same, 2 threads, in a gridded field
  (``_fields.benchmark_field``, 32 x 36 x 21 points, 100 frames: the batch kernel's prefetched
  wind); skipped with ``--no-gridded``;
* ``vector_env_file_steps_per_s``: the same in the gridded wind file of ``--wind-file PATH``
  (e.g. the default Couette flow, ``kitetow wind couette --preset default``), otherwise None.

With ``--task pump`` it measures the pumping task's vector env instead:
``pump_vector_env_steps_per_s``, decisions per second of
``gym.make_vec("kitetow/KitePump-v0", num_envs=64, vectorization_mode="vector_entry_point")``
(the pumping preset: 0.05 s decisions of 50 physics steps, random actions, autoresets
included), wall clock with 2 numba threads, best of the repeats;
``pump_vector_env_steps_per_s_cpu`` per CPU second of the process;
``pump_vector_env_box_steps_per_s`` (``_cpu``) the same with ``action="box"`` (uniformly
random (alpha, psi, reel command) targets).

Usage::

    python benchmarks/env.py --json           # about 40 s (plus compilation on a cold cache)
    python benchmarks/env.py --json --quick   # CI smoke
    python benchmarks/env.py --json --task pump
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from typing import Any

import gymnasium as gym
import numba
import numpy as np

import kitetow
from _fields import benchmark_field
from _timing import best_rate, best_rates
from kitetow.env import BOX_FEATURES, KiteTowEnv


def _steps(env: Any, actions: list[int]) -> int:
    """One pass over ``actions`` (resetting at the end of an episode); returns the steps."""
    step = env.step
    reset = env.reset
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return len(actions)


def env_rate(steps: int, repeats: int, **kwargs: Any) -> dict[str, float]:
    """Best wall and thread-CPU rates of ``gym.make("kitetow/KiteTow-v0", **kwargs)``."""
    env = gym.make("kitetow/KiteTow-v0", **kwargs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 9, size=steps).tolist()
    _steps(env, actions[: min(steps, 2000)])  # warm-up (the first step runs the env checker)
    best = best_rates(lambda: _steps(env, actions), repeats, ("wall", "thread"))
    env.close()
    return {"wall": best["wall"], "cpu": best["thread"]}


def kernel_rate(steps: int, repeats: int) -> float:
    """Thread-CPU decisions per second of the compiled step alone (same actions, no Python)."""
    env = KiteTowEnv()
    env.reset(seed=0)
    call = env._step_call
    args = env._step_args(env._s, env._out, env._wrng)
    act = env._act  # the action buffer the arguments point to
    actions = np.random.default_rng(0).integers(0, 9, size=steps).tolist()

    def run() -> int:
        for a in actions:
            act[0] = a
            if call(*args) != 0:
                env.reset()
        return steps

    return best_rate(run, repeats, "thread")


def vector_rate(
    decisions: int,
    repeats: int,
    threads: int,
    n_envs: int = 64,
    env_id: str = "kitetow/KiteTow-v0",
    **kwargs: Any,
) -> dict[str, float]:
    """Best wall and process-CPU decisions/s of the compiled vector env on random actions."""
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        envs = gym.make_vec(
            env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs
        )
        envs.reset(seed=0)
        n_steps = max(1, decisions // n_envs)
        space = envs.single_action_space
        rng = np.random.default_rng(0)
        if isinstance(space, gym.spaces.Box):  # uniform targets in the bounds
            size = (n_steps, n_envs, *space.shape)
            actions = rng.uniform(space.low, space.high, size=size)
        else:
            n_act = int(space.n)  # type: ignore[attr-defined]
            actions = rng.integers(0, n_act, size=(n_steps, n_envs))
        for a in actions[: min(n_steps, 20)]:  # warm-up
            envs.step(a)

        def run() -> int:
            for a in actions:
                envs.step(a)
            return n_steps * n_envs

        best = best_rates(run, repeats, ("wall", "process"))
    finally:
        numba.set_num_threads(before)
    return {"wall": best["wall"], "cpu": best["process"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON line (default: a table)")
    ap.add_argument("--quick", action="store_true", help="few steps (CI smoke)")
    ap.add_argument("--steps", type=int, default=None, help="steps per repeat")
    ap.add_argument("--repeats", type=int, default=None, help="repeats (best is kept)")
    ap.add_argument("--no-gridded", action="store_true", help="skip the gridded-wind vector run")
    ap.add_argument("--task", choices=("tow", "pump"), default="tow", help="which task's envs")
    ap.add_argument("--wind-file", default=None, help="also a gridded wind file (NetCDF) [path]")
    args = ap.parse_args(argv)
    steps = args.steps or (2_000 if args.quick else 20_000)
    repeats = args.repeats or (1 if args.quick else 3)
    if args.task == "pump":
        return _pump(steps, repeats, args.json)

    disc = env_rate(steps, repeats)
    box = env_rate(steps, repeats, observation="box", features=tuple(BOX_FEATURES))
    kern = kernel_rate(steps, repeats)
    vec_decisions = 5 * steps
    vec2 = vector_rate(vec_decisions, repeats, threads=2)
    vec1 = vector_rate(vec_decisions, repeats, threads=1)
    grid = None
    if not args.no_gridded:
        field = benchmark_field(32, 36, 21, 100, uniform_z=True)
        grid = vector_rate(vec_decisions // 2, repeats, threads=2, wind=field)
    from_file = None
    if args.wind_file is not None:
        from kitetow.config import parse_config
        from kitetow.wind import make_wind

        wcfg = parse_config({"wind": {"kind": "gridded", "path": args.wind_file}}).wind
        from_file = vector_rate(vec_decisions // 2, repeats, threads=2, wind=make_wind(wcfg))
    result = {
        "env_steps_per_s": round(disc["wall"]),
        "env_steps_per_s_cpu": round(disc["cpu"]),
        "box_env_steps_per_s": round(box["wall"]),
        "box_env_steps_per_s_cpu": round(box["cpu"]),
        "kernel_decisions_per_s_cpu": round(kern),
        "api_overhead_us": round(1e6 / disc["cpu"] - 1e6 / kern, 2) if kern > 0 else None,
        "vector_env_steps_per_s": round(vec2["wall"]),
        "vector_env_steps_per_s_cpu": round(vec2["cpu"]),
        "vector_env_steps_per_s_1thread": round(vec1["cpu"]),
        "vector_env_gridded_steps_per_s": round(grid["wall"]) if grid else None,
        "vector_env_file_steps_per_s": round(from_file["wall"]) if from_file else None,
        "wind_file": args.wind_file,
        "vector_n_envs": 64,
        "steps": steps,
        "repeats": repeats,
        "kitetow": kitetow.__version__,
        "gymnasium": gym.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
        "cpu": platform.processor() or platform.machine(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "n_cpus": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:28s} {v}")
    return 0


def _versions() -> dict[str, Any]:
    return {
        "kitetow": kitetow.__version__,
        "gymnasium": gym.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
        "cpu": platform.processor() or platform.machine(),
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "n_cpus": os.cpu_count(),
    }


def _pump(steps: int, repeats: int, as_json: bool) -> int:
    """The pumping task's vector env (module docstring)."""
    from kitetow.pump_baseline import pump_preset

    rate = vector_rate(
        steps, repeats, threads=2, env_id="kitetow/KitePump-v0", config=pump_preset()
    )
    box = vector_rate(
        steps, repeats, threads=2, env_id="kitetow/KitePump-v0", config=pump_preset(),
        action="box",
    )  # fmt: skip
    result = {
        "pump_vector_env_steps_per_s": round(rate["wall"]),
        "pump_vector_env_steps_per_s_cpu": round(rate["cpu"]),
        "pump_vector_env_box_steps_per_s": round(box["wall"]),
        "pump_vector_env_box_steps_per_s_cpu": round(box["cpu"]),
        "vector_n_envs": 64,
        "decisions": steps,
        "repeats": repeats,
        **_versions(),
    }
    if as_json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
