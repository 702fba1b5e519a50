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

from kitetow._jit import njit_inline

STATE_SIZE = 4
_TWO_PI = 6.283185307179586
_INV_2_53 = 1.0 / 9007199254740992.0


def seed_states(seed: int | np.random.SeedSequence, n: int) -> NDArray[np.uint64]:
    """Return ``n`` independent generator states, shape ``(n, 4)``, spawned from ``seed``."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    states = np.empty((n, STATE_SIZE), dtype=np.uint64)
    for i, child in enumerate(ss.spawn(n)):
        words = child.generate_state(STATE_SIZE, dtype=np.uint64)
        if not words.any():  # the all-zero state is the one fixed point of xoshiro
            words[0] = np.uint64(0x9E3779B97F4A7C15)
        states[i] = words
    return states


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
