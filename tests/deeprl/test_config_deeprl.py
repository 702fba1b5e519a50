"""The [deeprl] section: defaults, errors that name the key, and a SARSA dump without it."""

from __future__ import annotations

from pathlib import Path

import pytest

from kitetow.config import Config, ConfigError, dump_config, load_config, parse_config
from kitetow.config.deeprl import BOX_FEATURE_NAMES


@pytest.mark.parametrize(
    ("section", "fragments"),
    [
        ({"algo": "a2c"}, ["deeprl.algo", "a2c"]),
        ({"algo": "sac", "action": "discrete"}, ["deeprl.action", "'discrete'", "'box'"]),
        ({"algo": "dqn", "action": "box"}, ["deeprl.action", "'box'", "'discrete'"]),
        ({"kwargs": {"seed": 3}}, ["deeprl.kwargs.seed", "top-level seed"]),
        (
            {"kwargs": {"learning_rate": 0.1}},
            ["deeprl.kwargs.learning_rate", "deeprl.learning_rate"],
        ),
        ({"features": ["alpha", "wind"]}, ["deeprl.features", "wind"]),
        ({"observation": "discrete", "features": ["alpha"]}, ["deeprl.features", "box"]),
        ({"net_arch": [64, 0]}, ["deeprl.net_arch", "width"]),
        ({"total_decisions": 0}, ["deeprl.total_decisions"]),
        ({"gamma": 1.5}, ["deeprl.gamma"]),
        ({"learning_rate": float("nan")}, ["deeprl.learning_rate"]),
        ({"n_env": 2}, ["deeprl.n_env", "unknown key"]),
        ({"algo": "dqn", "scale_action": True}, ["deeprl.scale_action", "'discrete'"]),
        ({"algo": "ppo", "scale_action": True}, ["deeprl.scale_action", "Box"]),
    ],
)
def test_bad_sections_are_named(section: dict[str, object], fragments: list[str]) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config({"deeprl": section})
    for f in fragments:
        assert f in str(err.value), str(err.value)


def test_defaults_and_action_of_each_algorithm() -> None:
    assert Config().deeprl is None
    c = parse_config({"deeprl": {}})
    assert c.deeprl is not None
    assert (c.deeprl.algo, c.deeprl.action_kind, c.deeprl.observation) == ("ppo", "discrete", "box")
    kinds = {
        a: parse_config({"deeprl": {"algo": a}}).deeprl.action_kind for a in ("dqn", "sac", "td3")
    }  # type: ignore[union-attr]
    assert kinds == {"dqn": "discrete", "sac": "box", "td3": "box"}


def test_a_tabular_dump_has_no_deeprl_section(tmp_path: Path) -> None:
    """A SARSA configuration dumps (and hashes) as it did before the section existed."""
    assert "deeprl" not in Config().model_dump()
    assert "deeprl" not in dump_config(Config())
    c = parse_config({"deeprl": {"algo": "dqn", "kwargs": {"buffer_size": 1000}}})
    path = tmp_path / "c.toml"
    dump_config(c, path)
    again = load_config(path)
    assert again == c
    assert again.deeprl is not None
    assert again.deeprl.kwargs == {"buffer_size": 1000}


def test_feature_names_are_the_environments() -> None:
    from kitetow.env import BOX_FEATURES

    assert tuple(BOX_FEATURES) == BOX_FEATURE_NAMES


def test_kwargs_are_checked_against_the_algorithm() -> None:
    pytest.importorskip("stable_baselines3")
    from kitetow.deeprl.algos import check_kwargs

    c = parse_config({"deeprl": {"algo": "ppo", "kwargs": {"n_steps": 64, "buffer_size": 10}}})
    assert c.deeprl is not None
    with pytest.raises(
        ConfigError,
        match=r"deeprl\.kwargs\.buffer_size = 10: not an argument of stable_baselines3\.PPO; valid: .*n_steps",
    ):
        check_kwargs(c.deeprl)
    ok = parse_config({"deeprl": {"algo": "dqn", "kwargs": {"buffer_size": 10}}})
    assert ok.deeprl is not None
    check_kwargs(ok.deeprl)
