"""The networks' input layer for Box observations: each feature mapped from its bounds.

The Box observations of the environments are in SI units (angles of ~0.2 rad next to heights
of ~40 m and tensions of ~1e4 N), and SB3's default input layer only flattens them. A network
with tanh units (PPO's default) then starts saturated by the largest features.
:class:`BoundsScaledExtractor` maps feature i affinely from its observation bounds
[low_i, high_i] to [-1, 1] inside the model: the map is a fixed function of the observation
space, so it needs no running statistics, is saved with the model and applies the same in
training, in ``predict`` and after loading. Features with an infinite bound pass unchanged.

This module imports torch; :mod:`kitetow.deeprl.algos` imports it only after checking the
optional extra.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


def bounds_affine(space: spaces.Box) -> tuple[np.ndarray, np.ndarray]:
    """``(centre, half_width)`` of each flattened feature of ``space`` (float64); a feature
    with an infinite or empty range gets ``(0, 1)``, the identity."""
    low = np.asarray(space.low, dtype=np.float64).ravel()
    high = np.asarray(space.high, dtype=np.float64).ravel()
    ok = np.isfinite(low) & np.isfinite(high) & (high > low)
    lo, hi = np.where(ok, low, -1.0), np.where(ok, high, 1.0)
    return 0.5 * (hi + lo), 0.5 * (hi - lo)


class BoundsScaledExtractor(BaseFeaturesExtractor):
    """Flatten a Box observation and map each feature from [low, high] to [-1, 1]."""

    def __init__(self, observation_space: spaces.Box) -> None:
        if not isinstance(observation_space, spaces.Box):
            raise TypeError(
                f"BoundsScaledExtractor needs a Box observation space, got {observation_space}"
            )
        super().__init__(observation_space, get_flattened_obs_dim(observation_space))
        centre, half = bounds_affine(observation_space)
        self.flatten = torch.nn.Flatten()
        self.register_buffer("centre", torch.as_tensor(centre, dtype=torch.float32))
        self.register_buffer("half_width", torch.as_tensor(half, dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return (self.flatten(observations) - self.centre) / self.half_width
