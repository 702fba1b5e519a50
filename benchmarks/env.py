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
  argument checks, the info dict) [us].

Usage::

    python benchmarks/env.py --json           # about 20 s
    python benchmarks/env.py --json --quick   # CI smoke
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
    args = list(env._step_args(env._s, env._out, env._wrng))
    actions = np.random.default_rng(0).integers(0, 9, size=steps).tolist()

    def run() -> int:
        for a in actions:
            args[6] = a
            if call(*args) != 0:
                env.reset()
        return steps

    return best_rate(run, repeats, "thread")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON line (default: a table)")
    ap.add_argument("--quick", action="store_true", help="few steps (CI smoke)")
    ap.add_argument("--steps", type=int, default=None, help="steps per repeat")
    ap.add_argument("--repeats", type=int, default=None, help="repeats (best is kept)")
    args = ap.parse_args(argv)
    steps = args.steps or (2_000 if args.quick else 20_000)
    repeats = args.repeats or (1 if args.quick else 3)

    disc = env_rate(steps, repeats)
    box = env_rate(steps, repeats, observation="box", features=tuple(BOX_FEATURES))
    kern = kernel_rate(steps, repeats)
    result = {
        "env_steps_per_s": round(disc["wall"]),
        "env_steps_per_s_cpu": round(disc["cpu"]),
        "box_env_steps_per_s": round(box["wall"]),
        "box_env_steps_per_s_cpu": round(box["cpu"]),
        "kernel_decisions_per_s_cpu": round(kern),
        "api_overhead_us": round(1e6 / disc["cpu"] - 1e6 / kern, 2) if kern > 0 else None,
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


if __name__ == "__main__":
    sys.exit(main())
