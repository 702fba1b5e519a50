"""The RL configuration sections and the packaged training configurations."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import pytest

from kitetow.config import Config, ConfigError, SarsaConfig, dump_config, load_config, parse_config


def _defaults() -> list[Path]:
    root = resources.files("kitetow.config") / "defaults"
    return sorted(Path(str(p)) for p in root.iterdir() if p.name.startswith("train_"))


def test_packaged_training_configs_load() -> None:
    files = _defaults()
    assert {p.name for p in files} >= {
        "train_quick.toml",
        "train_constant_1e7.toml",
        "train_lognoise.toml",
    }
    for p in files:
        cfg = load_config(p)
        assert cfg.train.budget_decisions > 0


def test_paper_defaults() -> None:
    c = Config()
    assert c.sarsa.algorithm == "sarsa"
    assert c.sarsa.q0 == 3000.0
    assert c.sarsa.gamma == 1.0
    assert c.train.n_envs == 1
    assert c.reward.name == "x_velocity"
    assert c.reward.penalty_schedule == "step"
    assert c.reward.penalty_time == 200.0


def test_unknown_algorithm_names_the_key() -> None:
    with pytest.raises(
        ConfigError,
        match=r"sarsa.algorithm = 'ql'.*valid: sarsa, expected_sarsa, sarsa_lambda, q_learning",
    ):
        _parse({"sarsa": {"algorithm": "ql"}})


def test_unknown_key_is_rejected() -> None:
    with pytest.raises(ConfigError, match=r"train.n_env"):
        _parse({"train": {"n_env": 2}})


def _parse(data: dict[str, object]) -> Config:
    from kitetow.config import parse_config

    return parse_config(data)


def test_the_fast_preset_fills_what_the_file_leaves_out() -> None:
    cfg = parse_config({"sarsa": {"preset": "fast"}, "train": {"budget_decisions": 12_000_000}})
    assert cfg.train.n_envs == 32
    assert cfg.sarsa.lr_n0 == pytest.approx(1e4 * 12e6 / 6e8)
    assert cfg.sarsa.algorithm == "sarsa_lambda"
    # a key the file sets wins; the dumped configuration loads to the same one
    own = parse_config({"sarsa": {"preset": "fast", "lr_n0": 50.0}, "train": {"n_envs": 4}})
    assert (own.sarsa.lr_n0, own.train.n_envs) == (50.0, 4)
    assert parse_config(tomllib.loads(dump_config(cfg))) == cfg
    # built from models: the same
    assert Config(sarsa=SarsaConfig(preset="fast")).train.n_envs == 32
    # "paper" and no preset are the defaults; without a preset the file is unchanged
    assert parse_config({"sarsa": {"preset": "paper"}}).sarsa.lr_n0 == Config().sarsa.lr_n0
    assert "preset" not in dump_config(Config())
    with pytest.raises(ConfigError, match=r"sarsa\.preset"):
        parse_config({"sarsa": {"preset": "fastest"}})


def test_a_preset_that_changes_nothing_says_so() -> None:
    """A full dump of the defaults with a preset added: every key the preset would fill is
    set, to the paper's values, so the preset changes nothing; a warning names the keys."""
    data = tomllib.loads(dump_config(Config()))
    data["sarsa"]["preset"] = "fast"
    with pytest.warns(UserWarning, match=r"changes nothing.*train\.n_envs = 1 \(preset: 32\)"):
        cfg = parse_config(data)
    assert (cfg.sarsa.algorithm, cfg.train.n_envs) == ("sarsa", 1)
