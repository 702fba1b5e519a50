"""Best-of-N rates for the benchmark scripts (one helper, so every script measures alike).

The development machine is shared, so the benchmarks report the best of several runs and
prefer CPU time to wall time: ``"process"`` (``time.process_time``, every thread of the process),
``"thread"`` (``time.thread_time``, the calling thread only) or ``"wall"``
(``time.perf_counter``). Import it from a script in this directory as ``from _timing import
best_rate`` (the script's directory is on ``sys.path``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

CLOCKS: dict[str, Callable[[], float]] = {
    "process": time.process_time,
    "thread": time.thread_time,
    "wall": time.perf_counter,
}


def best_rates(
    work: Callable[[], float], repeats: int, clocks: Sequence[str] = ("process",)
) -> dict[str, float]:
    """Call ``work`` ``repeats`` times; per clock, the best rate ``work() / elapsed`` [1/s].

    ``work`` does one measured run and returns how many units (steps, decisions, ...) it did.
    A run too short for a clock's resolution does not count for that clock.
    """
    best = dict.fromkeys(clocks, 0.0)
    for _ in range(repeats):
        starts = [CLOCKS[c]() for c in clocks]
        n = work()
        ends = [CLOCKS[c]() for c in clocks]
        for c, t0, t1 in zip(clocks, starts, ends, strict=True):
            if t1 > t0:
                best[c] = max(best[c], n / (t1 - t0))
    return best


def best_rate(work: Callable[[], float], repeats: int, clock: str = "process") -> float:
    """The best rate of ``repeats`` calls of ``work`` by one clock (see :func:`best_rates`)."""
    return best_rates(work, repeats, (clock,))[clock]
