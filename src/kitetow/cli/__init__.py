"""The ``kitetow`` command line (typer). Each command parses, calls one library function and
reports where the results are; no logic lives here that Python users cannot reach.

Errors a user can cause are printed once, as one plain line, by :class:`kitetow.cli._errors.Group`
(exit code 2); see ``docs/cli.md``."""

from __future__ import annotations

import importlib

import typer

from kitetow.cli._errors import Group

app = typer.Typer(
    rich_markup_mode="markdown",
    cls=Group,
    name="kitetow",
    help="Kite-towed vehicle simulation, turbulent wind and RL control (Orzan et al.).",
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
)
wind_app = typer.Typer(
    rich_markup_mode="markdown",
    help="Wind fields: generate, inspect, convert.",
    no_args_is_help=True,
)
app.add_typer(wind_app, name="wind")

# Command modules register themselves on the apps above; each owns one group of commands.
for _mod in (
    "kitetow.cli.simulate",
    "kitetow.cli.config_cmd",
    "kitetow.cli.cache_cmd",
    "kitetow.cli.wind_gridded",
    "kitetow.cli.wind_couette",
    "kitetow.cli.train",
    "kitetow.cli.evaluate",
    "kitetow.cli.deeprl_cmd",
    "kitetow.cli.reproduce",
    "kitetow.cli.sweep",
    "kitetow.cli.pump_cmd",
):
    try:
        importlib.import_module(_mod).register(app, wind_app)
    except ModuleNotFoundError as _err:  # a module not written yet
        if _err.name != _mod:
            raise


def main() -> None:
    """Entry point of the ``kitetow`` script."""
    app()
