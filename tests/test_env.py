"""The Gymnasium environment ``kitetow/KiteTow-v0`` (``kitetow.env``).

API conformance (``check_env``), seeding and determinism, pickling, episode ends, the reward
terms, and the proof that the environment runs the trainer's physics: a rollout through the env
equals the same actions driven directly through ``run_decision`` and the ``rl`` reward and
observation functions.
"""

from __future__ import annotations

import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env, data_equivalence

import kitetow
from kitetow.config import Config
from kitetow.env import BOX_FEATURES, KiteTowEnv, kernel_stream
from kitetow.physics import get_integrator, pack, run_decision
from kitetow.physics import layout as L
from kitetow.rl.episode import initial_params, reset_env_py
from kitetow.rl.policies import rollout as rl_rollout
from kitetow.rl.rewards import crash_penalty, decision_reward, reward_params
from kitetow.rl.spaces import ObservationSpace, observe_beta, observe_state
from kitetow.wind import ConstantWind, LogNoiseWind
from tests.conftest import config_with

ENV_ID = "kitetow/KiteTow-v0"
ALL_FEATURES = tuple(BOX_FEATURES)


class OffsetWind(ConstantWind):
    """Constant wind that asks for a random flow-time offset at every episode start."""

    @property
    def time_offset_range(self) -> float:
        return 10.0


def rollout(env: gym.Env[Any, Any], seed: int, actions: np.ndarray) -> list[tuple[Any, ...]]:
    """(obs, reward, terminated, truncated, info) of every step; resets at an episode end."""
    obs, info = env.reset(seed=seed)
    rows: list[tuple[Any, ...]] = [(obs, 0.0, False, False, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        rows.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            rows.append((obs, 0.0, False, False, info))
    return rows


@pytest.fixture(scope="module")
def actions() -> np.ndarray:
    """Random actions (a random policy crashes within ~150 decisions, so resets are exercised)."""
    return np.random.default_rng(7).integers(0, 9, size=400)


# ----------------------------------------------------------------------------- API conformance
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"observation": "box"},
        {"observation": "box", "features": ALL_FEATURES},
        {"render_mode": "rgb_array", "wind": LogNoiseWind()},
    ],
    ids=["discrete", "box", "box-all", "render-lognoise"],
)
def test_check_env_passes_without_warnings(kwargs: dict[str, Any]) -> None:
    env = gym.make(ENV_ID, **kwargs).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_make_after_import_registers_the_id() -> None:
    assert kitetow.__version__
    env = gym.make(ENV_ID, observation="box", features=("alpha", "kite_height"))
    assert env.spec is not None
    assert env.spec.id == ENV_ID
    assert isinstance(env.unwrapped, KiteTowEnv)
    assert env.spec.max_episode_steps is None  # the kernel's time limit truncates, not a wrapper
    assert env.observation_space.shape == (2,)
    assert env.action_space == gym.spaces.Discrete(9)


def test_discrete_space_is_the_paper_index() -> None:
    env = KiteTowEnv()
    assert env.observation_space == gym.spaces.Discrete(792)
    obs, info = env.reset(seed=3)
    # at rest: alpha0 = 20 deg (index 7), psi0 = 0 (index 5), beta = 0 (bin 4)
    assert obs == 4 + 9 * (5 + 11 * 7)
    assert info["alpha"] == pytest.approx(np.deg2rad(20.0))
    assert info["psi"] == 0.0


def test_box_observation_matches_info_and_stays_in_bounds(actions: np.ndarray) -> None:
    env = KiteTowEnv(observation="box", features=ALL_FEATURES)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box)
    assert np.all(np.isfinite(space.low))
    assert np.all(np.isfinite(space.high))
    col = {name: i for i, name in enumerate(ALL_FEATURES)}
    for obs, _, _, _, info in rollout(env, 0, actions[:200]):
        assert obs.dtype == np.float32
        assert obs in space
        for key in ("alpha", "psi", "beta", "kite_height", "time", "vehicle_vx", "vehicle_vy"):
            assert obs[col[key]] == pytest.approx(info[key], rel=1e-6, abs=1e-5), key


def test_invalid_arguments_raise() -> None:
    with pytest.raises(ValueError, match="observation"):
        KiteTowEnv(observation="image")
    with pytest.raises(ValueError, match="unknown"):
        KiteTowEnv(observation="box", features=("alpha", "colour"))
    with pytest.raises(ValueError, match="only used"):
        KiteTowEnv(features=("alpha",))
    with pytest.raises(ValueError, match="render_mode"):
        KiteTowEnv(render_mode="human")
    env = KiteTowEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(4)
    env.reset(seed=0)
    for bad in (9, -1, 2.5):
        with pytest.raises((ValueError, TypeError)):
            env.step(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"x_0": 1.0})
    with pytest.raises(ValueError, match=r"initial\.alpha0_deg"):
        env.reset(options={"alpha0_deg": 7.0})


# ----------------------------------------------------------------------------- seeding
@pytest.mark.parametrize("observation", ["discrete", "box"])
def test_same_seed_same_rollout_different_seed_differs(
    observation: str, actions: np.ndarray
) -> None:
    def make() -> KiteTowEnv:
        return KiteTowEnv(observation=observation, wind=LogNoiseWind())

    a = rollout(make(), 11, actions)
    b = rollout(make(), 11, actions)
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert data_equivalence(ra, rb, exact=True)
    c = rollout(make(), 12, actions)
    assert c[0][4]["x0"] != a[0][4]["x0"]
    assert not all(data_equivalence(ra[4], rc[4]) for ra, rc in zip(a, c, strict=False))


def test_reset_draws_from_np_random_and_offset_window() -> None:
    env = KiteTowEnv(wind=OffsetWind())
    starts = []
    for seed in range(20):
        _, info = env.reset(seed=seed)
        starts.append((info["x0"], info["y0"], info["wind_time_offset"]))
    x0, y0, t0 = np.array(starts).T
    assert np.all((x0 >= 0) & (x0 < 100))
    assert np.all((y0 >= -20) & (y0 < 20))
    assert np.all((t0 >= 0) & (t0 < 10))
    assert np.unique(t0).size == 20
    # unseeded resets continue the generator: new starts every episode
    _, i1 = env.reset(seed=5)
    _, i2 = env.reset()
    assert i1["x0"] != i2["x0"]


def test_reset_options_override_the_start() -> None:
    env = KiteTowEnv(wind=OffsetWind())
    _, info = env.reset(
        seed=0,
        options={
            "x0": 1.5,
            "y0": -2.0,
            "alpha0_deg": 10.0,
            "psi0_deg": -15.0,
            "wind_time_offset": 0,
        },
    )
    assert (info["x0"], info["y0"], info["wind_time_offset"]) == (1.5, -2.0, 0.0)
    assert info["alpha"] == pytest.approx(np.deg2rad(10.0))
    assert info["psi"] == pytest.approx(np.deg2rad(-15.0))
    s = env.state
    assert s[L.S_VX] == 1.5
    assert s[L.S_KX] == pytest.approx(1.5 + 50.0 * np.sin(np.pi / 3))
    _, info = env.reset(seed=0, options={"alpha0_deg": "random", "psi0_deg": "random"})
    assert info["vehicle_x"] == info["x0"]


# ----------------------------------------------------------------------------- pickling
def test_pickle_mid_episode_continues_identically(actions: np.ndarray) -> None:
    env = KiteTowEnv(observation="box", features=ALL_FEATURES, wind=LogNoiseWind())
    env.reset(seed=4)
    for a in actions[:30]:
        env.step(int(a))
    clone = pickle.loads(pickle.dumps(env))
    for a in actions[30:80]:
        ra, rb = env.step(int(a)), clone.step(int(a))
        assert data_equivalence(ra, rb, exact=True)
        if ra[2] or ra[3]:
            assert data_equivalence(env.reset(), clone.reset(), exact=True)


# ----------------------------------------------------------------------------- episode ends
def test_full_episode_truncates_at_1401_decisions_with_the_trainer_return() -> None:
    env = gym.make(ENV_ID)  # constant 12 m/s wind, alpha0 = 20 deg, psi0 = 0
    env.reset(seed=0)
    ret = 0.0
    n = 0
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(4)  # keep alpha and psi
        ret += float(reward)
        n += 1
        assert n <= 1401
    assert (n, terminated, truncated) == (1401, False, True)
    assert info["status"] == "time_limit"
    assert info["time"] == pytest.approx(350.001)
    assert info["physics_steps"] == 1
    assert info["reward_crash"] == 0.0
    assert env.unwrapped.max_decisions == 1401  # type: ignore[attr-defined]
    # the compiled evaluation helper of kitetow.rl on the same problem gives the same return
    ref = rl_rollout(Config(), "fixed", n_episodes=1, duration=350.0, alpha0_deg=20.0, psi0_deg=0.0)
    assert ret == pytest.approx(float(ref["return"][0]), rel=1e-9)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(4)


def test_duration_override_truncates_earlier() -> None:
    env = KiteTowEnv(duration=10.0)
    env.reset(seed=0)
    steps = [env.step(4) for _ in range(41)]
    assert [s[3] for s in steps].index(True) == 40  # 10 s / 0.25 s + 1 = 41 decisions
    assert env.max_decisions == 41


def test_crash_terminates_with_the_penalty(actions: np.ndarray) -> None:
    env = KiteTowEnv()
    env.reset(seed=1)
    for a in np.resize(actions, 1401):
        _, reward, terminated, truncated, info = env.step(int(a))
        if terminated or truncated:
            break
    assert terminated
    assert not truncated
    assert info["status"] == "crashed"
    assert info["kite_height"] <= 1.0
    assert info["time"] <= 200.0
    assert info["reward_crash"] == -1000.0
    assert reward == info["reward_decision"] + info["reward_crash"]


def test_crash_after_the_penalty_time_costs_nothing(actions: np.ndarray) -> None:
    env = KiteTowEnv(config_with(reward={"penalty_time": 0.0}))
    env.reset(seed=1)
    for a in np.resize(actions, 1401):
        _, reward, terminated, _, info = env.step(int(a))
        if terminated:
            break
    assert info["status"] == "crashed"
    assert info["reward_crash"] == 0.0
    assert reward == info["reward_decision"]


# ----------------------------------------------------------------------------- one physics
def test_env_equals_run_decision_plus_rl_rewards(actions: np.ndarray) -> None:
    """Same start, same kernel stream, same actions: the env and the bare kernels agree exactly."""
    cfg = config_with(initial={"alpha0_deg": "random", "psi0_deg": "random"})
    wind = LogNoiseWind()
    env = KiteTowEnv(cfg, wind=wind)
    seed = 21
    obs, _ = env.reset(seed=seed)

    # the start: reset_env of kitetow.rl.episode on the stream seeded from np_random(seed)
    pa = pack(cfg)
    space = ObservationSpace.from_config(cfg)
    rng = kernel_stream(seeding.np_random(seed)[0])
    s = np.zeros(L.N_STATE)
    ic = initial_params(cfg, wind.time_offset_range)
    reset_env_py(s, pa.p, ic, rng, pa.n_alpha, pa.n_psi)
    np.testing.assert_array_equal(s, env.state)
    assert obs == observe_state(s, space.beta_edges, space.n_psi)

    step = get_integrator(cfg.integrator.scheme)
    rp = reward_params(cfg)
    out = np.zeros(L.N_OUT)
    for a in actions:
        status = run_decision(s, pa.p, pa.cl, pa.cd, pa.psi, int(a), step, wind.kernel,
                              wind.data, rng, out)  # fmt: skip
        r = decision_reward(out, rp)
        if status in (L.CRASHED, L.NONFINITE):
            r += crash_penalty(s[L.S_T], rp)
        ref_obs = observe_beta(s, out[L.O_BETA], space.beta_edges, space.n_psi)
        obs, reward, terminated, truncated, info = env.step(int(a))
        assert (obs, reward) == (ref_obs, r)
        assert (terminated, truncated) == (
            status in (L.CRASHED, L.NONFINITE),
            status == L.TIME_LIMIT,
        )
        assert info["traction_power"] == out[L.O_MEAN_POWER]
        np.testing.assert_array_equal(env.state, s)
        if status != L.RUNNING:
            break
    assert terminated  # a random policy crashes within the 400 actions


# ----------------------------------------------------------------------------- rendering
def test_render_rgb_array_and_no_mode() -> None:
    env = KiteTowEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(4)
    frame = env.render()
    assert frame is not None
    assert frame.dtype == np.uint8
    assert frame.ndim == 3
    assert frame.shape[2] == 3
    assert frame.std() > 0
    clone = pickle.loads(pickle.dumps(env))  # the figure is not pickled, it is rebuilt
    assert clone.render() is not None
    assert clone.render().shape == frame.shape
    env.close()
    plain = KiteTowEnv()
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None
