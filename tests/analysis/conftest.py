"""Fixtures of the analysis tests: a tiny evaluation made in the test session."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from kitetow.config import Config
from kitetow.rl.evaluate import Policy, evaluate, flight_episode


def tiny_config() -> Config:
    """Paper defaults, 12 m/s constant wind, 10 s training episodes."""
    data = Config().model_dump(mode="json")
    data["episode"]["duration"] = 10.0
    return Config.model_validate(data)


@pytest.fixture(scope="session")
def tiny_eval() -> xr.Dataset:
    """Three 12 s test episodes of the fixed-control policy (steer to alpha 20, psi 0)."""
    cfg = tiny_config()
    return evaluate(cfg, Policy.fixed_control(cfg), n_episodes=3, duration=12.0, seed=0)


@pytest.fixture(scope="session")
def tiny_flight() -> xr.Dataset:
    """Episode 1 of ``tiny_eval`` flown again, sampled every 0.025 s."""
    cfg = tiny_config()
    return flight_episode(cfg, Policy.fixed_control(cfg), 1, duration=12.0, seed=0)


@pytest.fixture(scope="session")
def tiny_q() -> np.ndarray:
    """A Q table whose greedy policy keeps the controls."""
    q = np.zeros((792, 9))
    q[:, 4] = 1.0
    return q
