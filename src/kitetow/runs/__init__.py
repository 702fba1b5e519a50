"""Training run directories: create, train with checkpoints, resume, read back.

A run directory holds::

    config.toml            the resolved configuration (every key, defaults included)
    meta.json              seed, package versions, git revision, host, creation time, command
    status.json            "running" | "interrupted" | "complete", decisions, episodes, times
    checkpoint.npz         the latest TrainerState (+ run bookkeeping), written atomically
    metrics/part_NNNNN.npz per-episode metrics, columnar, one part per checkpoint
    q_table.npz            final Q table and visit counts (arrays ``q``, ``visits``)
    q_table.csv            final Q table, n_states rows x 9 columns (text)
    visits.csv             final visit counts, n_states x 9 (text)
    summary.json           final numbers (episodes, decisions/s, moving averages)
    greedy.json            optional greedy evaluation of the final Q table

Consistency after a crash (SIGKILL, power loss): a checkpoint is written after the metrics part
of the episodes it covers, and records how many parts it covers; on resume, parts beyond that
number (written after the last checkpoint) are deleted and their episodes are run again. Because
the trainer only stops between rounds, a resumed run ends with exactly the Q table of an
uninterrupted run with the same seed.

SIGINT (Ctrl-C) and SIGTERM are caught: the current chunk finishes (at most
``train.chunk_decisions`` decisions), a checkpoint is written and :func:`train_run` returns with
status ``"interrupted"``.

The package has one job per module; every name is importable from :mod:`kitetow.runs`:
``files`` (the names above), ``outputs`` (checks of a command's output paths), ``directory``
(make, check and read a run directory), ``training`` (:func:`train_run`: chunks, checkpoints,
signals, the progress bar) and ``results`` (the greedy evaluation and the learning-curve PNG).
"""

from __future__ import annotations

from kitetow._plotting import moving_average
from kitetow._run_files import (
    CHECKPOINT_DIR,
    CHECKPOINT_FILE,
    CHECKPOINT_JSON,
    CONFIG_FILE,
    DISTILLED_CSV,
    DISTILLED_TOML,
    EVAL_DIR,
    GREEDY_FILE,
    META_FILE,
    METRICS_DIR,
    MODEL_FILE,
    PART_RE,
    Q_TABLE_CSV,
    Q_TABLE_FILE,
    SELECTED_Q,
    SELECTION_JSON,
    SNAPSHOT_DIR,
    STATUS_FILE,
    SUMMARY_FILE,
    VISITS_CSV,
    part_name,
)
from kitetow.runs.directory import (
    RunError,
    check_config,
    check_run_dir,
    check_run_inputs,
    create_run,
    default_run_dir,
    discard_unstarted_run,
    git_revision,
    load_metrics,
    load_q_table,
    load_run_config,
    package_versions,
    resume_hint,
)
from kitetow.runs.outputs import (
    OutputError,
    check_output_dir,
    check_output_file,
    created_dir,
)
from kitetow.runs.results import (
    greedy_evaluation,
    learning_curve_figure,
)
from kitetow.runs.training import (
    RunResult,
    StopFlag,
    TrainingProgress,
    catch_signals,
    final_metrics,
    threading_is_main,
    train_run,
)

__all__ = [
    "CHECKPOINT_DIR",
    "CHECKPOINT_FILE",
    "CHECKPOINT_JSON",
    "CONFIG_FILE",
    "DISTILLED_CSV",
    "DISTILLED_TOML",
    "EVAL_DIR",
    "GREEDY_FILE",
    "META_FILE",
    "METRICS_DIR",
    "MODEL_FILE",
    "PART_RE",
    "Q_TABLE_CSV",
    "Q_TABLE_FILE",
    "SELECTED_Q",
    "SELECTION_JSON",
    "SNAPSHOT_DIR",
    "STATUS_FILE",
    "SUMMARY_FILE",
    "VISITS_CSV",
    "OutputError",
    "RunError",
    "RunResult",
    "StopFlag",
    "TrainingProgress",
    "catch_signals",
    "check_config",
    "check_output_dir",
    "check_output_file",
    "check_run_dir",
    "check_run_inputs",
    "create_run",
    "created_dir",
    "default_run_dir",
    "discard_unstarted_run",
    "final_metrics",
    "git_revision",
    "greedy_evaluation",
    "learning_curve_figure",
    "load_metrics",
    "load_q_table",
    "load_run_config",
    "moving_average",
    "package_versions",
    "part_name",
    "resume_hint",
    "threading_is_main",
    "train_run",
]
