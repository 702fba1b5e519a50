"""One place for the numba compilation flags of every kernel in the package.

``fastmath`` is deliberately limited: ``nnan``/``ninf`` would let LLVM delete the NaN checks
that turn a numerical blow-up into a status code, and ``reassoc`` would make results depend on
vectorisation choices. ``contract`` (fused multiply-add) and ``arcp`` (reciprocal) are safe for
reproducibility on one machine and measurably faster.

Set ``NUMBA_DISABLE_JIT=1`` to run every kernel as plain Python (the slow reference path used by
``tests/physics/test_reference_path.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

#: Flags for every scalar kernel (physics step, wind samplers, RL updates).
JIT_FLAGS: dict[str, Any] = {
    "cache": True,
    "nogil": True,
    "fastmath": {"contract", "arcp"},
    "error_model": "numpy",
}


def njit(func: F) -> F:
    """Compile ``func`` with the package-wide flags."""
    return numba.njit(**JIT_FLAGS)(func)


def njit_inline(func: F) -> F:
    """Compile ``func`` with the package-wide flags, inlined at numba-IR level into callers.

    Used for every function called inside the physics step (equations, integrators, wind
    samplers, random numbers). Without it numba emits a real call per step that also
    increments and decrements the reference counts of every array argument; inlined, the
    reference counting is pruned and LLVM optimises the whole step as one body (measured:
    about 3x faster steps).
    """
    return numba.njit(inline="always", **JIT_FLAGS)(func)


def njit_parallel(func: F) -> F:
    """Compile ``func`` with the package-wide flags and ``parallel=True`` (prange loops)."""
    return numba.njit(parallel=True, **JIT_FLAGS)(func)
