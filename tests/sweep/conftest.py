"""Tiny sweeps: a base configuration of a few hundred decisions and helpers to write files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import tomli_w

#: A run of a few hundred decisions (10 s episodes, exploration high enough to move).
TINY: dict[str, Any] = {
    "seed": 7,
    "episode": {"duration": 10.0},
    "sarsa": {"eps0": 0.2},
    "train": {
        "budget_decisions": 400,
        "chunk_episodes": 2,
        "chunk_decisions": 200,
        "checkpoint_every_episodes": 4,
    },
    "evaluate": {"episodes": 2, "duration": 10.0},
}


def write_sweep(folder: Path, sweep: dict[str, Any], base: dict[str, Any] | None = None) -> Path:
    """``folder/base.toml`` (``TINY`` by default) and ``folder/sweep.toml`` pointing at it."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(tomli_w.dumps(TINY if base is None else base))
    path = folder / "sweep.toml"
    path.write_text(tomli_w.dumps({"base": "base.toml", **sweep}))
    return path


@pytest.fixture
def tiny_sweep(tmp_path: Path) -> Path:
    """A two-trial grid over seeds."""
    return write_sweep(tmp_path / "in", {"axes": {"seed": [0, 1]}})
