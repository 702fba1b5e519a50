"""Progress bars of a Couette generation (rich, rank 0 only), in simulated seconds."""

from __future__ import annotations

from typing import Any

from kitetow.wind.couette.params import CouetteParams


class Progress:
    """rich progress bars (rank 0 only) for the spin-up and the record, in simulated seconds."""

    def __init__(self, enabled: bool, p: CouetteParams) -> None:
        self.enabled = enabled
        self.p = p
        self._prog: Any = None
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._prog = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:7.1f}/{task.total:.0f} s sim"),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            transient=False,
        )
        self._prog.start()
        total = p.min_spinup if p.spinup_mode == "fixed" else p.max_spinup
        self.spin = self._prog.add_task("spin-up", total=total, info="")
        self.rec = self._prog.add_task("record ", total=p.record_duration, info="", start=False)

    def spinup(self, t_s: float, info: str) -> None:
        if self._prog is not None:
            self._prog.update(self.spin, completed=t_s, info=info)

    def record(self, t_s: float, info: str) -> None:
        if self._prog is not None:
            self._prog.start_task(self.rec)
            self._prog.update(self.spin, total=self._prog.tasks[self.spin].completed)
            self._prog.update(self.rec, completed=t_s, info=info)

    def stop(self) -> None:
        if self._prog is not None:
            self._prog.stop()
