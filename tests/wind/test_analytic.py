"""Analytic winds: profile values, noise statistics, per-stream determinism, factory errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kitetow._rng import normal, normal_pair, seed_states, uniform
from kitetow.config import LogNoiseWindConfig, LogWindConfig
from kitetow.wind import ConstantWind, LinearWind, LogNoiseWind, LogWind, make_wind, wind_kinds


def test_constant_and_linear_profiles() -> None:
    assert np.allclose(
        ConstantWind((12.0, 1.0, -0.5)).velocity(3.0, -7.0, 2.0, 30.0), [12.0, 1.0, -0.5]
    )
    lin = LinearWind(8.0, 0.14)
    assert np.allclose(lin.velocity(0.0, 0.0, 0.0, 50.0), [8.0 + 7.0, 0.0, 0.0])


def test_log_profile_and_its_floor() -> None:
    w = LogWind(2.4, 0.1)
    assert w.velocity(0, 0, 0, 50.0)[0] == pytest.approx(2.4 * math.log(500.0))
    assert w.velocity(0, 0, 0, 0.05)[0] == 0.0  # below the roughness length: no wind
    with pytest.raises(ValueError, match="z0 must be > 0"):
        LogWind(2.4, 0.0)


def test_lognoise_statistics_and_streams() -> None:
    w = LogNoiseWind(2.4, 0.1, (1.5, 0.1, 0.2))
    rng = seed_states(3, 1)[0]
    samples = np.array([w.kernel(w.data, rng, 0.0, 0.0, 0.0, 50.0) for _ in range(20000)])
    mean = 2.4 * math.log(500.0)
    assert samples[:, 0].mean() == pytest.approx(mean, abs=4 * 1.5 / math.sqrt(20000))
    assert samples.std(axis=0) == pytest.approx([1.5, 0.1, 0.2], rel=0.03)
    # same stream state, same numbers; independent streams differ
    a, b = seed_states(9, 2)
    a2 = a.copy()
    x = [w.kernel(w.data, a, 0.0, 0.0, 0.0, 10.0) for _ in range(5)]
    y = [w.kernel(w.data, a2, 0.0, 0.0, 0.0, 10.0) for _ in range(5)]
    z = [w.kernel(w.data, b, 0.0, 0.0, 0.0, 10.0) for _ in range(5)]
    assert x == y
    assert x != z


def test_rng_uniform_and_normal_moments() -> None:
    s = seed_states(0, 1)[0]
    u = np.array([uniform(s) for _ in range(50000)])
    n = np.array([normal(s) for _ in range(50000)])
    assert u.min() >= 0.0
    assert u.max() < 1.0
    assert u.mean() == pytest.approx(0.5, abs=0.01)
    assert n.mean() == pytest.approx(0.0, abs=0.02)
    assert n.std() == pytest.approx(1.0, abs=0.02)
    pairs = np.array([normal_pair(s) for _ in range(25000)])
    assert pairs.mean(axis=0) == pytest.approx([0.0, 0.0], abs=0.02)
    assert pairs.std(axis=0) == pytest.approx([1.0, 1.0], abs=0.02)
    assert abs(np.corrcoef(pairs.T)[0, 1]) < 0.03


def test_factory_builds_every_analytic_kind_and_rejects_unknown() -> None:
    assert isinstance(make_wind(LogWindConfig()), LogWind)
    assert isinstance(make_wind(LogNoiseWindConfig()), LogNoiseWind)
    assert {"constant", "linear", "log", "lognoise", "gridded"} <= set(wind_kinds())

    class Fake:
        kind = "hurricane"

    with pytest.raises(ValueError, match="unknown wind kind 'hurricane'; valid: "):
        make_wind(Fake())
