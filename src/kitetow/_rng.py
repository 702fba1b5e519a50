"""Explicit-state random numbers for compiled kernels.

Numba's ``np.random`` inside ``@njit`` code keeps one hidden stream per thread, so results
would depend on how work is spread over threads. Every kernel here instead receives the state
of its own generator, a ``uint64[4]`` array, and advances it in place: one stream per
environment, independent of the thread count.

The generator is xoshiro256** (Blackman & Vigna, "Scrambled linear pseudorandom number
generators", ACM TOMS 2021), seeded from :class:`numpy.random.SeedSequence` so that one seed
in the config spawns independent streams. Normal deviates use the Box-Muller transform.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kitetow._jit import njit, njit_inline

STATE_SIZE = 4
#: Replaces an all-zero state, the one fixed point of xoshiro (the golden-ratio constant).
_NONZERO_WORD = np.uint64(0x9E3779B97F4A7C15)
_TWO_PI = 6.283185307179586
_INV_2_53 = 1.0 / 9007199254740992.0


def seed_states(seed: int | np.random.SeedSequence, n: int) -> NDArray[np.uint64]:
    """Return ``n`` independent generator states, shape ``(n, 4)``, spawned from ``seed``."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    states = np.empty((n, STATE_SIZE), dtype=np.uint64)
    for i, child in enumerate(ss.spawn(n)):
        words = child.generate_state(STATE_SIZE, dtype=np.uint64)
        if not words.any():  # the all-zero state is the one fixed point of xoshiro
            words[0] = _NONZERO_WORD
        states[i] = words
    return states


# numpy's SeedSequence (M. O'Neill's seed_seq hash on a pool of 4 uint32 words), compiled, for
# entropy given as uint32 words: the state words it generates, equal to
# ``SeedSequence(...).generate_state(4, np.uint64)`` (tests/test_rng.py). uint32 arithmetic
# is done in uint64 and masked after every operation.
_M32 = np.uint64(0xFFFFFFFF)
_INIT_A, _MULT_A = np.uint64(0x43B0D7E5), np.uint64(0x931E8875)
_INIT_B, _MULT_B = np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
_MIX_L, _MIX_R = np.uint64(0xCA01F9DD), np.uint64(0x4973F715)
_XSHIFT = np.uint64(16)
_POOL = 4


@njit_inline
def _hashmix(value: np.uint64, hc: np.uint64) -> tuple[np.uint64, np.uint64]:
    """(hashed value, next hash constant)."""
    value = value ^ hc
    hc = (hc * _MULT_A) & _M32
    value = (value * hc) & _M32
    return value ^ (value >> _XSHIFT), hc


@njit_inline
def _mix(x: np.uint64, y: np.uint64) -> np.uint64:
    r = ((_MIX_L * x) - (_MIX_R * y)) & _M32
    return r ^ (r >> _XSHIFT)


@njit
def seed_sequence_state(entropy: NDArray[np.uint64], out: NDArray[np.uint64]) -> None:
    """The ``out.size`` uint64 words of ``SeedSequence``'s ``generate_state`` for the assembled
    entropy ``entropy`` (uint32 values: the words of the entropy, then of the spawn key; at
    least the pool size of 4), with the all-zero state replaced as in :func:`seed_states`."""
    if entropy.shape[0] < _POOL:
        raise ValueError("seed_sequence_state: the assembled entropy needs at least 4 words")
    pool = np.empty(_POOL, dtype=np.uint64)
    hc = _INIT_A
    for i in range(_POOL):
        pool[i], hc = _hashmix(entropy[i], hc)
    for i_src in range(_POOL):
        for i_dst in range(_POOL):
            if i_src != i_dst:
                h, hc = _hashmix(pool[i_src], hc)
                pool[i_dst] = _mix(pool[i_dst], h)
    for i_src in range(_POOL, entropy.shape[0]):
        for i_dst in range(_POOL):
            h, hc = _hashmix(entropy[i_src], hc)
            pool[i_dst] = _mix(pool[i_dst], h)
    hb = _INIT_B
    nonzero = False
    for i in range(out.shape[0]):
        w = np.uint64(0)
        for half in range(2):  # little-endian pairs of uint32 words
            v = pool[(2 * i + half) % _POOL] ^ hb
            hb = (hb * _MULT_B) & _M32
            v = (v * hb) & _M32
            v = v ^ (v >> _XSHIFT)
            w |= v << np.uint64(32 * half)
        out[i] = w
        nonzero = nonzero or w != 0
    if not nonzero:
        out[0] = _NONZERO_WORD


@njit_inline
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit_inline
def next_u64(s: NDArray[np.uint64]) -> np.uint64:
    """Advance the state ``s`` (uint64[4]) and return 64 random bits."""
    result = _rotl(s[1] * np.uint64(5), 7) * np.uint64(9)
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@njit_inline
def uniform(s: NDArray[np.uint64]) -> float:
    """A float64 uniform on [0, 1) from the top 53 bits."""
    return float(next_u64(s) >> np.uint64(11)) * _INV_2_53


@njit_inline
def integer(s: NDArray[np.uint64], n: int) -> int:
    """A uniform integer on [0, n) (n <= 2**32; the modulo bias is below 2**-32)."""
    return int(np.int64((next_u64(s) >> np.uint64(32)) % np.uint64(n)))  # int64 in kernels


@njit_inline
def normal(s: NDArray[np.uint64]) -> float:
    """A standard normal deviate (Box-Muller; one of the pair is used)."""
    u1 = 1.0 - uniform(s)  # in (0, 1], so the log is finite
    u2 = uniform(s)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(_TWO_PI * u2)


@njit_inline
def normal_pair(s: NDArray[np.uint64]) -> tuple[float, float]:
    """Two independent standard normal deviates (Marsaglia's polar method: no trigonometry,
    one logarithm and one square root per pair; 1.27 pairs of uniforms on average)."""
    while True:
        u = 2.0 * uniform(s) - 1.0
        v = 2.0 * uniform(s) - 1.0
        q = u * u + v * v
        if 0.0 < q < 1.0:
            break
    f = np.sqrt(-2.0 * np.log(q) / q)
    return u * f, v * f


@njit
def _streams_from_raw(raw: NDArray[np.uint64], out: NDArray[np.uint64]) -> None:
    """``out[j]`` = the kernel stream of the entropy words (low half, high half) of the raw
    64-bit outputs ``raw[2j]``, ``raw[2j + 1]`` (the four uint32 draws
    ``integers(0, 2**32, size=4)`` of a PCG64 generator with no buffered half-word), spawn
    key (0,)."""
    entropy = np.empty(5, dtype=np.uint64)
    entropy[4] = 0  # the spawn key (0,)
    for j in range(out.shape[0]):
        for k in range(2):
            entropy[2 * k] = raw[2 * j + k] & _M32
            entropy[2 * k + 1] = raw[2 * j + k] >> np.uint64(32)
        seed_sequence_state(entropy, out[j])


def kernel_streams(generator: np.random.Generator, m: int) -> NDArray[np.uint64]:
    """The next ``m`` kernel streams of ``generator``, shape (m, 4): the same as ``m`` calls of
    :func:`kernel_stream` in a row, the generator advanced as by them."""
    out = np.empty((m, STATE_SIZE), dtype=np.uint64)
    bitgen = generator.bit_generator
    if type(bitgen) is np.random.PCG64 and not bitgen.state["has_uint32"]:
        _streams_from_raw(bitgen.random_raw(2 * m), out)
        return out
    entropy = np.zeros(5, dtype=np.uint64)  # the last word: the spawn key (0,)
    for j in range(m):
        entropy[:4] = generator.integers(0, 2**32, size=4, dtype=np.uint64)
        seed_sequence_state(entropy, out[j])
    return out


def kernel_stream(generator: np.random.Generator) -> NDArray[np.uint64]:
    """A fresh uint64[4] kernel stream (this module's xoshiro256**) seeded from ``generator``.

    Draws 128 bits of entropy from ``generator`` (the env's ``np_random``) as
    ``generator.integers(0, 2**32, size=4, dtype=np.uint64)`` and spawns one xoshiro256**
    state from them: the first spawned child of ``SeedSequence(entropy)``, i.e.
    ``seed_states(SeedSequence(entropy), 1)[0]``, computed by the compiled
    :func:`seed_sequence_state` (numpy's SeedSequence costs ~50 us per episode in Python).

    For a PCG64 generator (gymnasium's) with no buffered 32-bit half-word, those four draws are
    the low and high halves of the next two raw outputs; they are taken as such
    (``random_raw``, same values and the same advance of the generator, ~2.5 us instead of
    the ~9 us through ``integers``). Any other generator or state goes through ``integers``.
    """
    return kernel_streams(generator, 1)[0]
