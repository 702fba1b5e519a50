"""The one-command reproduction: wind -> train -> evaluate -> distil -> mixed -> figures -> report.

:func:`reproduce` runs the whole paper pipeline at a named scale (:data:`SCALES`) into one
output folder::

    <out>/config.toml        the configuration used (also in run/config.toml)
    <out>/run/               the training run directory (kitetow.runs), with eval/ and distilled.*
    <out>/figures/*.png|pdf  the figures (kitetow.analysis.figures)
    <out>/figures/flight.gif an animation of one test flight (kitetow.analysis.animation)
    <out>/results.json       every number of the report, the timings and the settings
    <out>/report.md, report.html

Re-running the same command continues an interrupted run: training resumes from its last
checkpoint and finished evaluations are reused (each step checks that its inputs are the same).

One module per job:

* :mod:`~kitetow.analysis.reproduce.scale`: the scales (budgets and settings), their presets
  ``smoke``, ``quick`` and ``paper``, and the configuration a scale makes;
* :mod:`~kitetow.analysis.reproduce.pipeline`: the steps and their order, resuming;
* :mod:`~kitetow.analysis.reproduce.progress`: step messages, timings and progress bars;
* :mod:`~kitetow.analysis.reproduce.numbers`: the collected numbers (``results.json``);
* :mod:`~kitetow.analysis.reproduce.figures`: which figures, of which episode and window;
* :mod:`~kitetow.analysis.reproduce.prose`: the report's text, built from the numbers.
"""

from __future__ import annotations

from kitetow.analysis.reproduce.figures import ANIMATION_S, make_figures
from kitetow.analysis.reproduce.numbers import run_numbers, write_json
from kitetow.analysis.reproduce.pipeline import (
    analyze,
    couette_file,
    reproduce,
    reproduce_command,
    wind_section,
    write_outputs,
)
from kitetow.analysis.reproduce.progress import Reporter
from kitetow.analysis.reproduce.prose import _selection_spread as _selection_spread
from kitetow.analysis.reproduce.prose import _verdict as _verdict
from kitetow.analysis.reproduce.prose import _wind_caveat as _wind_caveat
from kitetow.analysis.reproduce.prose import report_blocks
from kitetow.analysis.reproduce.scale import (
    PAPER_BUDGET,
    PAPER_LR_N0,
    POLICY_ORDER,
    SCALES,
    WIND_CHOICES,
    ReproduceError,
    Scale,
    WindChoice,
    scale_config,
)

__all__ = [
    "ANIMATION_S",
    "PAPER_BUDGET",
    "PAPER_LR_N0",
    "POLICY_ORDER",
    "SCALES",
    "WIND_CHOICES",
    "Reporter",
    "ReproduceError",
    "Scale",
    "WindChoice",
    "analyze",
    "couette_file",
    "make_figures",
    "report_blocks",
    "reproduce",
    "reproduce_command",
    "run_numbers",
    "scale_config",
    "wind_section",
    "write_json",
    "write_outputs",
]
