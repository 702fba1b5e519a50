"""Tiny deep-RL configurations: episodes of 2.5 s (11 decisions), a few hundred decisions."""

from __future__ import annotations

from typing import Any

from kitetow.config import Config, parse_config

#: stable-baselines3 arguments that make each algorithm learn within a few hundred decisions.
TINY_KWARGS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1},
    "dqn": {"learning_starts": 32, "buffer_size": 500, "train_freq": 4},
    "sac": {"learning_starts": 32, "buffer_size": 500, "batch_size": 16},
    "td3": {"learning_starts": 32, "buffer_size": 500, "batch_size": 16},
}


def tiny_config(algo: str = "ppo", total: int = 200, **deeprl: Any) -> Config:
    """A deep-RL configuration that trains in about a second after the kernels load."""
    section = {
        "algo": algo,
        "total_decisions": total,
        "checkpoint_every_decisions": 64,
        "net_arch": [8],
        "kwargs": TINY_KWARGS[algo],
        **deeprl,
    }
    return parse_config(
        {
            "seed": 7,
            "episode": {"duration": 2.5},
            "evaluate": {"episodes": 3, "duration": 5.0},
            "deeprl": section,
        }
    )
