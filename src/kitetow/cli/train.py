"""``kitetow train``: tabular SARSA training in a run directory (logic in :mod:`kitetow.runs`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow.config import load_config

console = Console(stderr=True)


def train_cmd(
    config: Annotated[
        Path | None, typer.Option("--config", "-c", help="TOML configuration of the run")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="run directory to create (default runs/STEM-TIME)"),
    ] = None,
    resume: Annotated[
        Path | None, typer.Option("--resume", help="continue the run in this directory")
    ] = None,
    greedy_episodes: Annotated[
        int,
        typer.Option(
            help="after training, roll out the greedy policy for this many evaluation episodes "
            "(evaluate.duration long, random initial controls; 0 = none) [-]"
        ),
    ] = 0,
    progress: Annotated[bool, typer.Option(help="show the progress bar")] = True,
) -> None:
    """Train SARSA to the end of train.budget_decisions, with atomic checkpoints.

    Ctrl-C or SIGTERM writes a checkpoint and stops (exit code 130); continue with --resume DIR.
    """
    from kitetow.cli._errors import check_number, fail, printer
    from kitetow.runs import (
        check_run_dir,
        check_run_inputs,
        create_run,
        default_run_dir,
        discard_unstarted_run,
        greedy_evaluation,
        train_run,
    )

    if (config is None) == (resume is None):
        fail("give exactly one of --config FILE or --resume DIR")
    if resume is not None and out is not None:
        fail("--out cannot be used with --resume")
    check_number("--greedy-episodes", greedy_episodes, ge=0)
    trainer = None
    existed = True
    if resume is not None:
        run_dir = resume
    else:
        assert config is not None
        cfg = load_config(config, resolve_paths=True)
        run_dir = out if out is not None else default_run_dir(config)
        existed = run_dir.exists()
        check_run_dir(run_dir, "--out")
        trainer = check_run_inputs(cfg)
    try:
        if resume is None:
            create_run(cfg, run_dir, command=["kitetow", *sys.argv[1:]])
            console.print(f"run directory: {run_dir}", markup=False, highlight=False)
        console.print("loading the kernels (compiled on the first run after an install, ~15 s) ...")
        result = train_run(
            run_dir, resume=resume is not None, progress=progress, log=printer(console),
            trainer=trainer,
        )  # fmt: skip
    except Exception:
        if resume is None:  # nothing to continue: leave no half-made run behind
            discard_unstarted_run(run_dir, keep_dir=existed)
        raise
    console.print(
        f"{result.status}: {result.episodes} episodes, {result.decisions} decisions in "
        f"{result.wall_time:.0f} s -> {run_dir}",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    if result.status != "complete":
        raise typer.Exit(result.exit_code)
    if greedy_episodes > 0:
        g = greedy_evaluation(run_dir, greedy_episodes)
        console.print(
            f"greedy: {g['episodes']} x {g['duration_s']:.0f} s, distance mean "
            f"{g['distance_mean_m']:.0f} m (min {g['distance_min_m']:.0f}, max "
            f"{g['distance_max_m']:.0f}), crashes {100 * g['crash_fraction']:.0f}%"
        )


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``train`` command to the CLI."""
    app.command("train")(train_cmd)
