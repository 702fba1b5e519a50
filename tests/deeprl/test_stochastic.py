"""Stochastic deep policies: draws from the model's action distribution, one numpy stream per
episode (:class:`kitetow.deeprl.evaluate.ActionSampler`), in the towing evaluation, the
pumping evaluation and the validation."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
    SquashedDiagGaussianDistribution,
)
from typer.testing import CliRunner

from kitetow.cli import app
from kitetow.config import ConfigError, parse_config
from kitetow.deeprl.evaluate import (
    ActionSampler,
    action_stream,
    block_actor,
    evaluate_deep,
    load_deep_policy,
)
from kitetow.deeprl.runs import Checkpoint, create_deep_run, train_deep_run, validation_seed

from .conftest import tiny_config

PROBS = np.arange(1.0, 10.0) / 45.0  # p(a) = (a + 1) / 45


class _FakePolicy:
    """A policy with a fixed action distribution for every observation row."""

    def __init__(self, make: Any) -> None:
        self.make = make

    def set_training_mode(self, mode: bool) -> None:
        assert mode is False

    def obs_to_tensor(self, obs: Any) -> tuple[torch.Tensor, bool]:
        return torch.as_tensor(np.asarray(obs)), True

    def get_distribution(self, obs: torch.Tensor) -> Any:
        return self.make(obs.shape[0])


class _FakeModel:
    def __init__(self, make: Any, action_space: Any = None) -> None:
        self.policy = _FakePolicy(make)
        self.action_space = action_space


def _categorical(n: int) -> Any:
    logits = torch.log(torch.as_tensor(PROBS, dtype=torch.float32)).repeat(n, 1)
    return CategoricalDistribution(9).proba_distribution(action_logits=logits)


def _gaussian(n: int) -> Any:
    mean = torch.tensor([[0.2, -0.1]]).repeat(n, 1)
    return DiagGaussianDistribution(2).proba_distribution(mean, torch.log(torch.tensor([0.1, 0.5])))


def test_categorical_draws_follow_the_probabilities() -> None:
    sampler = ActionSampler(_FakeModel(_categorical))
    gen = action_stream(3)
    obs = np.zeros((1, 2), dtype=np.float32)
    draws = np.array([sampler.sample(obs, [gen])[0] for _ in range(20_000)])
    freq = np.bincount(draws, minlength=9) / draws.size
    np.testing.assert_allclose(freq, PROBS, atol=0.01)
    # placeholder rows take the mode and leave no mark on the other rows' streams
    block = np.zeros((3, 2), dtype=np.float32)
    a, b = action_stream(5), action_stream(5)
    alone = [int(sampler.sample(obs, [a])[0]) for _ in range(50)]
    mixed = [sampler.sample(block, [None, b, action_stream(9)]) for _ in range(50)]
    assert [int(m[1]) for m in mixed] == alone
    assert all(int(m[0]) == 8 for m in mixed)


def test_gaussian_draws_are_clipped_to_the_action_space() -> None:
    space = spaces.Box(np.array([-1.0, -0.6], np.float32), np.array([1.0, 0.6], np.float32))
    sampler = ActionSampler(_FakeModel(_gaussian, space))
    gen = action_stream(1)
    obs = np.zeros((1, 2), dtype=np.float32)
    draws = np.array([sampler.sample(obs, [gen])[0] for _ in range(20_000)])
    assert draws.shape == (20_000, 2)
    np.testing.assert_allclose(draws[:, 0].mean(), 0.2, atol=0.005)
    np.testing.assert_allclose(draws[:, 0].std(), 0.1, atol=0.005)
    assert draws[:, 1].min() == np.float32(-0.6)
    assert draws[:, 1].max() == np.float32(0.6)
    assert np.array_equal(sampler.sample(obs, [None])[0], np.array([0.2, -0.1], np.float32))


def test_models_without_a_usable_distribution_are_refused() -> None:
    class NoDistribution:
        policy = object()

    with pytest.raises(ValueError, match="NoDistribution has none"):
        ActionSampler(NoDistribution(), "q")

    def squashed(n: int) -> Any:
        return SquashedDiagGaussianDistribution(2).proba_distribution(
            torch.zeros(n, 2), torch.zeros(n, 2)
        )

    with pytest.raises(ValueError, match="SquashedDiagGaussianDistribution"):
        ActionSampler(_FakeModel(squashed)).sample(np.zeros((1, 2)), [None])
    with pytest.raises(ConfigError, match=r"deeprl\.stochastic = true: algo 'dqn'"):
        parse_config({"deeprl": {"algo": "dqn", "stochastic": True}})


def test_sac_draws_are_its_squashed_gaussian(tmp_path: Path) -> None:
    """SAC's actions drawn by the sampler are tanh(mean + std * normal) of its actor, mapped
    onto the action space; a placeholder row is its mode, what ``predict`` flies."""
    cfg = tiny_config("sac", total=64)
    run = create_deep_run(cfg, tmp_path / "run")
    train_deep_run(run, progress=False)
    model = load_deep_policy(run, stochastic=True).model
    space = model.action_space
    lo, hi = space.low.astype(np.float64), space.high.astype(np.float64)
    obs_space = model.observation_space
    obs = (0.5 * (obs_space.low + obs_space.high)).astype(np.float32)[None, :]
    with torch.no_grad():
        mean_t, log_std_t, _ = model.policy.actor.get_action_dist_params(
            model.policy.obs_to_tensor(obs)[0]
        )
    mean = mean_t.numpy()[0].astype(np.float64)
    std = np.exp(log_std_t.numpy()[0].astype(np.float64))
    sampler = ActionSampler(model)
    gen = action_stream(2)
    draws = np.array([sampler.sample(obs, [gen])[0] for _ in range(20_000)])
    assert np.all(draws >= lo)
    assert np.all(draws <= hi)
    u = np.arctanh(np.clip(2.0 * (draws - lo) / (hi - lo) - 1.0, -1 + 1e-12, 1 - 1e-12))
    np.testing.assert_allclose(u.mean(axis=0), mean, atol=0.02 * std.max() + 1e-3)
    np.testing.assert_allclose(u.std(axis=0), std, rtol=0.03)
    mode = sampler.sample(obs, [None])[0]
    np.testing.assert_allclose(mode, model.predict(obs, deterministic=True)[0][0], rtol=1e-5)
    parse_config({"deeprl": {"algo": "sac", "stochastic": True}})  # accepted
    with pytest.raises(ConfigError, match=r"algo 'td3' has no action distribution"):
        parse_config({"deeprl": {"algo": "td3", "stochastic": True}})


@pytest.mark.parametrize("action", ["discrete", "box"])
def test_stochastic_evaluation_is_reproducible_per_episode(tmp_path: Path, action: str) -> None:
    """A stochastic PPO flies other actions than its deterministic twin, the same ones on
    every evaluation, and an episode's flight does not depend on how many are flown."""
    cfg = tiny_config("ppo", total=64, action=action)
    run = create_deep_run(cfg, tmp_path / "run")
    train_deep_run(run, progress=False)
    det = load_deep_policy(run)
    sto = load_deep_policy(run, stochastic=True)
    assert not det.stochastic
    assert sto.stochastic
    three = evaluate_deep(cfg, sto, chunk=2)
    again = evaluate_deep(cfg, sto, chunk=2)
    one = evaluate_deep(cfg, sto, n_episodes=1, chunk=2)
    greedy = evaluate_deep(cfg, det, chunk=2)
    assert json.loads(three.attrs["policy_json"])["actions"] == "stochastic"
    assert json.loads(greedy.attrs["policy_json"])["actions"] == "deterministic"
    for v in three.data_vars:
        assert np.array_equal(three[v].values, again[v].values, equal_nan=True), v
        assert np.array_equal(one[v].values, three[v].values[:1], equal_nan=True), v
    key = "dec_action" if action == "discrete" else "alpha"
    assert not np.array_equal(three[key].values, greedy[key].values, equal_nan=True)


def test_stochastic_pump_validation_and_evaluation(tmp_path: Path) -> None:
    """``deeprl.stochastic`` validates with draws from each episode's stream (the score is
    recomputed from the saved model) and is the default of ``kitetow deeprl evaluate``;
    ``--deterministic`` flies the most likely actions. A DQN run refuses ``--stochastic``."""
    from kitetow.deeprl.algos import load_model
    from kitetow.pump_baseline import fly_policies
    from kitetow.rl.pump_trainer import REC_ENERGY

    from .test_deeprl_pump import _pump_config, _train_cli

    cfg = _pump_config(validation_episodes=2, validation_duration=2.0, stochastic=True)
    run, _ = _train_cli(cfg, tmp_path)
    ck = Checkpoint.load(run)
    model = load_model(cfg, run / ck.model)
    seeds = [validation_seed(cfg.seed) + i for i in range(2)]
    flights = fly_policies(cfg, block_actor(model, True, seeds), seeds, duration=2.0)
    energy = sum(float(np.sum(rec[:, REC_ENERGY])) for _, rec in flights)
    assert energy / 4.0 == ck.validation[-1]["score"]
    # the first episode alone (a block of one row): the same draws, the same flight
    alone = fly_policies(cfg, block_actor(model, True, seeds[:1]), seeds[:1], duration=2.0)[0]
    np.testing.assert_array_equal(alone[1], flights[0][1])
    actions = {}
    runner = CliRunner()
    for flag in ([], ["--deterministic"], ["--stochastic"]):
        r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--length", "2", *flag])
        assert r.exit_code == 0, r.output
        res = json.loads((run / "pump_results.json").read_text())
        actions[" ".join(flag)] = (res["actions"], res["learned_episode_mean_power_w"])
    assert actions[""] == actions["--stochastic"]
    assert actions[""][0] == "stochastic"
    assert actions["--deterministic"][0] == "deterministic"

    dqn = tiny_config("dqn", total=64)
    dqn_run = create_deep_run(dqn, tmp_path / "dqn")
    train_deep_run(dqn_run, progress=False)
    r = runner.invoke(app, ["evaluate", str(dqn_run), "--stochastic", "--no-progress"])
    assert r.exit_code == 2
    assert "--stochastic: algo 'dqn' has no action distribution to draw from; use 'ppo'" in r.output
