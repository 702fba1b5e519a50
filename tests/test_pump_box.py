"""Continuous (Box) actions of the pumping environment ``kitetow/KitePump-v0``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kitetow  # noqa: F401 (registers the ids)
from kitetow.config import PumpConfig
from kitetow.physics.decision import continuous_controls
from kitetow.physics.layout import N_STATE, S_IALPHA, S_IPSI
from kitetow.physics.pump import Q_ALPHA, Q_IALPHA, Q_IPSI, Q_PSI, Q_VC
from kitetow.pump_baseline import pump_preset
from kitetow.pump_env import PUMP_FEATURES, KitePumpEnv
from kitetow.rl.pump_trainer import G_PHASE

J_ALPHA = PUMP_FEATURES.index("alpha")
J_PSI = PUMP_FEATURES.index("psi")
J_PHASE = PUMP_FEATURES.index("guidance_phase")


def _grid_command(env: KitePumpEnv, action: int) -> list[float]:
    """The Box command of a discrete action taken in ``env`` just now: the grid values its
    move reached and the reel speed of its reel action."""
    s, pa, pc = env.state, env.arrays, env.config.pump
    assert pc is not None
    reel = (-pc.reel_in_speed, 0.0, pc.reel_out_speed)[action // 9]
    return [float(pa.alpha[int(s[Q_IALPHA])]), float(pa.psi[int(s[Q_IPSI])]), reel]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_commands_on_the_grid_fly_the_discrete_actions_bit_for_bit(seed: int) -> None:
    cfg = pump_preset()
    disc = KitePumpEnv(cfg, duration=20.0)
    box = KitePumpEnv(cfg, duration=20.0, action="box")
    od, _ = disc.reset(seed=seed)
    ob, _ = box.reset(seed=seed)
    assert np.array_equal(od, ob)
    rng = np.random.default_rng(seed)
    steps, a = 0, 4
    while True:
        if steps % 8 == 0:  # hold each action a while
            a = int(rng.integers(27))
        od, rd, td, trd, idisc = disc.step(a)
        ob, rb, tb, trb, ibox = box.step(_grid_command(disc, a))
        steps += 1
        assert np.array_equal(od, ob), f"step {steps}"
        assert (rd, td, trd) == (rb, tb, trb)
        assert idisc == ibox
        assert np.array_equal(disc.state, box.state)
        if td or trd:
            break
    assert steps >= 20


def test_targets_are_clipped_and_rate_limited() -> None:
    env = KitePumpEnv(pump_preset(), duration=5.0, action="box")
    obs, _ = env.reset(seed=4)
    pa, pc = env.arrays, env.config.pump
    assert pc is not None
    da, dp = float(np.max(np.diff(pa.alpha))), float(np.max(np.diff(pa.psi)))
    a0, p0 = float(obs[J_ALPHA]), float(obs[J_PSI])
    env.step([10.0, -10.0, 50.0])  # far beyond every bound
    s = env.state
    assert s[Q_ALPHA] == pytest.approx(min(a0 + da, pa.alpha[-1]))
    assert s[Q_PSI] == pytest.approx(max(p0 - dp, pa.psi[0]))
    assert s[Q_VC] == pc.reel_out_speed
    env.step([s[Q_ALPHA], s[Q_PSI], -50.0])
    assert env.state[Q_VC] == -pc.reel_in_speed
    # without the rate limit a target is reached at once
    free = KitePumpEnv(pump_preset(), duration=5.0, action="box", rate_limit=False)
    free.reset(seed=4)
    free.step([10.0, -10.0, 0.0])
    assert (free.state[Q_ALPHA], free.state[Q_PSI]) == (pa.alpha[-1], pa.psi[0])


def test_an_angle_between_grid_points_is_applied_and_observed_as_commanded() -> None:
    env = KitePumpEnv(pump_preset(), duration=5.0, action="box")
    obs, _ = env.reset(seed=0)
    pa = env.arrays
    ia = int(env.state[Q_IALPHA])
    j = min(ia, pa.alpha.shape[0] - 2)
    mid = float(0.5 * (pa.alpha[j] + pa.alpha[j + 1]))
    psi = float(obs[J_PSI])
    obs = env.step([mid, psi, 0.0])[0]
    assert env.state[Q_ALPHA] == mid
    assert obs[J_ALPHA] == np.float32(mid)
    assert int(env.state[Q_IALPHA]) in (j, j + 1)  # the nearest grid point, for the records
    # the coefficients of that command: the tables' mean at the midpoint
    s = np.zeros(N_STATE)
    a, ps, cl, cd = continuous_controls(
        s, mid, psi, mid, psi, np.inf, np.inf, pa.alpha, pa.cl, pa.cd, pa.psi
    )
    assert (a, ps) == (mid, psi)
    assert cl == pytest.approx(0.5 * (pa.cl[j] + pa.cl[j + 1]), rel=1e-12)
    assert cd == pytest.approx(0.5 * (pa.cd[j] + pa.cd[j + 1]), rel=1e-12)
    assert int(s[S_IALPHA]) in (j, j + 1)
    assert 0 <= int(s[S_IPSI]) < pa.psi.shape[0]


def test_the_guidance_phase_follows_the_sign_of_the_reel_command() -> None:
    env = KitePumpEnv(duration=5.0, action="box")
    obs, _ = env.reset(seed=2)
    cmd = [float(obs[J_ALPHA]), float(obs[J_PSI])]
    assert obs[J_PHASE] == 0.0
    for vc, phase in ((-0.5, 1.0), (0.0, 1.0), (0.3, 0.0), (0.0, 0.0), (-2.0, 1.0)):
        obs = env.step([*cmd, vc])[0]
        assert obs[J_PHASE] == phase
        assert env.guidance[G_PHASE] == phase


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")
def test_box_env_passes_the_checker_and_gym_make() -> None:
    env = gym.make("kitetow/KitePump-v0", action="box", duration=3.0)
    check_env(env.unwrapped, skip_render_check=True)
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    assert space.shape == (3,)
    pc = PumpConfig()  # Config() has no [pump] section: the defaults
    assert space.low[2] == -pc.reel_in_speed
    assert space.high[2] == pc.reel_out_speed


def test_bad_box_actions_and_modes_raise_clear_errors() -> None:
    env = KitePumpEnv(duration=3.0, action="box")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"reel command \[m/s\]\), 3 numbers"):
        env.step([0.1, 0.0])
    with pytest.raises(ValueError, match="3 numbers"):
        env.step("up")
    with pytest.raises(ValueError, match="must be finite"):
        env.step([0.1, float("nan"), 0.0])
    with pytest.raises(ValueError, match=r"action = 'steer'.*'discrete', 'box'"):
        KitePumpEnv(action="steer")
    with pytest.raises(ValueError, match="rate_limit = 1: must be True or False"):
        KitePumpEnv(action="box", rate_limit=1)  # type: ignore[arg-type]
