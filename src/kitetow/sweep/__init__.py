"""Sweeps: many training runs from one TOML file, on Ray or one after the other, resumable.

>>> from kitetow.sweep import load_sweep, run_sweep       # doctest: +SKIP
>>> result = run_sweep(load_sweep("sweep.toml"), "out/sweep", runner="serial")

:mod:`kitetow.sweep.spec` parses and validates the sweep file, :mod:`kitetow.sweep.manifest`
keeps the sweep directory's ``sweep.json``, :mod:`kitetow.sweep.runner` runs the trials (each an
ordinary run directory of :mod:`kitetow.runs`). The report is
:func:`kitetow.analysis.sweep.write_sweep_report`; see ``docs/sweep.md``.
"""

from kitetow.sweep.manifest import MANIFEST_FILE, TRIALS_DIR, read_manifest
from kitetow.sweep.runner import (
    RAY_HINT,
    SweepResult,
    TrialOutcome,
    TrialTask,
    prepare_sweep,
    run_sweep,
    run_trial,
    trial_status,
)
from kitetow.sweep.spec import SweepError, SweepSpec, Trial, config_digest, load_sweep

__all__ = [
    "MANIFEST_FILE",
    "RAY_HINT",
    "TRIALS_DIR",
    "SweepError",
    "SweepResult",
    "SweepSpec",
    "Trial",
    "TrialOutcome",
    "TrialTask",
    "config_digest",
    "load_sweep",
    "prepare_sweep",
    "read_manifest",
    "run_sweep",
    "run_trial",
    "trial_status",
]
