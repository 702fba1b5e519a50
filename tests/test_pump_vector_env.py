"""The pumping task's compiled vector environment ``KitePumpVectorEnv`` and its SB3 VecEnv.

The vector env must equal N single ``kitetow/KitePump-v0`` environments (gymnasium's
``SyncVectorEnv`` with the same seeds) step for step, info included, through autoresets in
both autoreset modes; and give the same results with one and two numba threads.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.vector import AutoresetMode

import kitetow  # noqa: F401  (registers the ids)
from kitetow.config import Config
from kitetow.pump_baseline import pump_preset
from kitetow.pump_env import KitePumpEnv
from kitetow.vector_env import KitePumpVectorEnv

ENV_ID = "kitetow/KitePump-v0"
#: Short episodes (13 decisions), so that time limits and crashes happen within a test.
SHORT = {"duration": 3.0}


def _compare(n: int, steps: int, seed: int = 5, **kwargs: Any) -> tuple[int, int]:
    """Step the vector env and a SyncVectorEnv of single envs with the same random actions;
    returns (time limits, crashes) seen."""
    mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
    vec = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )
    ref = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )  # fmt: skip
    assert isinstance(vec, KitePumpVectorEnv)
    assert vec.observation_space == ref.observation_space
    assert vec.action_space == ref.action_space
    assert data_equivalence(vec.reset(seed=seed), ref.reset(seed=seed))
    vec.action_space.seed(seed)
    limits = crashes = 0
    for k in range(steps):
        act = vec.action_space.sample()
        got = vec.step(act)
        want = ref.step(act)
        assert data_equivalence(got, want), f"step {k}"
        limits += int(np.sum(got[3]))
        crashes += int(np.sum(got[2]))
    return limits, crashes


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_single_envs_step_for_step(mode: AutoresetMode) -> None:
    limits, _ = _compare(3, 60, autoreset_mode=mode, **SHORT)
    assert limits > 0  # autoresets were exercised


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_box_vector_env_equals_single_envs_step_for_step(mode: AutoresetMode) -> None:
    limits, crashes = _compare(3, 60, autoreset_mode=mode, action="box", **SHORT)
    assert limits + crashes > 0  # autoresets were exercised
    vec = KitePumpVectorEnv(2, action="box", **SHORT)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"must be 2 rows of \(alpha \[rad\], psi"):
        vec.step(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="must be finite"):
        vec.step(np.full((2, 3), np.nan))


def test_crashes_and_random_starts_match_single_envs() -> None:
    # the preset's fast decisions, random initial angles and a noisy wind (its own stream):
    # random actions crash the kite; every draw of an episode start must match
    cfg = pump_preset()
    data = cfg.model_dump()
    data["initial"] = {**data["initial"], "alpha0_deg": "random", "psi0_deg": "random"}
    data["wind"] = {"kind": "lognoise"}
    cfg = Config.model_validate(data)
    _, crashes = _compare(4, 150, seed=2, config=cfg, duration=4.0)
    assert crashes > 0


def test_seed_list_and_partial_reset_match_single_envs() -> None:
    vec = KitePumpVectorEnv(3, **SHORT)
    singles = [KitePumpEnv(**SHORT) for _ in range(3)]
    obs, info = vec.reset(seed=[7, None, 9])
    for i in (0, 2):
        o, inf = singles[i].reset(seed=7 if i == 0 else 9)
        np.testing.assert_array_equal(obs[i], o)
        assert info["time"][i] == inf["time"]
    mask = np.array([False, True, False])
    obs2, info2 = vec.reset(seed=[None, 3, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(obs2[1], singles[1].reset(seed=3)[0])
    np.testing.assert_array_equal(obs2[0], obs[0])
    assert list(info2["_reel_work"]) == [False, True, False]


def test_partial_reset_info_equals_sync_vector_env() -> None:
    """A reset of some environments only, without new seeds (each generator goes on): the
    same starts and info (absent entries None / 0 / False) as SyncVectorEnv."""
    data = pump_preset().model_dump()
    data["initial"] = {**data["initial"], "alpha0_deg": "random", "psi0_deg": "random"}
    kw = {"config": Config.model_validate(data), **SHORT}
    vec = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    ref = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="sync", **kw)
    assert data_equivalence(vec.reset(seed=4), ref.reset(seed=4))
    for _ in range(3):
        mask = np.array([False, True, False])
        got = vec.reset(options={"reset_mask": mask})
        assert data_equivalence(got, ref.reset(options={"reset_mask": mask}))
        assert got[1]["status"][0] is None


def test_results_do_not_depend_on_the_thread_count() -> None:
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread")
    rows = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            vec = KitePumpVectorEnv(6, **SHORT)
            obs, _ = vec.reset(seed=11)
            vec.action_space.seed(0)
            out = [obs]
            for _ in range(40):
                obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
                out += [obs, rew, term, trunc, info["reel_work"]]
            rows.append(out)
    finally:
        numba.set_num_threads(before)
    assert all(np.array_equal(a, b) for a, b in zip(*rows, strict=True))


@pytest.mark.parametrize("scheme", ["semi_implicit_euler", "rk4"])
def test_check_env_on_the_single_env(scheme: str) -> None:
    # one action space (Discrete(27)) and one observation space (Box(14)); both integrators
    cfg = Config().replace(integrator={"scheme": scheme})
    check_env(KitePumpEnv(cfg, **SHORT), skip_render_check=True)


def test_bad_arguments_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        KitePumpVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        KitePumpVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="render_mode"):
        KitePumpVectorEnv(2, render_mode="human")
    with pytest.raises(ValueError, match="duration"):
        KitePumpVectorEnv(2, duration=-1.0)
    vec = KitePumpVectorEnv(2, **SHORT)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.array([4, 4]))
    with pytest.raises(ValueError, match="takes no reset options"):
        vec.reset(seed=0, options={"x0": 1.0})
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[0, 27\)"):
        vec.step(np.array([4, 27]))
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.array([4, 4, 4]))


def test_make_vec_and_pickle() -> None:
    import pickle

    vec = gym.make_vec(ENV_ID, num_envs=2, **SHORT)  # the vector entry point is the default
    assert isinstance(vec, KitePumpVectorEnv)
    assert vec.single_action_space == gym.spaces.Discrete(27)
    assert vec.observation_space.shape == (2, 14)
    vec.reset(seed=1)
    copy = pickle.loads(pickle.dumps(vec))
    a = np.array([22, 13])
    np.testing.assert_array_equal(vec.step(a)[0], copy.step(a)[0])


# ----------------------------------------------------------------------------- SB3
def test_sb3_vec_env_and_a_ppo_smoke_run() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from kitetow.vector_env.sb3 import KitePumpVecEnv

    venv = KitePumpVecEnv(4, seed=3, **SHORT)
    ref = KitePumpVectorEnv(4, **SHORT)
    np.testing.assert_array_equal(venv.reset(), ref.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    done_seen = False
    for _ in range(30):
        _obs, rew, dones, infos = venv.step(rng.integers(0, 27, size=4))
        assert rew.dtype == np.float32
        for i in np.flatnonzero(dones):
            done_seen = True
            assert infos[i]["terminal_observation"].shape == (14,)
            assert infos[i]["status"] in ("crashed", "time_limit", "nonfinite")
            assert "reel_work" in infos[i]
            assert venv.reset_infos[i]["time"] == 0.0  # the new episode's start
    assert done_seen
    with pytest.raises(ValueError, match="same-step"):
        KitePumpVecEnv(2, autoreset_mode=AutoresetMode.NEXT_STEP)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(300)
    assert model.num_timesteps >= 300
