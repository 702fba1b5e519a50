"""``kitetow sweep run`` and ``kitetow sweep report``: many training runs from one TOML file
(logic in :mod:`kitetow.sweep` and :mod:`kitetow.analysis.sweep`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow.cli._errors import check_number, fail, printer

console = Console(stderr=True)
sweep_app = typer.Typer(
    rich_markup_mode="markdown",
    help="Sweeps: many training runs from one TOML file (docs/sweep.md).",
    no_args_is_help=True,
)


@sweep_app.command("run")
def sweep_run_cmd(
    sweep_file: Annotated[Path, typer.Argument(help="sweep file (TOML, see docs/sweep.md)")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="sweep directory (new, or this sweep's: continued)")
    ],
    address: Annotated[
        str | None,
        typer.Option(help="address of a running Ray cluster (default: start Ray on this machine)"),
    ] = None,
    serial: Annotated[
        bool, typer.Option("--serial", help="run the trials one after the other, without Ray")
    ] = False,
    max_concurrent: Annotated[
        int | None,
        typer.Option(help="at most this many trials at once (default: CPUs / cpus per trial) [-]"),
    ] = None,
    cpus_per_trial: Annotated[
        int | None,
        typer.Option(
            help="CPUs of each Ray task and numba threads of its trial (default: the sweep "
            "file's cpus_per_trial, 1) [-]"
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="show the overall progress bar")] = True,
) -> None:
    """Train every trial of SWEEP_FILE in OUT/trials/NAME, each an ordinary run directory.

    Every trial configuration is checked before the first trial starts. Running the same
    command again continues: finished trials are skipped, interrupted ones resume from their
    checkpoint. Ctrl-C stops cleanly (the running trials checkpoint; exit code 130). A failed
    trial is reported and the others go on (exit code 1 at the end).
    """
    from kitetow.sweep import load_sweep, run_sweep

    if serial:
        for option, value in (("--address", address), ("--max-concurrent", max_concurrent),
                              ("--cpus-per-trial", cpus_per_trial)):  # fmt: skip
            if value is not None:
                fail(f"{option} {value}: cannot be used with --serial (one trial at a time)")
    if max_concurrent is not None:
        check_number("--max-concurrent", max_concurrent, ge=1)
    if cpus_per_trial is not None:
        check_number("--cpus-per-trial", cpus_per_trial, ge=1)
    spec = load_sweep(sweep_file)
    evaluator = None
    if spec.evaluate:
        from kitetow.analysis.sweep import evaluate_trial

        evaluator = evaluate_trial
    try:
        result = run_sweep(
            spec, out, runner="serial" if serial else "ray", address=address,
            max_concurrent=max_concurrent, cpus_per_trial=cpus_per_trial, evaluator=evaluator,
            progress=progress, log=printer(console),
        )  # fmt: skip
    except KeyboardInterrupt:  # before the trials started (Ray starting up)
        console.print("interrupted", style="yellow")
        raise typer.Exit(130) from None
    n_done = len(result.done) + len(result.skipped)
    console.print(
        f"{n_done}/{len(spec.trials)} trials done ({len(result.skipped)} earlier), "
        f"{len(result.failed)} failed, {len(result.interrupted)} not finished -> {out}",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    for name, err in result.failed.items():
        console.print(f"failed: {name}: {err}", markup=False, highlight=False, soft_wrap=True)
    if result.interrupted:
        console.print(
            f"continue with: kitetow sweep run {sweep_file} --out {out}",
            markup=False, highlight=False, soft_wrap=True,
        )  # fmt: skip
    if result.exit_code:
        raise typer.Exit(result.exit_code)


@sweep_app.command("report")
def sweep_report_cmd(
    sweep_dir: Annotated[Path, typer.Argument(help="sweep directory (made by kitetow sweep run)")],
    out: Annotated[Path | None, typer.Option(help="output folder (default DIR/report)")] = None,
    group_by: Annotated[
        str | None,
        typer.Option(help="group the learning curves by this key only (default: each but seed)"),
    ] = None,
    window: Annotated[
        int | None,
        typer.Option(help="moving-average window (default train.moving_average_episodes) [-]"),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option(help="replace the files of an earlier report in OUT")
    ] = False,
) -> None:
    """One table of every trial (CSV, Parquet if pyarrow is installed, Markdown) and the
    learning curves grouped by each swept key, with a min-max band over seeds."""
    from kitetow.analysis.sweep import REPORT_OUTPUTS, write_sweep_report
    from kitetow.runs import check_output_dir, created_dir
    from kitetow.sweep import read_manifest

    read_manifest(sweep_dir)
    if window is not None:
        check_number("--window", window, ge=1)
    dest = out if out is not None else sweep_dir / "report"
    check_output_dir(dest, "--out", own=REPORT_OUTPUTS, overwrite=overwrite)
    with created_dir(dest):
        files = write_sweep_report(
            sweep_dir, dest, group_by=group_by, window=window, log=printer(console)
        )
    for kind, path in files.items():
        console.print(f"{kind}: {path}", markup=False, highlight=False, soft_wrap=True)


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``sweep`` group to the CLI."""
    app.add_typer(sweep_app, name="sweep")
