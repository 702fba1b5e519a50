"""One place for the numba compilation flags of every kernel in the package.

``fastmath`` is off. ``contract`` (FMA fusion) and ``arcp`` let LLVM round differently in different
compilation contexts: the same trainer step inlined into two specialisations (e.g. from a
checkpoint in a fresh process) then differed in the last bit, which broke the bit-exact
resume test in CI. ``nnan``/``ninf`` would also let LLVM delete the NaN checks
that turn a numerical blow-up into a status code, and ``reassoc`` would make results depend on
vectorisation choices. ``contract`` (fused multiply-add) and ``arcp`` (reciprocal) are safe for
reproducibility on one machine and measurably faster.

Set ``NUMBA_DISABLE_JIT=1`` to run every kernel as plain Python (the slow reference path used by
``tests/physics/test_reference_path.py``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

#: Flags for every scalar kernel (physics step, wind samplers, RL updates).
JIT_FLAGS: dict[str, Any] = {
    "cache": True,
    "nogil": True,
    "fastmath": False,
    "error_model": "numpy",
}


def _stable_identity(dispatcher: Any, func: Callable[..., Any]) -> Any:
    """Give ``dispatcher`` a UUID derived from its qualified name.

    Kernels take other kernels (integrator steps, wind samplers) as arguments, so their cache
    keys contain dispatcher types. numba identifies a dispatcher across processes by a UUID
    that is random per process: a cached kernel would then never match its own cache entry in
    a new process, recompile every time, and can fail to save its index ("underlying object has
    vanished", numba issues #9348, #6251). A UUID fixed by module and name makes the unpickled
    key resolve to the live module-level dispatcher. Uses numba's ``_set_uuid`` (private; if it
    ever disappears this degrades to numba's default behaviour).
    """
    set_uuid = getattr(dispatcher, "_set_uuid", None)
    if set_uuid is not None and not isinstance(dispatcher, type):
        with contextlib.suppress(AssertionError):  # it already has one
            set_uuid(f"kitetow:{func.__module__}.{func.__qualname__}")
    return dispatcher


def njit(func: F) -> F:
    """Compile ``func`` with the package-wide flags."""
    return _stable_identity(numba.njit(**JIT_FLAGS)(func), func)


def njit_inline(func: F) -> F:
    """Compile ``func`` with the package-wide flags, inlined at numba-IR level into callers.

    Used for every function called inside the physics step (equations, integrators, wind
    samplers, random numbers). Without it numba emits a real call per step that also
    increments and decrements the reference counts of every array argument; inlined, the
    reference counting is pruned and LLVM optimises the whole step as one body (measured:
    about 3x faster steps).
    """
    return _stable_identity(numba.njit(inline="always", **JIT_FLAGS)(func), func)


def njit_parallel(func: F) -> F:
    """Compile ``func`` with the package-wide flags and ``parallel=True`` (prange loops)."""
    return _stable_identity(numba.njit(parallel=True, **JIT_FLAGS)(func), func)
