"""``kitetow cache``: where the compiled kernels are kept, how large the cache is, clean it."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from kitetow import _jit

console = Console()
cache_app = typer.Typer(
    rich_markup_mode="markdown",
    help="The compiled-kernel cache: show, clean.",
    no_args_is_help=True,
)


def _size(path: Path) -> tuple[int, int]:
    """(bytes, cache entries) below ``path``."""
    files = [f for f in path.rglob("*") if f.is_file()]
    return sum(f.stat().st_size for f in files), sum(1 for f in files if f.suffix == ".nbi")


@cache_app.command("info")
def info_cmd() -> None:
    """Print the cache directory of this source, its size and the other versions beside it."""
    here = _jit.cache_dir()
    size, entries = _size(here) if here.exists() else (0, 0)
    console.print(f"kernel cache: {here}", soft_wrap=True, highlight=False)
    console.print(f"source digest {_jit.source_digest()}: {entries} kernels, {size / 1e6:.1f} MB")
    parent = here.parent
    others = (
        [d for d in sorted(parent.iterdir()) if d.is_dir() and d != here] if parent.is_dir() else []
    )
    for d in others:
        b, n = _size(d)
        console.print(f"  other version {d.name}: {n} kernels, {b / 1e6:.1f} MB", highlight=False)


@cache_app.command("clean")
def clean_cmd(
    all_versions: Annotated[
        bool,
        typer.Option("--all", help="also remove this source's kernels (all compile again)"),
    ] = False,
) -> None:
    """Remove the kernels of other source versions (and with --all, of this one too)."""
    here = _jit.cache_dir()
    removed = _jit.prune_cache(here, older_than_s=0.0)
    if all_versions and here.exists():
        shutil.rmtree(here, ignore_errors=True)
        removed.append(here)
    for d in removed:
        console.print(f"removed {d}", soft_wrap=True, highlight=False)
    console.print(f"{len(removed)} cache director{'y' if len(removed) == 1 else 'ies'} removed")


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the commands of this module to the CLI."""
    app.add_typer(cache_app, name="cache")
