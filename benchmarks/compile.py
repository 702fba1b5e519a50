"""Cold-start cost: how long the kernels take to compile, per kernel and per specialisation.

    python benchmarks/compile.py [--json] [--cases NAME,NAME,...] [--top N]

Every case runs in a fresh Python process with an empty kernel cache (``KITETOW_CACHE`` set to
a new temporary directory), so it pays exactly what a user's first call pays. A case calls one
public entry point the way the commands do (a tiny ``Trainer.run_chunk``, an ``evaluate``, a
Gymnasium ``step``) for one integrator and one wind, and reports:

* ``first_s``: wall time of the first call (compilation of everything it needs, plus the run),
* ``warm_s``: the same call again in the same process (the run alone), so
  ``compile_s = first_s - warm_s`` is the compilation,
* ``first_cpu_s``: the CPU time of the process during that first call (compilation is
  single-threaded, so on a busy machine this is the figure that still compares),
* ``kernels``: every function compiled by that call with its own compile time, exclusive of
  the callees it compiled (numba's ``numba:compile`` events).

Two end-to-end figures come from the command line itself: ``train_cli_cold_s`` (``kitetow train``
of 2000 decisions with an empty cache: import, compilation, run, run directory; and
``train_cli_cold_cpu_s``, the CPU time of that process) and ``train_cli_warm_s`` (the same
with the cache it left). JSON keys (kept stable): ``train_cli_cold_s``, ``train_cli_cold_cpu_s``,
``train_cli_warm_s``, ``max_compile_s``, ``cases`` (name -> figures).
Run it on an idle machine; the compile times are single-threaded Python and LLVM work.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: name -> (what is called, integrator, wind kind, K environments)
CASES: dict[str, tuple[str, str, str, int]] = {
    "train_sie_constant_k1": ("train", "semi_implicit_euler", "constant", 1),
    "train_sie_linear_k32": ("train", "semi_implicit_euler", "linear", 32),
    "train_sie_lognoise_k2": ("train", "semi_implicit_euler", "lognoise", 2),
    "train_sie_gridded_k2": ("train", "semi_implicit_euler", "gridded", 2),
    "train_sie_gridded_k32": ("train", "semi_implicit_euler", "gridded", 32),
    "train_rk4_lognoise_k1": ("train", "rk4", "lognoise", 1),
    "evaluate_sie_constant": ("evaluate", "semi_implicit_euler", "constant", 1),
    "env_sie_constant": ("env", "semi_implicit_euler", "constant", 1),
    "vector_env_sie_constant_k64": ("vector_env", "semi_implicit_euler", "constant", 64),
}

# The code one case runs in its own process: argv = what, integrator, wind, K.
_CASE_CODE = r"""
import json, sys, time
import numpy as np
from numba.core import event

what, scheme, wind_kind, k_env = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])


class Recorder(event.Listener):
    # compile time per function, exclusive of the callees it compiled (numba:compile events)

    def __init__(self):
        self.stack, self.own = [], {}

    def on_start(self, ev):
        self.stack.append([time.perf_counter(), 0.0])

    def on_end(self, ev):
        t0, children = self.stack.pop()
        t = time.perf_counter() - t0
        if self.stack:
            self.stack[-1][1] += t
        name = ev.data["dispatcher"].py_func.__qualname__
        self.own[name] = self.own.get(name, 0.0) + t - children


t0 = time.perf_counter()
from kitetow.config import parse_config
from kitetow.wind import make_wind
import_s = time.perf_counter() - t0


def wind_source(cfg):
    if wind_kind != "gridded":
        return make_wind(cfg.wind)
    from kitetow.wind.gridded import GriddedWind

    rng = np.random.default_rng(0)
    frames = 12.0 + rng.standard_normal((8, 21, 36, 32, 3)).astype(np.float32)
    return GriddedWind(frames, np.linspace(0.0, 50.0, 21), x0=0.0, dx=10.0, y0=0.0, dy=5.0,
                       dt_frame=2.0, time_interpolation="hold")


raw = {"integrator": {"scheme": scheme}, "train": {"budget_decisions": 4000, "n_envs": k_env}}
if wind_kind in ("constant", "linear", "log", "lognoise"):
    raw["wind"] = {"kind": wind_kind}
cfg = parse_config(raw)
wind = wind_source(cfg)

if what == "train":
    from kitetow.rl.trainer import Trainer

    tr = Trainer(cfg, wind=wind)

    def call():
        tr.run_chunk(tr.init_state(), max_episodes=1, max_decisions=200)
elif what == "evaluate":
    from kitetow.rl.evaluate import Policy, evaluate

    def call():
        evaluate(cfg, Policy.random(), n_episodes=2, duration=5.0, wind=wind)
elif what == "vector_env":
    import gymnasium as gym
    import kitetow.env  # noqa: F401 (registers the environment)

    def call():
        env = gym.make_vec("kitetow/KiteTow-v0", num_envs=k_env,
                           vectorization_mode="vector_entry_point", config=cfg, wind=wind)
        env.reset(seed=0)
        for _ in range(20):
            env.step(np.full(k_env, 4))
else:
    import gymnasium as gym
    import kitetow.env  # noqa: F401 (registers the environment)

    def call():
        env = gym.make("kitetow/KiteTow-v0", config=cfg, wind=wind)
        env.reset(seed=0)
        for _ in range(20):
            env.step(4)

rec = Recorder()
event.register("numba:compile", rec)
t1, c1 = time.perf_counter(), time.process_time()
call()
first, first_cpu = time.perf_counter() - t1, time.process_time() - c1
event.unregister("numba:compile", rec)
t2 = time.perf_counter()
call()
warm = time.perf_counter() - t2
print(json.dumps({"import_s": import_s, "first_s": first, "first_cpu_s": first_cpu, "warm_s": warm,
                  "compile_s": max(first - warm, 0.0), "kernels": rec.own}))
"""


def _empty_cache_env(tmp: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env["KITETOW_CACHE"] = tmp
    env.setdefault("MPLBACKEND", "Agg")
    return env


def run_case(name: str) -> dict[str, Any]:
    """One case in a fresh process with an empty kernel cache."""
    what, scheme, wind, k = CASES[name]
    with tempfile.TemporaryDirectory(prefix="kitetow-compile-") as tmp:
        res = subprocess.run(
            [sys.executable, "-c", _CASE_CODE, what, scheme, wind, str(k)],
            env=_empty_cache_env(tmp), capture_output=True, text=True, check=False,
        )  # fmt: skip
    if res.returncode != 0:
        raise RuntimeError(f"case {name} failed:\n{res.stderr[-3000:]}")
    out: dict[str, Any] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def train_cli() -> tuple[float, float, float]:
    """Wall time of ``kitetow train`` of 2000 decisions with an empty cache, its CPU time, and the
    wall time of the same command warm."""
    exe = Path(sys.executable).with_name("kitetow")
    with tempfile.TemporaryDirectory(prefix="kitetow-compile-") as tmp:
        cfg = Path(tmp) / "tiny.toml"
        cfg.write_text("[train]\nbudget_decisions = 2000\n")
        env = _empty_cache_env(str(Path(tmp) / "cache"))
        times, cpu = [], []
        for run in ("cold", "warm"):
            t0, r0 = time.perf_counter(), os.times()
            subprocess.run(
                [str(exe), "train", "-c", str(cfg), "-o", str(Path(tmp) / run), "--no-progress"],
                env=env, check=True, capture_output=True,
            )  # fmt: skip
            times.append(time.perf_counter() - t0)
            r1 = os.times()
            cpu.append(
                r1.children_user - r0.children_user + r1.children_system - r0.children_system
            )
    return times[0], cpu[0], times[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--top", type=int, default=4, help="kernels listed per case (text)")
    args = parser.parse_args()
    names = [c for c in args.cases.split(",") if c]
    unknown = [c for c in names if c not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; valid: {', '.join(CASES)}")
    cold, cold_cpu, warm = train_cli()
    cases = {name: run_case(name) for name in names}
    result = {
        "train_cli_cold_s": cold,
        "train_cli_cold_cpu_s": cold_cpu,
        "train_cli_warm_s": warm,
        "max_compile_s": max(c["compile_s"] for c in cases.values()),
        "cases": cases,
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus",
        "load_average_1min": os.getloadavg()[0],
    }
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"kitetow train (2000 decisions): {cold:.1f} s empty cache ({cold_cpu:.1f} s CPU), "
        f"{warm:.1f} s warm"
    )
    for name, c in cases.items():
        top = sorted(c["kernels"].items(), key=lambda kv: -kv[1])[: args.top]
        kern = ", ".join(f"{k} {v:.1f}" for k, v in top)
        print(
            f"{name:24s} compile {c['compile_s']:5.1f} s  (first call {c['first_cpu_s']:.1f} s CPU,"
            f" run {c['warm_s']:.2f} s)  {kern}"
        )


if __name__ == "__main__":
    main()
