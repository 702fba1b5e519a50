"""What a pipeline step tells the user: its name, its wall time (kept for the report) and the
progress bars of the evaluations (rich, or nothing when ``progress`` is off)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.markup import escape

from kitetow._progress import BAR, COUNT, ELAPSED, Bars


class Reporter:
    """Step messages and rich progress bars (or plain lines when ``progress`` is off)."""

    def __init__(self, progress: bool, log: Callable[[str], None] | None) -> None:
        self.progress = progress
        self._log = log
        self.timings: dict[str, float] = {}

    def say(self, msg: str) -> None:
        if self._log is not None:
            self._log(msg)

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        self.say(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = time.perf_counter() - t0

    @contextmanager
    def bars(self) -> Iterator[Callable[[str], Callable[[int, int], None]]]:
        """A factory of per-policy progress callbacks."""
        if not self.progress:
            yield lambda _name: lambda _d, _t: None
            return
        with Bars(
            True, "[bold]evaluate {task.description}", BAR, COUNT, "episodes", ELAPSED
        ) as bar:
            tasks: dict[str, Any] = {}

            def factory(name: str) -> Callable[[int, int], None]:
                def cb(done: int, total: int) -> None:
                    if name not in tasks:
                        tasks[name] = bar.add_task(escape(name), total=total)
                    bar.update(tasks[name], completed=done)

                return cb

            yield factory
