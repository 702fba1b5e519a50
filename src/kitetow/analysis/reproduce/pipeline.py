"""The steps of a reproduction and their order: wind -> train -> select -> evaluate -> analyse
and figures -> report (:func:`reproduce`); :func:`analyze` is the part after training, also
run on its own by ``kitetow analyze``.

Re-running the same command continues an interrupted run: training resumes from its last
checkpoint and finished evaluations are reused (each step checks that its inputs are the same).
"""

from __future__ import annotations

import json
import math
import shlex
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

from kitetow._run_files import CHECKPOINT_FILE, CONFIG_FILE, STATUS_FILE
from kitetow.analysis.reproduce.figures import make_figures
from kitetow.analysis.reproduce.numbers import run_numbers, write_json
from kitetow.analysis.reproduce.progress import Reporter
from kitetow.analysis.reproduce.prose import report_blocks
from kitetow.analysis.reproduce.scale import (
    POLICY_ORDER,
    SCALES,
    WIND_CHOICES,
    ReproduceError,
    Scale,
    scale_config,
)
from kitetow.config import Config, dump_config, load_config


# ----------------------------------------------------------------------------- wind
def wind_section(choice: str, scale: Scale, progress: bool = True) -> dict[str, Any]:
    """The ``[wind]`` section for ``choice``; generated winds are made (or found in the cache)."""
    if choice == "constant":
        return {"kind": "constant", "velocity": [12.0, 0.0, 0.0]}
    if choice == "linear":
        return {"kind": "linear"}
    if choice == "lognoise":
        return {"kind": "lognoise"}
    if choice == "synthetic":
        from kitetow.config.wind import SyntheticParams

        params = SyntheticParams.preset(scale.synthetic_preset)
        return {"kind": "synthetic", "params": params.model_dump(mode="json"),
                "random_time_offset": scale.protocol == "random"}  # fmt: skip
    if choice == "couette":
        path = couette_file(scale.couette_preset, progress)
        return {"kind": "gridded", "path": str(path),
                "random_time_offset": scale.protocol == "random"}  # fmt: skip
    raise ReproduceError(f"--wind {choice!r}: valid: {', '.join(WIND_CHOICES)}")


def couette_file(preset: str, progress: bool = True) -> Path:
    """The Couette flow of ``preset``: from the cache, or generated on 2 MPI ranks (Dedalus)."""
    import importlib.util
    import shutil

    from kitetow.wind import couette
    from kitetow.wind.cache import cached_path

    params = couette.couette_params(preset)
    target = cached_path(couette.KIND, params.to_dict())
    if target.exists():
        return target
    if importlib.util.find_spec("dedalus") is None:
        raise ReproduceError(
            f"--wind couette: no cached flow ({target}) and {couette.INSTALL_HINT}"
        )
    if shutil.which("mpirun") or shutil.which("mpiexec"):
        return couette.launch_mpi(params, 2, progress=progress)
    return couette.generate_couette(params, progress=progress)


# ----------------------------------------------------------------------------- pipeline
def reproduce(
    out: str | Path,
    scale: str = "quick",
    wind: str | None = None,
    *,
    seed: int = 0,
    n_envs: int | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    animation: bool = True,
    flight_dt: float | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run the whole pipeline into ``out`` and return the results (also ``results.json``).

    ``n_envs`` replaces the scale's number of environments sharing the Q table (for example
    32 to run the paper's budget in a wind the batch kernel vectorises, about 6x faster than
    the paper's single environment on 2 cores).
    ``animation`` writes ``figures/flight.gif``; ``flight_dt`` is the sampling interval [s] of
    the re-flown test episode behind the flight figures and the animation
    (:func:`kitetow.rl.evaluate.flight_episode`; default 0.025 s).

    Every argument is checked before anything is computed or written. ``out`` is new, empty,
    or an earlier reproduction with the same settings (which is continued); a folder holding
    other files is refused unless ``overwrite``.

    Raises
    ------
    ReproduceError
        Unknown scale or wind, a missing optional extra, or an output folder holding a
        reproduction with other settings.
    KeyboardInterrupt
        Ctrl-C during an evaluation (the files written so far are kept; re-run to continue).
    """
    from kitetow.runs import check_output_dir

    if scale not in SCALES:
        raise ReproduceError(f"--scale {scale!r}: valid: {', '.join(SCALES)}")
    sc = SCALES[scale]
    choice = wind or sc.wind
    if choice not in WIND_CHOICES:
        raise ReproduceError(f"--wind {choice!r}: valid: {', '.join(WIND_CHOICES)}")
    if seed < 0:
        raise ReproduceError(f"--seed {seed}: expected an integer >= 0")
    if n_envs is not None and n_envs < 1:
        raise ReproduceError(f"--n-envs {n_envs}: expected an integer >= 1")
    if flight_dt is not None and not (math.isfinite(flight_dt) and flight_dt > 0):
        raise ReproduceError(f"--flight-dt {flight_dt}: expected a finite number > 0 [s]")
    out = Path(out)
    if not (out / CONFIG_FILE).is_file():  # not an earlier reproduction: new or empty
        check_output_dir(out, "--out", overwrite=overwrite)
    rep = Reporter(progress, log)
    t_start = time.perf_counter()
    with rep.step(f"wind: {choice}"):
        wind_sec = wind_section(choice, sc, progress)
        sc = sc.for_wind(wind_sec["kind"], n_envs)
        cfg = scale_config(sc, wind_sec, seed)
        from kitetow.wind import make_wind

        source = make_wind(cfg.wind)
    run_dir = out / "run"
    cfg_path = out / CONFIG_FILE
    if cfg_path.exists() and dump_config(load_config(cfg_path)) != dump_config(cfg):
        raise ReproduceError(
            f"{out}: holds a reproduction with other settings ({cfg_path}); use another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    dump_config(cfg, cfg_path)
    with rep.step(f"train: {sc.budget:.3g} decisions, {sc.n_envs} environment(s)"):
        command = reproduce_command(out, scale, wind, seed, n_envs)
        status = _train(run_dir, cfg, sc, source, command, progress, rep)
        if status != "complete":
            return {"status": status, "run_dir": str(run_dir)}
    selection = _select(run_dir, cfg, sc, source, rep) if sc.select_snapshots else None
    results = analyze(
        run_dir, out, protocol=sc.protocol, every=sc.every, wind=source, reporter=rep,
        extra={"scale": scale, "wind": choice, "scale_settings": asdict(sc),
               "selection": selection}, write=False, animation=animation, flight_dt=flight_dt,
    )  # fmt: skip
    results["timings_s"] = {k: round(v, 2) for k, v in rep.timings.items()}
    results["wall_time_s"] = round(time.perf_counter() - t_start, 1)
    write_outputs(results, out, rep)
    return results


def _train(
    run_dir: Path,
    cfg: Config,
    sc: Scale,
    source: Any,
    command: list[str],
    progress: bool,
    rep: Reporter,
) -> str:
    """Train the run in ``run_dir`` unless it is complete: create it (``command`` is the one
    that continues it) or resume it from its checkpoint; returns the run's status."""
    from kitetow.runs import create_run, train_run

    status_path = run_dir / STATUS_FILE
    if status_path.exists() and json.loads(status_path.read_text()).get("status") == "complete":
        return "complete"
    resume = (run_dir / CHECKPOINT_FILE).exists()
    if not resume and not (run_dir / CONFIG_FILE).exists():
        create_run(cfg, run_dir, command=command)
    if progress:
        rep.say("loading the kernels (compiled on the first run after an install, ~30 s) ...")
    trainer = None
    if sc.select_snapshots:
        from kitetow.analysis.evaluation import SNAPSHOT_DIR, SnapshotTrainer

        trainer = SnapshotTrainer(
            cfg,
            source,
            run_dir / SNAPSHOT_DIR,
            sc.budget // 2,
            max(round(sc.budget * sc.snapshot_every), 1),
        )
    res = train_run(
        run_dir, resume=resume, progress=progress, trainer=trainer, wind=source,
        log=rep.say, resume_command=shlex.join(command),
    )  # fmt: skip
    return res.status


def _select(run_dir: Path, cfg: Config, sc: Scale, source: Any, rep: Reporter) -> dict[str, Any]:
    """The snapshot selection of the learned policy (kept in ``run_dir``; made unless an
    earlier run of the same reproduction made it)."""
    from kitetow.analysis.evaluation import (
        SELECTED_Q,
        SELECTION_JSON,
        EvalSettings,
        select_snapshot,
    )

    # seeds: test episodes seed + 1, validation seed + 2, second round seed + 3
    val = EvalSettings.from_config(
        cfg, sc.validation_episodes, sc.eval_duration, cfg.seed + 2, sc.protocol, 8
    )
    final_val = EvalSettings.from_config(
        cfg, sc.finalist_episodes, sc.eval_duration, cfg.seed + 3, sc.protocol, 8
    )
    sel_json = run_dir / SELECTION_JSON
    if (run_dir / SELECTED_Q).exists() and sel_json.exists():
        return json.loads(sel_json.read_text())
    with rep.step(
        f"select: greedy snapshots on {val.episodes} validation episodes"
    ), rep.bars() as factory:  # fmt: skip
        return select_snapshot(
            run_dir,
            val,
            finalists=sc.finalists if sc.finalist_episodes else 0,
            final_settings=final_val,
            wind=source,
            progress_factory=factory,
            log=rep.say,
        )


def reproduce_command(
    out: str | Path, scale: str, wind: str | None, seed: int, n_envs: int | None = None
) -> list[str]:
    """The ``kitetow reproduce`` command line that makes (and continues) this reproduction."""
    cmd = ["kitetow", "reproduce", "--scale", scale, "--out", str(out)]
    if wind is not None:
        cmd += ["--wind", wind]
    if seed != 0:
        cmd += ["--seed", str(seed)]
    if n_envs is not None:
        cmd += ["--n-envs", str(n_envs)]
    return cmd


def write_outputs(results: dict[str, Any], out: Path, rep: Any = None) -> tuple[Path, Path]:
    """Write ``results.json``, ``report.md`` and ``report.html`` into ``out``."""
    from kitetow.analysis.report import write_report

    blocks = report_blocks(results, results.get("figures", {}), out)
    md, ht = write_report(blocks, out, "kitetow: reproduction of Orzan et al.")
    write_json(out / "results.json", results)
    if rep is not None:
        rep.say(f"report: {md} and {ht}")
    return md, ht


def analyze(
    run_dir: str | Path,
    out: str | Path,
    *,
    episodes: int | None = None,
    duration: float | None = None,
    protocol: Literal["random", "paper"] = "random",
    every: int = 2,
    seed: int | None = None,
    wind: Any = None,
    reporter: Any = None,
    extra: dict[str, Any] | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    write: bool = True,
    animation: bool = True,
    flight_dt: float | None = None,
) -> dict[str, Any]:
    """Evaluate a trained run (learned, distilled, mixed, baselines), make the figures (and,
    with ``animation``, ``figures/flight.gif``; the flight is re-flown sampled every
    ``flight_dt`` seconds) and the report in ``out``; returns the results (also
    ``out/results.json``)."""
    from kitetow.analysis.evaluation import EvalSettings, evaluate_run
    from kitetow.runs import load_run_config

    rep = reporter if reporter is not None else Reporter(progress, log)
    run_dir = Path(run_dir)
    out = Path(out)
    cfg = load_run_config(run_dir)
    settings = EvalSettings.from_config(cfg, episodes, duration, seed, protocol, every)
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(cfg.wind)
    with rep.step(
        f"evaluate: {settings.episodes} x {settings.duration:g} s test episodes per policy"
    ), rep.bars() as factory:  # fmt: skip
        evals = evaluate_run(
            run_dir, POLICY_ORDER, settings, wind=wind, progress_factory=factory, log=rep.say
        )
    with rep.step("analysis and figures"):
        results: dict[str, Any] = dict(run_numbers(run_dir, cfg, evals, settings))
        results.update(extra or {})
        results["figures"] = make_figures(
            run_dir, out / "figures", cfg, evals, results, wind, animation=animation,
            flight_dt=flight_dt,
        )  # fmt: skip
    if write:
        write_outputs(results, out, rep)
    return results
