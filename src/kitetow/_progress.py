"""One wrapper of rich's progress bars for every command, or nothing when it is off.

Training runs, sweeps, evaluations and the Couette generation describe their bars with
:class:`Bars`: a list of columns (rich ``TextColumn`` templates, or :data:`BAR`,
:data:`ELAPSED`, :data:`REMAINING`, :data:`COUNT`), and tasks added, updated and started by
their id. A disabled :class:`Bars` imports nothing and every call does nothing, so callers never
test whether progress is shown.
"""

from __future__ import annotations

from typing import Any

#: Column markers: the bar, the elapsed time, the time remaining, "done/total".
BAR, ELAPSED, REMAINING, COUNT = "<bar>", "<elapsed>", "<remaining>", "<count>"


def _column(spec: str) -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    special = {
        BAR: BarColumn,
        ELAPSED: TimeElapsedColumn,
        REMAINING: TimeRemainingColumn,
        COUNT: MofNCompleteColumn,
    }
    return special[spec]() if spec in special else TextColumn(spec)


class Bars:
    """rich progress bars with the columns ``columns``, or nothing when ``enabled`` is False.

    ``stderr`` draws them on standard error (standard output by default);
    ``refresh_per_second`` is rich's redraw rate [1/s]. Use as a context manager (or
    :meth:`start` / :meth:`stop`); :meth:`add_task` returns the id that :meth:`update` and
    :meth:`start_task` take (None when disabled).
    """

    def __init__(
        self,
        enabled: bool,
        *columns: str,
        stderr: bool = False,
        refresh_per_second: float = 10.0,
    ) -> None:
        self.enabled = enabled
        self._bar: Any = None
        if enabled:
            from rich.console import Console
            from rich.progress import Progress

            kwargs: dict[str, Any] = {"refresh_per_second": refresh_per_second}
            if stderr:
                kwargs["console"] = Console(stderr=True)
            self._bar = Progress(*(_column(c) for c in columns), **kwargs)

    def __enter__(self) -> Bars:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        """Start drawing."""
        if self._bar is not None:
            self._bar.start()

    def stop(self) -> None:
        """Stop drawing (the bars stay on the terminal)."""
        if self._bar is not None:
            self._bar.stop()

    def add_task(
        self, description: str, total: float | None, *, start: bool = True, **fields: Any
    ) -> int | None:
        """A new bar of ``total`` units (``completed`` and the template fields in ``fields``);
        with ``start`` False its clock starts at :meth:`start_task`. Its id, None if disabled."""
        if self._bar is None:
            return None
        task: int = self._bar.add_task(description, total=total, start=start, **fields)
        return task

    def start_task(self, task: int | None) -> None:
        """Start the clock of ``task``."""
        if self._bar is not None and task is not None:
            self._bar.start_task(task)

    def update(self, task: int | None, **fields: Any) -> None:
        """Set ``completed``, ``total`` or template fields of ``task``."""
        if self._bar is not None and task is not None:
            self._bar.update(task, **fields)

    def completed(self, task: int | None) -> float:
        """The units done of ``task`` (0 when disabled)."""
        if self._bar is None or task is None:
            return 0.0
        return float(self._bar.tasks[task].completed)


__all__ = ["BAR", "COUNT", "ELAPSED", "REMAINING", "Bars"]
