"""Rewards and crash penalty (spec 3.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kitetow.config import Config, ConfigError
from kitetow.config.rl import REWARD_NAMES
from kitetow.physics.layout import N_OUT, O_DX, O_DY, O_KZ, O_N_STEPS, O_VVX, O_VVY
from kitetow.rl.rewards import REWARDS, get_reward, penalty_value, reward_value


def _out(
    vx: float = 12.0,
    vy: float = 5.0,
    dx: float = 3.0,
    dy: float = -1.0,
    kz: float = 30.0,
    n: int = 250,
) -> np.ndarray:
    out = np.zeros(N_OUT)
    out[O_VVX], out[O_VVY], out[O_DX], out[O_DY], out[O_KZ], out[O_N_STEPS] = vx, vy, dx, dy, kz, n
    return out


def _cfg(**reward: object) -> Config:
    return Config().replace(reward={**Config().reward.model_dump(), **reward})


def test_registry_matches_config_names() -> None:
    assert tuple(REWARDS) == REWARD_NAMES
    assert [REWARDS[n].code for n in REWARD_NAMES] == list(range(len(REWARD_NAMES)))


def test_unknown_reward_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="valid: x_velocity, horizontal_speed, displacement"):
        get_reward("speed")
    with pytest.raises(ConfigError, match=r"reward.name = 'speed'.*valid: x_velocity"):
        _cfg(name="speed")


def test_x_velocity_is_the_paper_code() -> None:
    # v_x(t_end) * h * (n + 1): 0.251 s for a full interval
    assert reward_value(_out(), Config()) == pytest.approx(12.0 * 0.251)
    assert reward_value(_out(vx=-2.0), Config()) == pytest.approx(-2.0 * 0.251)  # signed
    assert reward_value(_out(n=1), Config()) == pytest.approx(12.0 * 0.002)  # last decision


def test_low_height_halving_at_and_below_10m() -> None:
    assert reward_value(_out(kz=10.0), Config()) == pytest.approx(0.5 * 12.0 * 0.251)
    assert reward_value(_out(kz=10.0 + 1e-9), Config()) == pytest.approx(12.0 * 0.251)
    assert reward_value(_out(kz=2.0), _cfg(name="displacement")) == pytest.approx(1.5)


def test_horizontal_speed_and_displacement() -> None:
    assert reward_value(_out(), _cfg(name="horizontal_speed")) == pytest.approx(13.0 * 0.251)
    assert reward_value(_out(), _cfg(name="displacement")) == pytest.approx(3.0)


def test_reward_direction() -> None:
    c90 = _cfg(direction_deg=90.0)
    assert reward_value(_out(), c90) == pytest.approx(5.0 * 0.251)
    assert reward_value(_out(), _cfg(name="displacement", direction_deg=90.0)) == pytest.approx(
        -1.0
    )
    c45 = _cfg(direction_deg=45.0)
    assert reward_value(_out(), c45) == pytest.approx((12.0 + 5.0) / math.sqrt(2) * 0.251)
    # the horizontal speed ignores the direction
    assert reward_value(_out(), _cfg(name="horizontal_speed", direction_deg=90.0)) == pytest.approx(
        13.0 * 0.251
    )


def test_non_finite_reward_becomes_zero() -> None:
    assert reward_value(_out(vx=float("nan")), Config()) == 0.0


def test_step_penalty() -> None:
    c = Config()
    assert penalty_value(5.0, c) == -1000.0
    assert penalty_value(200.0, c) == -1000.0  # t <= 200 s
    assert penalty_value(200.001, c) == 0.0
    assert penalty_value(349.0, c) == 0.0


def test_linear_penalty() -> None:
    c = _cfg(penalty_schedule="linear", penalty_time=300.0)
    assert penalty_value(0.0, c) == pytest.approx(-1000.0)
    assert penalty_value(150.0, c) == pytest.approx(-500.0)
    assert penalty_value(300.0, c) == 0.0
    assert penalty_value(320.0, c) == 0.0
