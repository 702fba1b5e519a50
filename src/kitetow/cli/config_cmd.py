"""``kitetow config``: print the default configuration or validate a file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow.config import Config, ConfigError, dump_config, load_config

console = Console()
config_app = typer.Typer(help="Configuration files: dump defaults, validate.", no_args_is_help=True)


@config_app.command("dump")
def dump_cmd(
    out: Annotated[Path | None, typer.Option(help="write to this file instead of stdout")] = None,
) -> None:
    """Print (or write) the full default configuration as TOML."""
    text = dump_config(Config(), out)
    if out is None:
        typer.echo(text)
    else:
        console.print(f"wrote {out}")


@config_app.command("check")
def check_cmd(path: Path) -> None:
    """Validate a TOML configuration; the error names file, key and value."""
    try:
        load_config(path)
    except ConfigError as err:
        console.print(f"[red]{err}[/red]")
        raise typer.Exit(2) from None
    console.print(f"{path}: valid")


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the commands of this module to the CLI."""
    app.add_typer(config_app, name="config")
