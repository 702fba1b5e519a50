"""The compiled vector environment ``kitetow.vector_env`` and the Box actions.

The vector env must equal N single environments (gymnasium's ``SyncVectorEnv`` over
``kitetow/KiteTow-v0`` with the same seeds) step for step, info included, through the scalar
kernel (N < 16) and the SIMD batch kernel (N >= 16), for discrete and Box actions and both
autoreset modes; and give the same results with one and two numba threads.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numba
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.vector import AutoresetMode

import kitetow  # noqa: F401  (registers the id)
from kitetow.config import Config
from kitetow.env import BOX_FEATURES, KiteTowEnv
from kitetow.vector_env import BATCH_MIN_ENVS, KiteTowVectorEnv

ENV_ID = "kitetow/KiteTow-v0"
ALL_FEATURES = tuple(BOX_FEATURES)


def _compare(n: int, steps: int, seed: int = 5, **kwargs: Any) -> KiteTowVectorEnv:
    """Step the vector env and a SyncVectorEnv of single envs with the same random actions."""
    mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
    vec = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )
    ref = gym.make_vec(
        ENV_ID, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )  # fmt: skip
    assert isinstance(vec, KiteTowVectorEnv)
    assert vec.observation_space == ref.observation_space
    assert vec.action_space == ref.action_space
    assert data_equivalence(vec.reset(seed=seed), ref.reset(seed=seed))
    vec.action_space.seed(seed)
    ends = 0
    for k in range(steps):
        act = vec.action_space.sample()
        got = vec.step(act)
        want = ref.step(act)
        assert data_equivalence(got, want), f"step {k}"
        ends += int(np.sum(got[2] | got[3]))
    assert ends > 0  # autoresets were exercised
    return vec


@pytest.mark.parametrize(
    ("n", "kwargs"),
    [
        (3, {}),
        (3, {"action": "box", "observation": "box", "features": ALL_FEATURES}),
        (3, {"autoreset_mode": AutoresetMode.SAME_STEP, "action": "box"}),
        (BATCH_MIN_ENVS + 2, {}),
        (BATCH_MIN_ENVS + 2, {"action": "box", "observation": "box"}),
        (BATCH_MIN_ENVS + 2, {"autoreset_mode": AutoresetMode.SAME_STEP}),
    ],
    ids=["scalar", "scalar-box", "scalar-same-step", "batch", "batch-box", "batch-same-step"],
)
def test_vector_env_equals_single_envs_step_for_step(n: int, kwargs: dict[str, Any]) -> None:
    vec = _compare(n, 220, **kwargs)
    assert vec.batch_physics == (n >= BATCH_MIN_ENVS)
    assert vec.metadata["autoreset_mode"] == kwargs.get("autoreset_mode", AutoresetMode.NEXT_STEP)


def test_seed_list_and_partial_reset_match_single_envs() -> None:
    vec = KiteTowVectorEnv(3, observation="box")
    singles = [KiteTowEnv(observation="box") for _ in range(3)]
    obs, info = vec.reset(seed=[7, None, 9])
    for i, s in enumerate((7, None, 9)):
        if s is not None:
            o, inf = singles[i].reset(seed=s)
            np.testing.assert_array_equal(obs[i], o)
            assert info["x0"][i] == inf["x0"]
    mask = np.array([False, True, False])
    obs2, info2 = vec.reset(seed=[None, 3, None], options={"reset_mask": mask})
    o, inf = singles[1].reset(seed=3)
    np.testing.assert_array_equal(obs2[1], o)
    np.testing.assert_array_equal(obs2[0], obs[0])
    assert list(info2["_x0"]) == [False, True, False]
    with pytest.raises(ValueError, match="num_envs = 3"):
        vec.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(3, dtype=bool)})


def test_many_short_episodes_match_single_envs() -> None:
    """Episodes of 1 s (5 decisions): every environment starts more than the 16 episodes whose
    kernel streams are drawn at once, so the draws ahead are used up and drawn again; the
    starts still follow each single env's generator."""
    vec = _compare(BATCH_MIN_ENVS + 1, 120, seed=8, duration=1.0)
    assert vec.streams_ahead == 16


def test_pickled_vector_env_goes_on_alike() -> None:
    """A copy pickled in the middle of a run steps as the original, restarts included (the
    kernel streams drawn ahead travel with it)."""
    import pickle

    vec = KiteTowVectorEnv(BATCH_MIN_ENVS + 1, duration=1.0)
    vec.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(37):
        vec.step(rng.integers(0, 9, size=vec.num_envs))
    copy = pickle.loads(pickle.dumps(vec))
    for k in range(90):
        a = rng.integers(0, 9, size=vec.num_envs)
        assert data_equivalence(vec.step(a), copy.step(a)), f"step {k}"


def test_partial_reset_info_equals_sync_vector_env() -> None:
    """A reset of some environments only: absent entries as SyncVectorEnv fills them (status
    None, values 0, masks False), present ones equal, for both kernels."""
    for n in (3, BATCH_MIN_ENVS + 1):
        vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
        ref = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync")
        assert data_equivalence(vec.reset(seed=2), ref.reset(seed=2))
        mask = np.zeros(n, dtype=bool)
        mask[1] = True
        got = vec.reset(seed=[None] * n, options={"reset_mask": mask})
        want = ref.reset(seed=[None] * n, options={"reset_mask": mask})
        assert data_equivalence(got, want)
        assert got[1]["status"][0] is None
        assert got[1]["status"][1] == "running"
        assert got[1]["x0"][0] == 0.0
        assert not got[1]["_x0"][0]


def test_results_do_not_depend_on_the_thread_count() -> None:
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread")
    rows = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            vec = KiteTowVectorEnv(BATCH_MIN_ENVS + 4, action="box", observation="box")
            obs, _ = vec.reset(seed=11)
            vec.action_space.seed(0)
            out = [obs]
            for _ in range(150):
                obs, rew, term, trunc, _ = vec.step(vec.action_space.sample())
                out += [obs, rew, term, trunc]
            rows.append(out)
    finally:
        numba.set_num_threads(before)
    assert all(np.array_equal(a, b) for a, b in zip(*rows, strict=True))


def test_bad_arguments_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        KiteTowVectorEnv(0)
    with pytest.raises(ValueError, match="action"):
        KiteTowVectorEnv(2, action="continuous")
    with pytest.raises(ValueError, match="autoreset_mode"):
        KiteTowVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED)
    vec = KiteTowVectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.array([4, 4]))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[0, 9\)"):
        vec.step(np.array([4, 9]))
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.array([4, 4, 4]))
    box = KiteTowVectorEnv(2, action="box")
    box.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        box.step(np.array([[0.2, 0.0], [np.nan, 0.0]]))


# ----------------------------------------------------------------------------- Box actions
def test_box_targets_on_the_grid_reproduce_the_discrete_actions() -> None:
    """A Box command at the grid value a discrete action would reach flies the same episode."""
    disc = KiteTowEnv(observation="box", features=ALL_FEATURES)
    box = KiteTowEnv(observation="box", features=ALL_FEATURES, action="box")
    ph = disc.physics
    a, _ = disc.reset(seed=2)
    b, _ = box.reset(seed=2)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    for _ in range(120):
        act = int(rng.integers(0, 9))
        a, ra, ta, ua, _ia = disc.step(act)
        s = disc.state
        target = (ph.alpha[int(s[13])], ph.psi[int(s[14])])  # S_IALPHA, S_IPSI after the move
        b, rb, tb, ub, _ib = box.step(np.array(target))
        assert (ra, ta, ua) == (rb, tb, ub)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(disc.state, box.state)
        if ta or ua:
            break


def test_box_rate_limit_interpolation_and_indices() -> None:
    env = KiteTowEnv(action="box")
    ph = env.physics
    env.reset(seed=0, options={"alpha0_deg": 12.0, "psi0_deg": 0.0})
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    assert space.shape == (2,)
    assert space.low[0] == pytest.approx(ph.alpha[0])
    assert space.high[1] == pytest.approx(ph.psi[-1])
    # far targets: one grid step per decision at most (2 deg, 3 deg)
    _, _, _, _, info = env.step(np.array([ph.alpha[-1], ph.psi[0]]))
    assert info["alpha"] == pytest.approx(np.deg2rad(14.0), abs=1e-12)
    assert info["psi"] == pytest.approx(np.deg2rad(-3.0), abs=1e-12)
    # a target between grid points: applied as given, nearest grid index in the state
    mid = np.deg2rad(14.6)
    _, _, _, _, info = env.step(np.array([mid, np.deg2rad(-4.0)]))
    assert info["alpha"] == mid
    s = env.state
    assert ph.alpha[int(s[13])] == pytest.approx(np.deg2rad(14.0))
    assert ph.psi[int(s[14])] == pytest.approx(np.deg2rad(-3.0))
    np.testing.assert_array_equal(env.controls, [mid, np.deg2rad(-4.0)])
    # without the rate limit the target is reached at once; outside the range it is clipped
    free = KiteTowEnv(action="box", rate_limit=False)
    free.reset(seed=0)
    _, _, _, _, info = free.step(np.array([10.0, -10.0]))
    assert (info["alpha"], info["psi"]) == (ph.alpha[-1], ph.psi[0])


def test_box_cl_cd_are_linear_between_table_points() -> None:
    from kitetow.env import N_AP, box_controls

    env = KiteTowEnv(action="box", rate_limit=False)
    ph = env.physics
    ap = np.zeros(N_AP)
    ap[0], ap[1], ap[2] = 1.0, np.inf, np.inf
    s = env.state
    ctrl = np.zeros(2)
    j = 3
    a = 0.25 * ph.alpha[j] + 0.75 * ph.alpha[j + 1]
    cl, cd, psi = box_controls(s, ctrl, a, 0.01, ap, ph.alpha, ph.cl, ph.cd, ph.psi)
    assert cl == pytest.approx(0.25 * ph.cl[j] + 0.75 * ph.cl[j + 1], rel=1e-12)
    assert cd == pytest.approx(0.25 * ph.cd[j] + 0.75 * ph.cd[j + 1], rel=1e-12)
    assert psi == 0.01
    assert int(s[13]) == j + 1
    cl, cd, _ = box_controls(s, ctrl, ph.alpha[j], 0.0, ap, ph.alpha, ph.cl, ph.cd, ph.psi)
    assert (cl, cd) == (ph.cl[j], ph.cd[j])  # exactly the table on a grid point


# ----------------------------------------------------------------------------- checkers
@pytest.mark.parametrize(
    "kwargs",
    [
        {"action": "box"},
        {"action": "box", "observation": "box", "features": ALL_FEATURES},
        {"action": "box", "rate_limit": False, "observation": "box"},
    ],
    ids=["box-discrete", "box-box-all", "box-free-box"],
)
def test_check_env_passes_with_box_actions(kwargs: dict[str, Any]) -> None:
    env = gym.make(ENV_ID, **kwargs).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # the only remark: the action Box is in radians, not normalised to [-1, 1] (by design)
    assert [
        str(w.message) for w in caught if "symmetric and normalized" not in str(w.message)
    ] == []


def test_make_vec_returns_the_compiled_vector_env() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=2)  # the vector entry point is the default
    assert isinstance(vec, KiteTowVectorEnv)
    assert vec.spec is not None
    assert vec.spec.id == ENV_ID
    assert vec.single_action_space == gym.spaces.Discrete(9)
    assert vec.observation_space == gym.spaces.MultiDiscrete([792, 792])


# ----------------------------------------------------------------------------- SB3
def test_sb3_vec_env_conventions_and_a_tiny_ppo() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from kitetow.vector_env.sb3 import KiteTowVecEnv

    sb3_check_env(KiteTowEnv(observation="box", action="box"), warn=True)
    venv = KiteTowVecEnv(4, observation="box", features=ALL_FEATURES, action="box", seed=3)
    ref = KiteTowVectorEnv(4, observation="box", features=ALL_FEATURES, action="box")
    obs = venv.reset()
    ref_obs, _ = ref.reset(seed=3)
    np.testing.assert_array_equal(obs, ref_obs)
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 4
    assert venv.get_attr("features", indices=[0, 1]) == [ALL_FEATURES] * 2
    rng = np.random.default_rng(0)
    done_seen = False
    for _ in range(200):
        act = rng.uniform(venv.action_space.low, venv.action_space.high, size=(4, 2))
        obs, rew, dones, infos = venv.step(act)
        assert rew.dtype == np.float32
        assert len(infos) == 4
        for i in np.flatnonzero(dones):
            done_seen = True
            assert infos[i]["terminal_observation"].shape == obs[i].shape
            assert infos[i]["status"] in ("crashed", "time_limit", "nonfinite")
            assert obs[i][ALL_FEATURES.index("time")] == 0.0  # the new episode's start
    assert done_seen
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    disc = KiteTowVecEnv(2, seed=0)
    PPO("MlpPolicy", disc, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu").learn(64)


def test_sb3_scaled_box_actions_map_onto_the_bounds() -> None:
    pytest.importorskip("stable_baselines3")
    from kitetow.deeprl.envs import make_sb3_vec_env
    from kitetow.vector_env.sb3 import KiteTowVecEnv

    kw: dict[str, Any] = {"observation": "box", "features": ALL_FEATURES, "action": "box"}
    scaled = KiteTowVecEnv(4, seed=5, scale_action=True, **kw)
    plain = KiteTowVecEnv(4, seed=5, **kw)
    box = plain.action_space
    assert (scaled.action_space.low == -1.0).all()
    assert (scaled.action_space.high == 1.0).all()
    assert scaled.get_attr("action_space") == [scaled.action_space] * 4
    np.testing.assert_array_equal(scaled.reset(), plain.reset())
    lo, hi = box.low.astype(np.float64), box.high.astype(np.float64)
    rng = np.random.default_rng(1)
    for _ in range(60):
        a = rng.uniform(-1.0, 1.0, size=(4, 2))
        a[0] = (-1.0, 1.0)  # the corners map onto the bounds
        obs_s, rew_s, done_s, _ = scaled.step(a)
        obs_p, rew_p, done_p, _ = plain.step(0.5 * (hi + lo) + 0.5 * (hi - lo) * a)
        np.testing.assert_array_equal(obs_s, obs_p)
        np.testing.assert_array_equal(rew_s, rew_p)
        np.testing.assert_array_equal(done_s, done_p)
    with pytest.raises(ValueError, match="scale_action: the action space is Discrete"):
        KiteTowVecEnv(2, scale_action=True)
    with pytest.raises(ValueError, match="scale_action: action = 'discrete'"):
        make_sb3_vec_env(Config(), 2, 0, "discrete", "box", scale_action=True)


def test_deep_evaluation_maps_scaled_actions_back() -> None:
    from types import SimpleNamespace

    from kitetow.deeprl.evaluate import DeepPolicy, _to_env_bounds

    env_space = KiteTowEnv(action="box").action_space
    lo, hi = env_space.low.astype(np.float64), env_space.high.astype(np.float64)
    a = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5]])

    def policy(space: Any) -> DeepPolicy:
        return DeepPolicy("p", SimpleNamespace(action_space=space), "ppo", "box", action="box")

    scaled = policy(gym.spaces.Box(-1.0, 1.0, (2,), np.float32))
    got = _to_env_bounds(scaled, a, env_space)
    np.testing.assert_allclose(got[0], lo)
    np.testing.assert_allclose(got[1], hi)
    np.testing.assert_allclose(got[2], [0.5 * (lo[0] + hi[0]), lo[1] + 0.75 * (hi[1] - lo[1])])
    np.testing.assert_array_equal(_to_env_bounds(policy(env_space), a, env_space), a)
    with pytest.raises(ValueError, match="neither the environment's"):
        _to_env_bounds(policy(gym.spaces.Box(0.0, 2.0, (2,), np.float32)), a, env_space)
