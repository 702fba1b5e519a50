"""Progress bars of a Couette generation (rich, rank 0 only), in simulated seconds."""

from __future__ import annotations

from kitetow._progress import BAR, ELAPSED, REMAINING, Bars
from kitetow.wind.couette.params import CouetteParams


class Progress:
    """rich progress bars (rank 0 only) for the spin-up and the record, in simulated seconds."""

    def __init__(self, enabled: bool, p: CouetteParams) -> None:
        self.enabled = enabled
        self.p = p
        total = p.min_spinup if p.spinup_mode == "fixed" else p.max_spinup
        self._prog = Bars(
            enabled, "[bold]{task.description}", BAR, "{task.completed:7.1f}/{task.total:.0f} s sim",
            "{task.fields[info]}", ELAPSED, "ETA", REMAINING,
        )  # fmt: skip
        self._prog.start()
        self.spin = self._prog.add_task("spin-up", total=total, info="")
        self.rec = self._prog.add_task("record ", total=p.record_duration, info="", start=False)

    def spinup(self, t_s: float, info: str) -> None:
        self._prog.update(self.spin, completed=t_s, info=info)

    def record(self, t_s: float, info: str) -> None:
        self._prog.start_task(self.rec)
        self._prog.update(self.spin, total=self._prog.completed(self.spin))
        self._prog.update(self.rec, completed=t_s, info=info)

    def stop(self) -> None:
        self._prog.stop()
