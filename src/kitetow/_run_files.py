"""Names of the files and folders of a run directory, in one place (base layer: no imports).

SARSA runs (:mod:`kitetow.runs`), deep-RL runs (:mod:`kitetow.deeprl.runs`), sweeps (each
trial is a run directory) and the analysis (evaluations inside a run) read and write them
through these constants.
"""

from __future__ import annotations

import re

# ----------------------------------------------------------------------------- every run
CONFIG_FILE = "config.toml"
META_FILE = "meta.json"
STATUS_FILE = "status.json"
SUMMARY_FILE = "summary.json"
METRICS_DIR = "metrics"
#: Metrics part N: ``metrics/part_NNNNN.npz``.
PART_RE = re.compile(r"^part_(\d{5,})\.npz$")

# ----------------------------------------------------------------------------- SARSA runs
CHECKPOINT_FILE = "checkpoint.npz"
Q_TABLE_FILE = "q_table.npz"
Q_TABLE_CSV = "q_table.csv"
VISITS_CSV = "visits.csv"
GREEDY_FILE = "greedy.json"

# ----------------------------------------------------------------------------- deep-RL runs
CHECKPOINT_JSON = "checkpoint.json"
CHECKPOINT_DIR = "checkpoints"
MODEL_FILE = "model.zip"
#: The best validated model of a deep-RL run (``deeprl.validation_episodes``).
BEST_MODEL_FILE = "best_model.zip"

# ----------------------------------------------------------------------------- evaluation
EVAL_DIR = "eval"
DISTILLED_TOML = "distilled.toml"
DISTILLED_CSV = "distilled.csv"
SNAPSHOT_DIR = "snapshots"
SELECTED_Q = "q_selected.npz"
SELECTION_JSON = "selection.json"


def part_name(index: int) -> str:
    """The file name of metrics part ``index`` (in :data:`METRICS_DIR`)."""
    return f"part_{index:05d}.npz"
