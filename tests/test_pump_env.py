"""The pumping environment kitetow/KitePump-v0 and the baseline controller."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import kitetow  # noqa: F401 (registers the ids)
from kitetow.pump_baseline import PumpController, baseline_cycles
from kitetow.pump_env import KitePumpEnv


def test_check_env_and_the_reward_is_the_reel_energy() -> None:
    env = gym.make("kitetow/KitePump-v0", duration=5.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    total = 0.0
    for _ in range(8):
        obs, r, terminated, _, info = env.step(9 * 2 + 4)  # reel out, keep angles
        assert math.isclose(r * 1000.0, info["energy"], rel_tol=1e-12)
        total += info["energy"]
        assert not terminated
    assert info["tether_length"] > 50.0
    assert math.isclose(info["reel_work"], total, rel_tol=1e-12)


def test_same_seed_same_episode() -> None:
    runs = []
    for _ in range(2):
        env = KitePumpEnv(duration=3.0)
        env.reset(seed=7)
        rewards = [env.step(a)[1] for a in (4, 22, 13, 0, 26, 8)]
        runs.append(np.array(rewards))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_baseline_reports_finite_cycle_numbers() -> None:
    stats = baseline_cycles(duration=120.0)
    assert stats.status == "time_limit"
    assert stats.n_cycles >= 1
    for v in (stats.mean_power, stats.energy_per_cycle, stats.peak_tension):
        assert math.isfinite(v)
    assert stats.reel_out_time > 0.0
    assert stats.reel_in_time > 0.0
    assert stats.peak_tension > 0.0
    # a crosswind pattern with a fixed bank crashes (documented): no complete cycle
    loops = baseline_cycles(controller=PumpController(psi_out=1), duration=60.0)
    assert loops.status == "crashed"
