"""``KiteTowVectorEnv``: N environments of ``kitetow/KiteTow-v0`` in one compiled call per step.

A Gymnasium 1.x :class:`~gymnasium.vector.VectorEnv` over the kernels of the single
environment (:mod:`kitetow.env`): every ``step`` is ONE call of a compiled kernel that applies
the N actions (:func:`kitetow.env.set_controls`), integrates the N decision intervals, in
parallel over the cores, and computes the N rewards and observations
(:func:`kitetow.env.step_result`); the environments that must restart do so inside the same
call (:func:`kitetow.rl.episode.reset_env`, :func:`kitetow.env.reset_result`). The physics
goes through the SIMD batch kernel
(:func:`~kitetow.physics.batch.integrate_interval_batch`, chunks of 16 environments) when
:func:`~kitetow.physics.batch.batch_mode` accepts the wind and the integrator and
N >= :data:`~kitetow.rl.trainer.BATCH_MIN_ENVS`, else through the scalar
:func:`~kitetow.physics.decision.integrate_interval`, one environment per iteration of a
parallel loop. Each environment touches only its own row, so results do not depend on the
number of threads.

Environment i behaves as ``KiteTowEnv(...).reset(seed=seed + i)`` step for step: it owns a numpy
Generator seeded like the single environment's ``np_random``, and every episode start takes a
fresh kernel stream from it (:func:`kitetow.env.kernel_stream`). The streams are drawn ahead,
16 at a time (:func:`kitetow.env.kernel_streams`, the same streams in the same order), so
the compiled step restarts an environment and takes its next stream by itself; a ``reset()``
without a new seed takes the next one too.

>>> import gymnasium as gym
>>> import kitetow
>>> envs = gym.make_vec("kitetow/KiteTow-v0", num_envs=64, vectorization_mode="vector_entry_point")
>>> obs, info = envs.reset(seed=0)
>>> obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

The pumping task has its vector environment too: :class:`KitePumpVectorEnv`
(``gym.make_vec("kitetow/KitePump-v0", num_envs=N, vectorization_mode="vector_entry_point")``),
N copies of ``kitetow/KitePump-v0`` stepped through the single environment's compiled step.

Modules: ``kernels`` (the compiled steps, the modes), ``base`` (:class:`CompiledVectorEnv`:
seeding, reset masks, autoreset, final observations, shared by both tasks), ``environment``
(:class:`KiteTowVectorEnv`) and ``pump`` (:class:`KitePumpVectorEnv`); ``sb3`` is the
stable-baselines3 ``VecEnv`` on them. This package re-exports the names of the first four.
"""

from __future__ import annotations

from kitetow.vector_env.base import CompiledVectorEnv
from kitetow.vector_env.environment import KiteTowVectorEnv
from kitetow.vector_env.kernels import (
    BATCH_MIN_ENVS,
    MODE_IDLE,
    MODE_RESET,
    MODE_STEP,
    pump_vector_step,
    vector_step,
    vector_step_batch,
)
from kitetow.vector_env.pump import KitePumpVectorEnv

__all__ = [
    "BATCH_MIN_ENVS",
    "MODE_IDLE",
    "MODE_RESET",
    "MODE_STEP",
    "CompiledVectorEnv",
    "KitePumpVectorEnv",
    "KiteTowVectorEnv",
    "pump_vector_step",
    "vector_step",
    "vector_step_batch",
]
