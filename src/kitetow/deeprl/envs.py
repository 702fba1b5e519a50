"""The environments of deep-RL training: one function builds every one of them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from kitetow.config import Config
from kitetow.deeprl.algos import sb3

ACTIONS: tuple[str, ...] = ("discrete", "box")
OBSERVATIONS: tuple[str, ...] = ("discrete", "box")


def make_kitetow_env(
    config: Config,
    action: str = "discrete",
    observation: str = "box",
    features: Sequence[str] | None = None,
    duration: float | None = None,
    wind: Any = None,
) -> Any:
    """One :class:`kitetow.env.KiteTowEnv` of ``config``.

    ``action="discrete"`` is the paper's ``Discrete(9)``; ``"box"`` asks the environment for
    continuous actions (``KiteTowEnv(action="box")``: a ``TypeError`` where the environment
    does not offer them). ``observation`` and ``features`` are those of the environment;
    ``duration`` [s] defaults to ``config.episode.duration``, ``wind`` (a
    :class:`~kitetow.wind.base.WindSource`) to the one of ``config.wind``.
    """
    from kitetow.env import KiteTowEnv

    if action not in ACTIONS:
        raise ValueError(f"action = {action!r}: valid: {', '.join(ACTIONS)}")
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation = {observation!r}: valid: {', '.join(OBSERVATIONS)}")
    kwargs: dict[str, Any] = {"observation": observation, "duration": duration, "wind": wind}
    if observation == "box" and features is not None:
        kwargs["features"] = tuple(features)
    if action == "box":
        kwargs["action"] = "box"
    return KiteTowEnv(config, **kwargs)


def make_sb3_vec_env(
    config: Config,
    n_envs: int,
    seed: int,
    action: str,
    observation: str,
    *,
    features: Sequence[str] | None = None,
) -> Any:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` environments of ``config``.

    Builds a ``stable_baselines3.common.vec_env.DummyVecEnv`` over ``n_envs``
    :class:`kitetow.env.KiteTowEnv` instances (made by :func:`make_kitetow_env` with
    ``action``, ``observation`` and ``features``), stepped one after the other in this
    process; environment ``i`` is seeded with ``seed + i`` at its first reset (its initial
    conditions, flow-time offsets and wind noise come from that seed). Episodes that end are
    reset by the ``VecEnv`` (stable-baselines3's convention: ``infos[i]`` of the last step
    holds ``terminal_observation``).
    """
    if n_envs < 1:
        raise ValueError(f"n_envs = {n_envs}: must be >= 1")
    sb3()
    from stable_baselines3.common.vec_env import DummyVecEnv

    make = make_kitetow_env
    fns = [
        lambda: make(config, action=action, observation=observation, features=features)
        for _ in range(int(n_envs))
    ]
    venv = DummyVecEnv(fns)
    venv.seed(int(seed))
    return venv
