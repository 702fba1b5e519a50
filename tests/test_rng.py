"""The compiled SeedSequence equals numpy's, word for word."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kitetow._rng import kernel_stream, kernel_streams, seed_sequence_state

_WORD = st.integers(0, 2**32 - 1)


@settings(max_examples=200, deadline=None)
@given(entropy=st.lists(_WORD, min_size=4, max_size=4), key=st.lists(_WORD, max_size=3))
def test_seed_sequence_state_equals_numpy(entropy: list[int], key: list[int]) -> None:
    """Four 32-bit entropy words and a spawn key of 32-bit words (the assembled entropy is
    their concatenation, as numpy assembles it when the entropy fills the pool)."""
    want = np.random.SeedSequence(entropy, spawn_key=tuple(key)).generate_state(4, np.uint64)
    if not want.any():
        want[0] = np.uint64(0x9E3779B97F4A7C15)
    got = np.empty(4, dtype=np.uint64)
    seed_sequence_state(np.array(entropy + key, dtype=np.uint64), got)
    np.testing.assert_array_equal(got, want)


def test_kernel_stream_is_the_first_spawned_child() -> None:
    """``kernel_stream`` = the generate_state of SeedSequence(entropy drawn from the
    generator, spawn_key=(0,)), and it advances the generator by those draws only, also
    when the generator holds a buffered 32-bit half-word (the raw-output shortcut must not
    be taken then) and for a bit generator other than PCG64."""
    gen, ref = np.random.default_rng(4), np.random.default_rng(4)
    for k in range(60):
        if k % 7 == 3:  # one 32-bit draw: PCG64 keeps the other half for the next
            assert gen.integers(0, 2**32, dtype=np.uint32) == ref.integers(
                0, 2**32, dtype=np.uint32
            )
        got = kernel_stream(gen)
        entropy = ref.integers(0, 2**32, size=4, dtype=np.uint64).tolist()
        want = np.random.SeedSequence(entropy, spawn_key=(0,)).generate_state(4, np.uint64)
        np.testing.assert_array_equal(got, want)
        assert got.dtype == np.uint64
        assert got.shape == (4,)
    assert gen.integers(0, 2**62) == ref.integers(0, 2**62)
    mt, mt_ref = (
        np.random.Generator(np.random.MT19937(3)),
        np.random.Generator(np.random.MT19937(3)),
    )
    entropy = mt_ref.integers(0, 2**32, size=4, dtype=np.uint64).tolist()
    np.testing.assert_array_equal(
        kernel_stream(mt),
        np.random.SeedSequence(entropy, spawn_key=(0,)).generate_state(4, np.uint64),
    )


@pytest.mark.parametrize("half_word", [False, True])
def test_kernel_streams_equal_kernel_stream_calls_in_a_row(half_word: bool) -> None:
    """M streams drawn at once = M kernel_stream calls, and the generator goes on the same."""
    gen, ref = np.random.default_rng(11), np.random.default_rng(11)
    if half_word:  # a buffered 32-bit half: the draws go through integers
        gen.integers(0, 2**32, dtype=np.uint32)
        ref.integers(0, 2**32, dtype=np.uint32)
    got = kernel_streams(gen, 16)
    want = np.stack([kernel_stream(ref) for _ in range(16)])
    np.testing.assert_array_equal(got, want)
    assert got.shape == (16, 4)
    assert gen.integers(0, 2**62) == ref.integers(0, 2**62)


def test_seed_sequence_state_needs_a_full_pool() -> None:
    """Fewer than 4 entropy words (numpy pads them; the compiled copy does not): an error."""
    with pytest.raises(ValueError, match="at least 4 words"):
        seed_sequence_state(np.zeros(3, dtype=np.uint64), np.empty(4, dtype=np.uint64))
