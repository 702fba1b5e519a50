"""``kitetow pump train | evaluate``: SARSA on the pumping ground station (logic in
:mod:`kitetow.analysis.pump`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console(stderr=True)
pump_app = typer.Typer(
    rich_markup_mode="markdown",
    help="Pumping ground station: SARSA training and evaluation against the hand-written "
    "controllers.",
    no_args_is_help=True,
)


def _default_out() -> Path:
    import datetime as _dt

    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"pump-{stamp}"


@pump_app.command("train")
def train_cmd(
    config: Annotated[
        Path | None,
        typer.Option(
            "--config", "-c", help="TOML configuration (default: the pumping preset pump.toml)"
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="run directory to create (default runs/pump-TIME)"),
    ] = None,
    resume: Annotated[
        Path | None, typer.Option("--resume", help="continue the run in this directory")
    ] = None,
    budget: Annotated[
        int | None, typer.Option(help="override train.budget_decisions [decisions]")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="override the seed")] = None,
    chunk_episodes: Annotated[
        int, typer.Option(help="episodes between checkpoints (does not change results) [-]")
    ] = 100,
    evaluate: Annotated[
        bool, typer.Option(help="evaluate and draw the figures after training")
    ] = True,
    progress: Annotated[bool, typer.Option(help="show the progress bar")] = True,
) -> None:
    """Train tabular SARSA to the end of train.budget_decisions, with checkpoints; then the
    evaluation (kitetow pump evaluate). Ctrl-C stops after the current chunk (exit code 130);
    continue with --resume DIR."""
    from kitetow.analysis.pump import evaluate_pump, train_pump
    from kitetow.cli._errors import check_number, fail, printer
    from kitetow.config import load_config
    from kitetow.pump_baseline import pump_preset

    if config is not None and resume is not None:
        fail("give at most one of --config FILE or --resume DIR")
    if resume is not None and (out is not None or budget is not None or seed is not None):
        fail("--out, --budget and --seed cannot be used with --resume")
    check_number("--chunk-episodes", chunk_episodes, ge=1)
    if budget is not None:
        check_number("--budget", budget, ge=1)
    say = printer(console)
    if resume is not None:
        run_dir = resume
        cfg = None
    else:
        cfg = load_config(config, resolve_paths=True) if config is not None else pump_preset()
        if budget is not None:
            cfg = cfg.replace(train={**cfg.train.model_dump(), "budget_decisions": budget})
        if seed is not None:
            data = cfg.model_dump()
            data["seed"] = seed
            cfg = type(cfg).model_validate(data)
        run_dir = out if out is not None else _default_out()
        say(f"run directory: {run_dir} ({' '.join(['kitetow', *sys.argv[1:]])})")
    say("loading the kernels (compiled on the first run after an install, ~30 s) ...")
    status, _state = train_pump(
        run_dir, cfg, resume=resume is not None, chunk_episodes=chunk_episodes,
        progress=progress, log=say,
    )  # fmt: skip
    if status != "complete":
        raise typer.Exit(130)
    if evaluate:
        evaluate_pump(run_dir, log=say)
        say(f"results, learning curve and cycle figures -> {run_dir}")


@pump_app.command("evaluate")
def evaluate_cmd(
    run_dir: Annotated[Path, typer.Argument(help="a pumping run directory")],
    seed: Annotated[int, typer.Option(help="seed of the evaluation episodes")] = 0,
    duration: Annotated[
        float | None,
        typer.Option(help="length of the evaluation episodes (default pump.duration) [s]"),
    ] = None,
    episodes: Annotated[
        int,
        typer.Option(
            help="also fly the policy and the feedback controller on the episodes of seeds "
            "--seed .. --seed + N - 1 and summarise them (over_episodes) [-]"
        ),
    ] = 1,
) -> None:
    """Fly the learned greedy policy, the feedback controller and the static pattern for one
    episode each: mean cycle power [W], energy per cycle [J], peak tension [N], reel-out /
    reel-in time; results.json, learning_curve.png, cycle.png, cycle_feedback.png."""
    from kitetow.analysis.pump import evaluate_pump
    from kitetow.cli._errors import check_number, printer

    if duration is not None:
        check_number("--duration", duration, gt=0)
    check_number("--episodes", episodes, ge=1)
    evaluate_pump(run_dir, seed=seed, duration=duration, log=printer(console), episodes=episodes)


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``pump`` command group to the CLI."""
    app.add_typer(pump_app, name="pump")
