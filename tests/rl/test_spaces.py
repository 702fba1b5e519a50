"""Observation discretisation (spec 3.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kitetow.config import Config
from kitetow.constants import DEG
from kitetow.rl.spaces import ObservationSpace, beta_bin, flat_index

SPACE = ObservationSpace.from_config(Config())


def test_paper_sizes() -> None:
    assert (SPACE.n_alpha, SPACE.n_psi, SPACE.n_beta) == (8, 11, 9)
    assert SPACE.n_states == 792
    np.testing.assert_array_equal(SPACE.beta_edges, np.linspace(-math.pi / 2, math.pi / 2, 10))
    np.testing.assert_allclose(SPACE.beta_centres / DEG, np.arange(-80.0, 81.0, 20.0))


def test_sizes_follow_config() -> None:
    d = Config().model_dump()
    d["observation"]["n_beta_bins"] = 14
    d["control"]["psi_step_deg"] = 5.0
    sp = ObservationSpace.from_config(Config.model_validate(d))
    assert (sp.n_alpha, sp.n_psi, sp.n_beta, sp.n_states) == (8, 7, 14, 8 * 7 * 14)


@pytest.mark.parametrize(
    ("beta_deg", "expected"),
    [
        (-90.0, 0),
        (-89.999, 0),
        (-69.9999, 1),
        (-70.0001, 0),
        (-10.0, 4),
        (0.0, 4),
        (9.99999, 4),
        (10.0001, 5),
        (69.999, 7),
        (70.0001, 8),
        (89.9999, 8),
        (90.0, 8),  # exactly +90 deg: the last bin (the original code overflows here)
        (-120.0, 0),  # clamped
        (135.0, 8),
    ],
)
def test_beta_bins(beta_deg: float, expected: int) -> None:
    beta = (
        math.pi / 2 if beta_deg == 90.0 else (-math.pi / 2 if beta_deg == -90.0 else beta_deg * DEG)
    )
    assert beta_bin(beta, SPACE.beta_edges) == expected
    assert SPACE.bin(beta) == expected


def test_plus_90_from_arcsin_of_one() -> None:
    # sin(beta) = 1 is what the physics stores for a purely vertical relative wind
    assert SPACE.bin(float(np.arcsin(1.0))) == 8
    assert SPACE.bin(float(np.arcsin(-1.0))) == 0


def test_edges_exact_on_the_grid() -> None:
    # an edge belongs to the bin above it (edge_k <= beta < edge_k+1)
    for k, e in enumerate(SPACE.beta_edges[:-1]):
        assert beta_bin(float(e), SPACE.beta_edges) == k
        assert beta_bin(float(np.nextafter(e, -np.inf)), SPACE.beta_edges) == max(k - 1, 0)


def test_nan_goes_to_bin_zero() -> None:
    assert beta_bin(float("nan"), SPACE.beta_edges) == 0


def test_vectorised_bins() -> None:
    b = np.array([[-1.6, 0.0], [0.2, 1.6]])
    np.testing.assert_array_equal(SPACE.bin(b), [[0, 4], [5, 8]])


def test_flat_index_formula_and_inverse() -> None:
    seen = set()
    for ia in range(8):
        for ip in range(11):
            for ib in range(9):
                s = SPACE.index(ia, ip, ib)
                assert s == ib + 9 * (ip + 11 * ia)
                assert s == flat_index(ia, ip, ib, 11, 9)
                assert SPACE.unravel(s) == (ia, ip, ib)
                seen.add(s)
    assert seen == set(range(792))
    ia, ip, ib = SPACE.unravel(np.arange(792))
    np.testing.assert_array_equal(ib + 9 * (ip + 11 * ia), np.arange(792))


def test_observe_combines_indices_and_bin() -> None:
    assert SPACE.observe(7, 5, 0.0) == 4 + 9 * (5 + 11 * 7)
    assert SPACE.observe(0, 0, math.pi / 2) == 8


def test_out_of_range_indices_raise() -> None:
    with pytest.raises(ValueError, match="i_psi = 11"):
        SPACE.index(0, 11, 0)
    with pytest.raises(ValueError, match="out of range"):
        SPACE.unravel(792)
