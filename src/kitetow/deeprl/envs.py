"""The environments of deep-RL training: one function builds every one of them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from kitetow.config import Config
from kitetow.config.deeprl import TASKS
from kitetow.deeprl.algos import sb3

ACTIONS: tuple[str, ...] = ("discrete", "box")
OBSERVATIONS: tuple[str, ...] = ("discrete", "box")


def make_sb3_vec_env(
    config: Config,
    n_envs: int,
    seed: int,
    action: str,
    observation: str,
    *,
    features: Sequence[str] | None = None,
    task: str = "tow",
    scale_action: bool = False,
) -> Any:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` environments of ``config``.

    ``task`` ``"pump"``: :class:`kitetow.vector_env.sb3.KitePumpVecEnv`, ``n_envs`` pumping
    environments (``kitetow/KitePump-v0`` of ``config``'s ``[pump]`` section; ``action``
    ``"discrete"`` (Discrete(27)) or ``"box"`` ((alpha, psi, reel command) targets, with
    ``scale_action`` shown as ``Box(-1, 1)``); the Box(14) observation: ``observation`` must be
    ``"box"`` and ``features`` None), one compiled call per step; environment i equals
    ``KitePumpEnv(config, action=action).reset(seed=seed + i)`` step for step. The rest of
    this docstring is the towing task's (``task`` ``"tow"``, the default).

    The compiled :class:`kitetow.vector_env.sb3.KiteTowVecEnv`: one compiled call per step
    advances the ``n_envs`` environments (the scalar decision kernel, in parallel over the
    environments; from :data:`kitetow.vector_env.BATCH_MIN_ENVS` environments on, the SIMD
    batch kernel when the wind and integrator allow it). ``action`` is ``"discrete"`` (the
    paper's ``Discrete(9)``) or ``"box"`` (continuous (alpha, psi) targets [rad], rate-limited
    to one grid step per decision), ``observation`` ``"discrete"`` or ``"box"`` with the Box
    ``features`` (default alpha, psi, beta), as :class:`kitetow.env.KiteTowEnv` takes them.
    ``scale_action`` (Box actions only): the algorithm sees ``Box(-1, 1)``, mapped onto the
    (alpha, psi) bounds before each step.

    Environment ``i`` is seeded with ``seed + i`` at the next reset (SB3's ``VecEnv.seed``
    convention, which a model's ``set_random_seed`` also uses); every environment then equals
    ``KiteTowEnv(...).reset(seed=seed + i)`` step for step, across its autoresets. Episodes
    that end are reset in the same step (stable-baselines3's convention: ``infos[i]`` holds
    ``terminal_observation``); the float64 values of every step are in ``last_info``.
    """
    if isinstance(n_envs, bool) or int(n_envs) != n_envs or n_envs < 1:
        raise ValueError(f"n_envs = {n_envs!r}: must be an integer >= 1")
    if task not in TASKS:
        raise ValueError(f"task = {task!r}: valid: {', '.join(TASKS)}")
    if action not in ACTIONS:
        raise ValueError(f"action = {action!r}: valid: {', '.join(ACTIONS)}")
    if scale_action and action != "box":
        raise ValueError(f"scale_action: action = {action!r} is not 'box' (nothing to scale)")
    if task == "pump":
        if (observation, features) != ("box", None):
            raise ValueError(
                f"task = 'pump': observation = {observation!r}, features = {features!r}: the "
                "pumping env has one Box observation (expected 'box', None)"
            )
        sb3()
        from kitetow.vector_env.sb3 import KitePumpVecEnv

        return KitePumpVecEnv(
            int(n_envs), config, seed=int(seed), action=action, scale_action=scale_action
        )
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation = {observation!r}: valid: {', '.join(OBSERVATIONS)}")
    sb3()
    from kitetow.vector_env.sb3 import KiteTowVecEnv

    kwargs: dict[str, Any] = {"observation": observation, "action": action}
    if observation == "box" and features is not None:
        kwargs["features"] = tuple(features)
    return KiteTowVecEnv(int(n_envs), config, seed=int(seed), scale_action=scale_action, **kwargs)
