"""Exploration noise of the off-policy Box algorithms (``deeprl.action_noise``).

stable-baselines3's ``NormalActionNoise`` draws from numpy's process-wide generator, and its
``VectorizedActionNoise`` deep-copies one noise per environment, so with a seeded generator
every environment would get the same noise. :class:`GaussianActionNoise` draws the noise of
all the environments from one explicit ``numpy.random.Generator``; it is saved with the model
(its generator's state included), so a run that resumes from a checkpoint continues the
stream. This module imports stable-baselines3: import it only where the extra is present.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.noise import VectorizedActionNoise

#: Tag of the noise stream in its SeedSequence (after the run's seed).
NOISE_TAG = 0x6E6F697365  # "noise"


class GaussianActionNoise(VectorizedActionNoise):
    """White Gaussian noise of standard deviation ``sigma`` (one number, or one per action)
    in the algorithm's scaled action space [-1, 1] (where stable-baselines3 adds it, then
    clips to [-1, 1]), i.e. ``sigma`` times each action's half range, for ``n_envs``
    environments of ``dim`` actions, from the stream ``SeedSequence([seed, NOISE_TAG])``."""

    def __init__(self, sigma: float | tuple[float, ...], n_envs: int, dim: int, seed: int) -> None:
        # not VectorizedActionNoise.__init__: no per-environment copies of one noise
        s = np.asarray(sigma, dtype=np.float64)
        if s.ndim > 1 or (s.ndim == 1 and s.shape[0] != dim):
            raise ValueError(f"sigma = {sigma!r}: one number or {dim}, one per action")
        self.sigma = float(s) if s.ndim == 0 else s
        self.n_envs = int(n_envs)
        self.dim = int(dim)
        self.generator = np.random.default_rng(np.random.SeedSequence([int(seed), NOISE_TAG]))

    def __call__(self) -> NDArray[np.float64]:
        return self.sigma * self.generator.standard_normal((self.n_envs, self.dim))

    def reset(self, indices: object = None) -> None:
        """White noise has no state to reset at an episode's end."""

    def __repr__(self) -> str:
        sigma = self.sigma if isinstance(self.sigma, float) else self.sigma.tolist()
        return f"GaussianActionNoise(sigma={sigma}, n_envs={self.n_envs}, dim={self.dim})"
