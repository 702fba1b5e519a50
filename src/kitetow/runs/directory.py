"""A run directory: make it (configuration, metadata), check it, read it back (metrics,
Q table, configuration).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import shlex
import shutil
import socket
import subprocess
import sys
import tomllib
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._io import fsync_dir, open_npz, write_json
from kitetow._run_files import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    META_FILE,
    METRICS_DIR,
    PART_RE,
    Q_TABLE_FILE,
)
from kitetow.config import Config, dump_config, load_config, parse_config
from kitetow.rl.episode import empty_metrics
from kitetow.rl.trainer import Trainer, TrainerState, concat_metrics
from kitetow.runs.outputs import check_output_dir


class RunError(RuntimeError):
    """A run directory is missing, incomplete or inconsistent. The message names the path."""


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that determine results."""
    out = {"python": platform.python_version()}
    for name in ("kitetow", "numpy", "numba", "llvmlite", "pydantic", "scipy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_revision(path: Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``path``
    (default: this package's source)."""
    where = path if path is not None else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=10
        )
        if sha.returncode != 0:
            return {"commit": None, "dirty": None}
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return {"commit": sha.stdout.strip(), "dirty": bool(dirty.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _read_json(path: Path) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        data: dict[str, Any] = json.load(f)
    return data


def default_run_dir(config_path: Path | None) -> Path:
    """``runs/<config stem>-<UTC time>`` under the current directory."""
    stem = config_path.stem if config_path is not None else "default"
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"{stem}-{stamp}"


def check_run_dir(out: str | Path, option: str = "--out") -> Path:
    """Check that ``out`` can become a new run directory: missing or empty.

    Raises :class:`RunError` if it already holds a run (continue it with ``--resume``) and
    :class:`OutputError` if it is a file, cannot be created or holds other files.
    """
    out = Path(out)
    if (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists():
        raise RunError(f"{out}: already holds a run; continue it with: {resume_hint(out)}")
    return check_output_dir(out, option)


def check_run_inputs(config: Config, wind: Any = None) -> Trainer:
    """Every check a training run makes before its first decision, without writing anything:
    the wind source is built (a gridded file is read and validated), the trainer is set up and
    its initial state made (``sarsa.q_init_path`` is read). Returns the trainer, set up with
    the configuration as :func:`create_run` stores it (pass it to :func:`train_run`)."""
    stored = parse_config(tomllib.loads(dump_config(config.with_absolute_paths())))
    trainer = Trainer(stored, wind)
    trainer.init_state(config.seed)
    return trainer


def check_config(config: Config) -> None:
    """The checks of :func:`check_run_inputs` for ``kitetow config check``: the same, except
    that a synthetic field is not generated (only its optional extra is required)."""
    from kitetow.wind import check_wind

    wind = None
    if config.wind.kind == "synthetic":
        from kitetow.wind import ConstantWind

        check_wind(config.wind)
        wind = ConstantWind((0.0, 0.0, 0.0))  # stands in for the field made when a run starts
    check_run_inputs(config, wind)


def create_run(config: Config, out: Path, command: list[str] | None = None) -> Path:
    """Make the run directory ``out`` with the resolved config and the metadata.

    Relative file names in ``config`` are stored absolute (against the working directory), so
    that the run can be resumed and analysed from anywhere.

    Raises :class:`RunError` if ``out`` already holds a run (use :func:`train_run` with
    ``resume=True`` to continue it) and :class:`OutputError` if ``out`` holds other files.
    """
    out = Path(out)
    check_run_dir(out, "run directory")
    config = config.with_absolute_paths()
    (out / METRICS_DIR).mkdir(parents=True, exist_ok=True)
    dump_config(config, out / CONFIG_FILE)
    meta = {
        "seed": config.seed,
        "created": _now(),
        "versions": package_versions(),
        "git": git_revision(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "command": command if command is not None else sys.argv,
        "format": "kitetow-run-1",
    }
    write_json(out / META_FILE, meta)
    fsync_dir(out)
    return out


def discard_unstarted_run(run_dir: str | Path, *, keep_dir: bool = False) -> bool:
    """Remove a run directory that has no checkpoint yet (a run that failed at its start can
    neither be continued nor made again in the same place); with ``keep_dir`` only its
    contents. Returns True if something was removed; a run with a checkpoint is kept."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir() or (run_dir / CHECKPOINT_FILE).exists():
        return False
    if not keep_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
        return True
    for p in run_dir.iterdir():
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return True


def _parts(run_dir: Path) -> list[tuple[int, Path]]:
    folder = run_dir / METRICS_DIR
    if not folder.is_dir():
        return []
    found = []
    for p in folder.iterdir():
        m = PART_RE.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def load_metrics(run_dir: str | Path) -> dict[str, NDArray[Any]]:
    """Every per-episode metric of the run, concatenated in episode order.

    Parts written after the last checkpoint (not yet covered by it) are included if present.
    """
    parts = []
    for _, p in _parts(Path(run_dir)):
        with _reading(p, "a metrics part"), open_npz(p) as z:
            parts.append({k: z[k] for k in z.files})
    return concat_metrics(parts) if parts else empty_metrics()


def load_q_table(run_dir: str | Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(Q, visits) of a finished run, or of its last checkpoint when it is not finished."""
    run_dir = Path(run_dir)
    if (run_dir / Q_TABLE_FILE).exists():
        path = run_dir / Q_TABLE_FILE
        with _reading(path, "a Q table (arrays q, visits)"), open_npz(path) as z:
            return z["q"].copy(), z["visits"].copy()
    if (run_dir / CHECKPOINT_FILE).exists():
        with _reading(run_dir / CHECKPOINT_FILE, "a trainer checkpoint"):
            st = TrainerState.load(run_dir / CHECKPOINT_FILE)
        return st.q, st.visits
    raise RunError(f"{run_dir}: no {Q_TABLE_FILE} and no {CHECKPOINT_FILE}")


@contextmanager
def _reading(path: Path, what: str) -> Iterator[None]:
    """Turn the errors of reading a damaged ``.npz`` (truncated, empty, not a zip, a key
    missing) into one :class:`RunError` naming the file and what it should hold."""
    try:
        yield
    except (zipfile.BadZipFile, EOFError, KeyError, ValueError, OSError) as err:
        detail = f"missing {err}" if isinstance(err, KeyError) else str(err) or type(err).__name__
        raise RunError(f"{path}: damaged or not {what} ({detail})") from None


def load_run_config(run_dir: str | Path) -> Config:
    """The resolved configuration of a run."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.exists():
        raise RunError(f"{run_dir}: not a run directory (no {CONFIG_FILE})")
    return load_config(path)


def resume_hint(run_dir: str | Path) -> str:
    """The ``kitetow train`` command that continues the run in ``run_dir``."""
    return shlex.join(["kitetow", "train", "--resume", str(run_dir)])
