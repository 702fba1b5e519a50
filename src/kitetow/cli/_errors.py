"""The one error path of the command line.

Every command raises; nothing below prints its own error. The top-level group catches the
failures a user can cause (see :func:`_user_errors`) around whichever command runs, prints the
message as one plain line on stderr (never as rich markup: keys, values, paths and install
hints such as ``kitetow[cfd]`` are printed as they are) and exits with code 2. Anything else
is a bug and keeps its traceback.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any, NoReturn, TypeVar

import typer
from rich.console import Console
from typer.core import TyperGroup


class CommandError(ValueError):
    """A command-line option or argument is invalid; the message names it and its value."""


def _user_errors() -> tuple[type[BaseException], ...]:
    # imported here: the library modules are heavy, and the CLI loads them per command
    from kitetow.analysis.reproduce import ReproduceError
    from kitetow.runs import RunError

    errors: list[type[BaseException]] = [ValueError, OSError, ImportError, RunError]
    errors.append(ReproduceError)
    try:
        from kitetow.wind.couette import CouetteError
    except ImportError:  # pragma: no cover - the module imports Dedalus lazily
        pass
    else:
        errors.append(CouetteError)
    return tuple(errors)


def message_of(err: BaseException) -> str:
    """The text shown for ``err``: its message, or for an OS error the path and the reason."""
    if isinstance(err, OSError) and err.strerror:
        return f"{err.filename}: {err.strerror}" if err.filename is not None else err.strerror
    return str(err) or type(err).__name__


def print_error(text: str, *, stderr: bool = True) -> None:
    """Print ``text`` as it is (no markup, no highlighting, no wrapping) in red."""
    Console(stderr=stderr).print(
        f"error: {text}", style="red", markup=False, highlight=False, soft_wrap=True
    )


def printer(console: Console) -> Callable[[str], None]:
    """A ``log`` callable for the library: prints each message as it is (paths, keys and
    values are never read as rich markup)."""

    def say(text: str) -> None:
        console.print(text, markup=False, highlight=False, soft_wrap=True)

    return say


def fail(text: str) -> NoReturn:
    """Stop the command with the user error ``text`` (printed once, exit code 2)."""
    raise CommandError(text)


_N = TypeVar("_N", int, float)


def check_number(
    option: str,
    value: _N,
    *,
    gt: float | None = None,
    ge: float | None = None,
    unit: str = "",
) -> _N:
    """``value`` of the command-line option ``option`` if it is finite and within the bound;
    else stop with a user error naming the option, the value and what was expected."""
    bounds = [f"> {gt:g}" if gt is not None else "", f">= {ge:g}" if ge is not None else ""]
    bound = " and ".join(b for b in bounds if b)
    ok = math.isfinite(value)
    ok = ok and (gt is None or value > gt) and (ge is None or value >= ge)
    if not ok:
        kind = "an integer" if isinstance(value, int) else "a finite number"
        expected = f"{kind} {bound}".strip() + (f" [{unit}]" if unit else "")
        fail(f"{option} {value}: expected {expected}")
    return value


class Group(TyperGroup):
    """Top-level group: the single place where user errors become one line and exit code 2."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except _user_errors() as err:
            print_error(message_of(err))
            sys.stderr.flush()
            raise typer.Exit(2) from None
