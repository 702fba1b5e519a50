"""The networks' input layer: Box features mapped from their bounds to [-1, 1]."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from gymnasium import spaces

from kitetow.deeprl.algos import load_model, make_model
from kitetow.deeprl.envs import make_sb3_vec_env
from kitetow.deeprl.features import BoundsScaledExtractor

from .conftest import tiny_config


def test_bounds_map_to_plus_minus_one_and_infinite_ones_pass() -> None:
    low = np.array([0.1, -50.0, -np.inf, 3.0], dtype=np.float32)
    high = np.array([0.35, 50.0, np.inf, 3.0], dtype=np.float32)
    ext = BoundsScaledExtractor(spaces.Box(low, high, dtype=np.float32))
    x = torch.tensor([[0.1, -50.0, 7.0, 3.0], [0.35, 50.0, -2.0, 3.0], [0.225, 25.0, 0.0, 3.0]])
    y = ext(x).numpy()
    np.testing.assert_allclose(y[0], [-1.0, -1.0, 7.0, 3.0], atol=1e-6)
    np.testing.assert_allclose(y[1], [1.0, 1.0, -2.0, 3.0], atol=1e-6)
    np.testing.assert_allclose(y[2], [0.0, 0.5, 0.0, 3.0], atol=1e-6)
    with pytest.raises(TypeError, match="Box"):
        BoundsScaledExtractor(spaces.Discrete(3))  # type: ignore[arg-type]


@pytest.mark.parametrize("scale", [True, False])
def test_model_input_layer_follows_the_option(tmp_path: Path, scale: bool) -> None:
    features = ["alpha", "psi", "beta", "kite_height", "kite_vz"]
    config = tiny_config("ppo", features=features, scale_observation=scale)
    venv = make_sb3_vec_env(config, 1, 7, "discrete", "box", features=tuple(features))
    model = make_model(config, venv)
    assert isinstance(model.policy.features_extractor, BoundsScaledExtractor) == scale
    obs = venv.reset()
    model.save(tmp_path / "m.zip")
    again = load_model(config, tmp_path / "m.zip")
    assert isinstance(again.policy.features_extractor, BoundsScaledExtractor) == scale
    for det in (True,):
        a, _ = model.predict(obs, deterministic=det)
        b, _ = again.predict(obs, deterministic=det)
        np.testing.assert_array_equal(a, b)
    if scale:  # the first layer sees the bounded features, not the SI values
        h = model.policy.features_extractor(torch.as_tensor(obs))
        assert float(h.abs().max()) <= 1.0 + 1e-6
    venv.close()
