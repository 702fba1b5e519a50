"""The training environments: the compiled SB3 VecEnv equals a DummyVecEnv of single envs."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv

from kitetow.deeprl.envs import make_sb3_vec_env
from kitetow.env import DEEP_FEATURES, KiteTowEnv
from kitetow.vector_env.sb3 import KiteTowVecEnv

from .conftest import tiny_config


@pytest.mark.parametrize(
    ("action", "observation", "features"),
    [("discrete", "discrete", None), ("box", "box", DEEP_FEATURES), ("discrete", "box", None)],
    ids=["discrete", "box-all-features", "discrete-box-obs"],
)
def test_training_env_equals_single_envs_seeded_seed_plus_i(
    action: str, observation: str, features: tuple[str, ...] | None
) -> None:
    """``make_sb3_vec_env`` is the compiled VecEnv; env i is ``KiteTowEnv`` seeded ``seed + i``,
    through autoresets and through ``VecEnv.seed`` (what a model's ``set_random_seed`` calls)."""
    cfg = tiny_config()  # 2.5 s episodes: 11 decisions
    n = 3
    venv = make_sb3_vec_env(cfg, n, 4, action, observation, features=features)
    assert isinstance(venv, KiteTowVecEnv)
    assert not venv.vector_env.batch_physics
    kwargs = {"action": action, "observation": observation, "features": features}
    ref = DummyVecEnv([lambda: KiteTowEnv(cfg, **kwargs) for _ in range(n)])
    ref.seed(4)
    assert venv.observation_space == ref.observation_space
    assert venv.action_space == ref.action_space
    np.testing.assert_array_equal(venv.reset(), ref.reset())
    space = ref.action_space
    space.seed(0)
    ends = 0
    for k in range(60):
        if k == 30:  # re-seed mid-episode: the next reset starts env i from seed 11 + i
            assert list(venv.seed(11)) == list(ref.seed(11)) == [11, 12, 13]
            np.testing.assert_array_equal(venv.reset(), ref.reset())
        act = np.array([space.sample() for _ in range(n)])
        obs, rew, dones, infos = venv.step(act)
        r_obs, r_rew, r_dones, r_infos = ref.step(act)
        np.testing.assert_array_equal(obs, r_obs)
        np.testing.assert_array_equal(rew, r_rew)
        np.testing.assert_array_equal(dones, r_dones)
        for i in np.flatnonzero(dones):
            ends += 1
            a, b = infos[i], r_infos[i]
            np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            for key in ("status", "distance", "time", "vehicle_x", "reward_crash"):
                assert a[key] == b[key], key
        # the float64 values of every step, as the single env's info
        last = venv.last_info
        for i in np.flatnonzero(~dones):
            assert last["reward_decision"][i] == r_infos[i]["reward_decision"]
            assert last["reward_crash"][i] == r_infos[i]["reward_crash"]
    assert ends >= n


def test_bad_arguments_are_named() -> None:
    cfg = tiny_config()
    with pytest.raises(ValueError, match="n_envs = 0"):
        make_sb3_vec_env(cfg, 0, 0, "discrete", "box")
    with pytest.raises(ValueError, match="action = 'continuous'"):
        make_sb3_vec_env(cfg, 1, 0, "continuous", "box")
    with pytest.raises(ValueError, match="observation = 'pixels'"):
        make_sb3_vec_env(cfg, 1, 0, "discrete", "pixels")
