"""``kitetow config``: print the default configuration or validate a file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow.cli._errors import message_of, print_error
from kitetow.config import Config, dump_config, load_config

console = Console()
config_app = typer.Typer(
    rich_markup_mode="markdown",
    help="Configuration files: dump defaults, validate.",
    no_args_is_help=True,
)


@config_app.command("dump")
def dump_cmd(
    out: Annotated[Path | None, typer.Option(help="write to this file instead of stdout")] = None,
    overwrite: Annotated[bool, typer.Option(help="replace the file --out if it exists")] = False,
) -> None:
    """Print (or write) the full default configuration as TOML."""
    if out is not None:
        from kitetow.runs import check_output_file

        check_output_file(out, "--out", overwrite=overwrite)
    text = dump_config(Config(), out)
    if out is None:
        typer.echo(text)
    else:
        console.print(f"wrote {out}", markup=False, highlight=False, soft_wrap=True)


@config_app.command("check")
def check_cmd(path: Path) -> None:
    """Validate a TOML configuration with every check a run makes before it starts (a gridded
    wind file is read, sarsa.q_init_path too); the error names file, key and value.

    Relative file names in the file are relative to its folder.
    """
    from kitetow.runs import check_config

    try:
        check_config(load_config(path, resolve_paths=True))
    except (ValueError, OSError, ImportError) as err:
        # the verdict is this command's output: printed on stdout, as "valid" is
        print_error(message_of(err), stderr=False)
        raise typer.Exit(2) from None
    console.print(f"{path}: valid", markup=False, highlight=False, soft_wrap=True)


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the commands of this module to the CLI."""
    app.add_typer(config_app, name="config")
