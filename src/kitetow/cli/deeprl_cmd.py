"""``kitetow deeprl train`` and ``kitetow deeprl evaluate``: stable-baselines3 baselines in run
directories (logic in :mod:`kitetow.deeprl`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

console = Console(stderr=True)

deeprl_app = typer.Typer(
    rich_markup_mode="markdown",
    help="Deep-RL baselines (stable-baselines3 DQN, PPO, SAC, TD3): train, evaluate.",
    no_args_is_help=True,
)


def train_cmd(
    config: Annotated[
        Path | None,
        typer.Argument(help="TOML configuration with a [deeprl] section (not with --resume)"),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="run directory to create (default runs/STEM-TIME)"),
    ] = None,
    resume: Annotated[
        Path | None, typer.Option("--resume", help="continue the run in this directory")
    ] = None,
    task: Annotated[
        str | None,
        typer.Option(
            help="override deeprl.task: tow | pump (without CONFIG, pump starts from the "
            "pumping preset with a default [deeprl] section)"
        ),
    ] = None,
    algo: Annotated[
        str | None, typer.Option(help="override deeprl.algo: dqn | ppo | sac | td3")
    ] = None,
    action: Annotated[
        str | None,
        typer.Option(
            help="override deeprl.action: discrete | box (default: the algorithm's, box for "
            "sac and td3)"
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="show the progress bar")] = True,
) -> None:
    """Train to deeprl.total_decisions in a run directory, with atomic checkpoints.

    Ctrl-C or SIGTERM writes a checkpoint and stops (exit code 130); continue with --resume DIR.
    """
    from kitetow.cli._errors import fail, printer
    from kitetow.config.deeprl import ALGO_ACTIONS, TASKS
    from kitetow.deeprl.algos import deeprl_section
    from kitetow.deeprl.envs import ACTIONS
    from kitetow.deeprl.runs import (
        CHECKPOINT_JSON,
        check_deep_inputs,
        check_deep_run_dir,
        create_deep_run,
        train_deep_run,
    )
    from kitetow.runs import default_run_dir, discard_unstarted_run

    if task is not None and task not in TASKS:
        fail(f"--task {task!r}: valid: {', '.join(TASKS)}")
    if algo is not None and algo not in ALGO_ACTIONS:
        fail(f"--algo {algo!r}: valid: {', '.join(ALGO_ACTIONS)}")
    if action is not None and action not in ACTIONS:
        fail(f"--action {action!r}: valid: {', '.join(ACTIONS)}")
    if resume is not None and (task is not None or algo is not None or action is not None):
        fail("--task, --algo and --action cannot be used with --resume (the run keeps its own)")
    preset = config is None and resume is None and task == "pump"
    if not preset and (config is None) == (resume is None):
        fail("give exactly one of CONFIG or --resume DIR (or --task pump for the preset)")
    if resume is not None and out is not None:
        fail("--out cannot be used with --resume")
    existed = True
    if resume is not None:
        run_dir = resume
    else:
        cfg = _train_config(config, task, algo, action)
        deeprl_section(cfg)
        run_dir = out if out is not None else default_run_dir(config or Path("pump-deeprl"))
        existed = run_dir.exists()
        check_deep_run_dir(run_dir, "--out")
        console.print("checking the configuration (builds the model; kernels load, ~15 s) ...")
        check_deep_inputs(cfg)
    try:
        if resume is None:
            create_deep_run(cfg, run_dir, command=["kitetow", *sys.argv[1:]])
            console.print(f"run directory: {run_dir}", markup=False, highlight=False)
        result = train_deep_run(
            run_dir, resume=resume is not None, progress=progress, log=printer(console)
        )
    except Exception:
        if resume is None and not (run_dir / CHECKPOINT_JSON).exists():
            discard_unstarted_run(run_dir, keep_dir=existed)  # nothing to continue
        raise
    console.print(
        f"{result.status}: {result.episodes} episodes, {result.decisions} decisions in "
        f"{result.wall_time:.0f} s -> {run_dir}",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    if result.status != "complete":
        raise typer.Exit(result.exit_code)


def _train_config(
    config: Path | None, task: str | None, algo: str | None, action: str | None = None
) -> Any:
    """CONFIG (or, without it, the pumping preset) with the --task, --algo and --action
    overrides (a new --algo whose algorithm does not take the configuration's action space
    gets its default one)."""
    from kitetow.config import load_config, parse_config
    from kitetow.config.deeprl import ALGO_ACTIONS
    from kitetow.pump_baseline import pump_preset

    cfg = load_config(config, resolve_paths=True) if config is not None else pump_preset()
    data = cfg.model_dump()
    section = dict(data.get("deeprl") or {})
    if config is None or task is not None:
        section["task"] = task
    if algo is not None:
        section["algo"] = algo
        if section.get("action") not in ALGO_ACTIONS[algo]:
            section.pop("action", None)  # the configuration's space does not fit the new one
    if action is not None:
        section["action"] = action
    if section or config is None:
        data["deeprl"] = section
    return parse_config(data)


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``deeprl`` group (``train``, ``evaluate``) to the CLI."""
    from kitetow.cli.evaluate import evaluate_cmd

    deeprl_app.command("train")(train_cmd)
    deeprl_app.command("evaluate")(evaluate_cmd)
    app.add_typer(deeprl_app, name="deeprl")
