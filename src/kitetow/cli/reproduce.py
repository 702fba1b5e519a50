"""``kitetow reproduce``: the paper pipeline in one command (logic in
:mod:`kitetow.analysis.reproduce`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow.cli._errors import printer

console = Console(stderr=True)


def reproduce_cmd(
    scale: Annotated[
        str,
        typer.Option(
            help="quick: about 4 min on 2 idle cores (linear shear, 3e7 decisions; 6e6 with 2 "
            "environments in the winds other than linear and constant); paper: the paper's "
            "budget (6e8 decisions, 3.6-4.6 h with one environment; about 1-1.3 h with "
            "--n-envs 32, linear or Couette); smoke: a tiny test of every step"
        ),
    ] = "quick",
    wind: Annotated[
        str | None,
        typer.Option(
            help="lognoise (log profile + noise) | linear (8 + 0.14 z m/s) | constant (12 m/s) | "
            "synthetic (extra 'synthetic') | couette (extra 'cfd'); default: linear for "
            "quick, couette for paper"
        ),
    ] = None,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/reproduce"),
    seed: Annotated[int, typer.Option(help="the one seed of the run")] = 0,
    n_envs: Annotated[
        int | None,
        typer.Option(
            help="environments sharing one Q table (default: the scale's; 1 = the paper's "
            "algorithm); constant and linear winds run 16 per core in the vectorised kernel"
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="show progress bars")] = True,
    animation: Annotated[
        bool, typer.Option(help="write figures/flight.gif, an animation of one test flight")
    ] = True,
    flight_dt: Annotated[
        float,
        typer.Option(
            help="sampling interval of the re-flown test episode behind the flight figures "
            "and the animation [s of physics]"
        ),
    ] = 0.025,
    overwrite: Annotated[
        bool,
        typer.Option(help="write into an OUT that holds other files (not a reproduction)"),
    ] = False,
) -> None:
    """Wind -> train -> evaluate -> distil -> mixed -> figures -> report (OUT/report.html).

    Ctrl-C stops with a checkpoint; the same command again continues where it stopped.
    """
    from kitetow.analysis.reproduce import POLICY_ORDER, reproduce

    try:
        res = reproduce(
            out, scale, wind, seed=seed, n_envs=n_envs, progress=progress, log=printer(console),
            animation=animation, flight_dt=flight_dt, overwrite=overwrite,
        )  # fmt: skip
    except KeyboardInterrupt:
        console.print("interrupted; run the same command again to continue", style="yellow")
        raise typer.Exit(130) from None
    if res.get("status") in ("interrupted",):
        raise typer.Exit(130)
    ev = res["evaluation"]
    parts = [
        f"{n} {ev[n]['distance_median_m']:.0f} m ({ev[n]['crashes']} crashes)"
        for n in POLICY_ORDER
        if n in ev
    ]
    console.print("median distance: " + ", ".join(parts))
    console.print(
        f"done in {res['wall_time_s']:.0f} s: {out / 'report.html'}", markup=False, highlight=False
    )


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``reproduce`` command to the CLI."""
    app.command("reproduce")(reproduce_cmd)
