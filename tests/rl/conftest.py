"""Shared small configurations for the RL tests (short episodes, small budgets)."""

from __future__ import annotations

from typing import Any

import pytest

from kitetow.config import Config


def small_config(**overrides: Any) -> Config:
    """12 m/s constant wind, 10 s episodes (41 decisions), a budget of 3000 decisions.

    ``overrides`` maps section names to dicts merged into that section (or a value for
    top-level keys such as ``seed``).
    """
    data = Config().model_dump()
    data["episode"]["duration"] = 10.0
    data["train"]["budget_decisions"] = 3000
    data["sarsa"]["eps0"] = 0.2  # explore a lot so that short runs visit many pairs
    for key, value in overrides.items():
        if isinstance(value, dict) and key != "wind":  # a wind section replaces the old one
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return Config.model_validate(data)


@pytest.fixture
def config() -> Config:
    return small_config()
