"""The pumping environment kitetow/KitePump-v0 and the baseline controller."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import kitetow  # noqa: F401 (registers the ids)
from kitetow.physics.pump import N_PUMP_ACTIONS, Q_L
from kitetow.pump_baseline import (
    PumpController,
    baseline_cycles,
    fly_policies,
    fly_policy,
    pump_preset,
)
from kitetow.pump_env import PUMP_FEATURES, KitePumpEnv
from kitetow.rl.pump_trainer import G_PHASE, HEADING_EDGES, N_PHASES, REC_REEL, PumpTrainer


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


def _sarsa_index(obs: np.ndarray, trainer: PumpTrainer) -> int:
    """The pumping SARSA's observation index (rl.pump_trainer.pump_observe) computed in
    Python from the env's Box observation."""
    pa = trainer.arrays
    f = dict(zip(PUMP_FEATURES, obs.astype(np.float64), strict=True))
    ia = int(np.argmin(np.abs(pa.alpha - f["alpha"])))
    ip = int(np.argmin(np.abs(pa.psi - f["psi"])))
    ie = int(np.searchsorted(HEADING_EDGES, f["aim_error"], side="right"))
    il = int(np.searchsorted(trainer.l_edges, f["tether_length"], side="right"))
    n_e, n_l = len(HEADING_EDGES) + 1, len(trainer.l_edges) + 1
    return (((ia * len(pa.psi) + ip) * n_e + ie) * n_l + il) * N_PHASES + int(f["guidance_phase"])


def test_the_observation_holds_the_sarsa_state_and_the_reward_is_sarsas() -> None:
    # a greedy policy of a random Q table flown by the compiled SARSA rollout and, through
    # the env's step, by Python binning the env's observation: the same flight, bit for bit;
    # the env's rewards sum to SARSA's return (reel energy less kappa times the tether paid
    # out, and the crash penalty)
    cfg = pump_preset()
    trainer = PumpTrainer(cfg)
    q = np.random.default_rng(3).normal(size=(trainer.n_states, N_PUMP_ACTIONS))
    want = trainer.rollout(q=q, seed=5, duration=20.0)
    rewards: list[float] = []

    def act(obs: np.ndarray) -> int:
        return int(np.argmax(q[_sarsa_index(obs, trainer)]))

    _, got = fly_policy(cfg, act, seed=5, duration=20.0)
    np.testing.assert_array_equal(got, want)
    # side by side (one call of the policy per decision for every episode): each episode is
    # still its own rollout, whatever the others do and however long they last
    seeds = [5, 11, 12, 13]
    lives: list[np.ndarray] = []

    def block(obs: np.ndarray, running: np.ndarray) -> list[int]:
        lives.append(running)
        return [act(o) for o in obs]

    flights = fly_policies(cfg, block, seeds, duration=20.0)
    for seed, (stats, rec) in zip(seeds, flights, strict=True):
        np.testing.assert_array_equal(rec, trainer.rollout(q=q, seed=seed, duration=20.0))
        assert stats == fly_policy(cfg, act, seed=seed, duration=20.0)[0]
    assert len(lives) == max(len(rec) for _, rec in flights)
    assert [int(np.sum([r[i] for r in lives])) for i in range(4)] == [len(r) for _, r in flights]
    assert len(set(got[:, REC_REEL])) == 3  # reels out, holds and reels in
    pc = cfg.pump
    assert pc is not None
    assert pc.tether_value > 0
    env = KitePumpEnv(cfg, duration=20.0)
    env.reset(seed=0)
    l0 = env.state[Q_L]
    crashed = False
    for a in np.random.default_rng(0).integers(0, N_PUMP_ACTIONS, size=400):
        l_before = env.state[Q_L]
        _, r, terminated, truncated, info = env.step(int(a))
        dl = info["tether_length"] - l_before
        expect = (info["energy"] - pc.tether_value * dl) / pc.reward_scale
        if terminated:
            expect -= pc.crash_penalty
            crashed = True
        assert math.isclose(r, expect, rel_tol=1e-12, abs_tol=1e-12)
        rewards.append(r)
        if terminated or truncated:
            break
    work = info["reel_work"]
    total = (work - pc.tether_value * (info["tether_length"] - l0)) / pc.reward_scale
    total -= pc.crash_penalty if crashed else 0.0
    assert math.isclose(sum(rewards), total, rel_tol=1e-9, abs_tol=1e-9)


def test_the_guidance_phase_follows_the_reel_action() -> None:
    env = KitePumpEnv(duration=5.0)
    obs, _ = env.reset(seed=2)
    j = PUMP_FEATURES.index("guidance_phase")
    assert obs[j] == 0.0
    for reel, phase in ((0, 1.0), (1, 1.0), (2, 0.0), (1, 0.0), (0, 1.0)):
        obs = env.step(9 * reel + 4)[0]
        assert obs[j] == phase
        assert env.guidance[G_PHASE] == phase
