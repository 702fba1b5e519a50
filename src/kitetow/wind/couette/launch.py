"""Running the Couette generator on several MPI ranks, and its module entry point.

:func:`launch_mpi` runs ``python -m kitetow.wind.couette`` under ``mpirun`` and waits for it;
:func:`main` is that entry point (generate a preset or a parameter file, or time the solver).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from kitetow.wind.cache import cached_path, param_digest
from kitetow.wind.couette.errors import CouetteError
from kitetow.wind.couette.output import existing_ok
from kitetow.wind.couette.params import KIND, PRESETS, CouetteParams, describe
from kitetow.wind.couette.run import generate_couette
from kitetow.wind.couette.solver import (
    INSTALL_HINT,
    STEPPERS,
    benchmark_generation,
    benchmark_line,
    mpi_comm,
)

_DESCRIPTION = (
    "Turbulent plane Couette flow computed with Dedalus 3: the paper's wind, regenerated."
)


def launch_mpi(
    params: CouetteParams,
    nprocs: int,
    out: Path | None = None,
    *,
    progress: bool = True,
    resume: bool = True,
) -> Path:
    """Run :func:`generate_couette` on ``nprocs`` MPI ranks (``mpirun``) and wait for it.

    The parameters go through a JSON file; the result is the same file as a serial run would
    write. Adds ``--allow-run-as-root`` when running as root (Open MPI refuses otherwise).
    """
    import subprocess
    import tempfile

    pdict = params.to_dict()
    target = Path(out) if out is not None else cached_path(KIND, pdict)
    if existing_ok(target, param_digest(pdict)):
        return target
    with tempfile.TemporaryDirectory() as td:
        pfile = Path(td) / "params.json"
        pfile.write_text(json.dumps(pdict))
        cmd = _mpirun_cmd(nprocs, ["--params", str(pfile), "--out", str(target)])
        if not progress:
            cmd.append("--no-progress")
        if not resume:
            cmd.append("--no-resume")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        res = subprocess.run(cmd, env=env, check=False)
    if res.returncode != 0 or not target.exists():
        raise CouetteError(
            f"mpirun -np {nprocs} generation failed (exit {res.returncode}); {describe(params)}"
        )
    return target


def _mpirun_cmd(nprocs: int, args: list[str]) -> list[str]:
    """``mpirun -np N python -m kitetow.wind.couette ARGS`` (``--allow-run-as-root`` as root)."""
    mpirun = shutil.which("mpirun") or shutil.which("mpiexec")
    if mpirun is None:
        raise CouetteError(f"nprocs = {nprocs}: mpirun not found; {INSTALL_HINT}")
    cmd = [mpirun]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return [*cmd, "-np", str(nprocs), sys.executable, "-m", "kitetow.wind.couette", *args]


def launch_benchmark(preset: str, sim_seconds: float, nprocs: int, batched: bool = True) -> float:
    """:func:`~kitetow.wind.couette.solver.benchmark_generation` on ``nprocs`` MPI ranks.

    Returns wall seconds per simulated second [s/s]; :class:`CouetteError` with the ranks'
    output if the run fails."""
    import re
    import subprocess

    args = ["--preset", preset, "--benchmark", repr(float(sim_seconds))]
    args += ["--stepper", STEPPERS[0] if batched else STEPPERS[1]]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run(
        _mpirun_cmd(nprocs, args), env=env, check=False, capture_output=True, text=True
    )
    m = re.search(r": ([0-9.eE+-]+) wall s per simulated s", res.stdout)
    if res.returncode != 0 or m is None:
        tail = (res.stdout + res.stderr).strip().splitlines()[-5:]
        raise CouetteError(
            f"mpirun -np {nprocs} benchmark of preset {preset!r} failed (exit "
            f"{res.returncode}): " + " | ".join(tail)
        )
    return float(m.group(1))


def main(argv: list[str] | None = None) -> int:
    """``python -m kitetow.wind.couette [--preset NAME | --params FILE] [--out F] ...``."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m kitetow.wind.couette", description=_DESCRIPTION)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("--params", type=Path, help="JSON file of CouetteParams (overrides --preset)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-resume", action="store_true")
    ap.add_argument("--benchmark", type=float, default=None, metavar="SIM_SECONDS")
    ap.add_argument(
        "--stepper",
        choices=STEPPERS,
        default=STEPPERS[0],
        help="with --benchmark: kitetow's batched SBDF2 or Dedalus's own loop",
    )
    a = ap.parse_args(argv)
    if a.benchmark is not None:
        cost = benchmark_generation(a.preset, a.benchmark, batched=a.stepper == STEPPERS[0])
        if mpi_comm().rank == 0:
            print(benchmark_line(a.preset, a.stepper, cost, mpi_comm().size))
        return 0
    if a.params is not None:
        params = CouetteParams.model_validate(json.loads(a.params.read_text()))
    else:
        params = PRESETS[a.preset]
    path = generate_couette(params, a.out, progress=not a.no_progress, resume=not a.no_resume)
    if mpi_comm().rank == 0:
        print(path)
    return 0
