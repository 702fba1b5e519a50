"""One place for the numba compilation flags of every kernel in the package.

``fastmath`` is deliberately limited: ``nnan``/``ninf`` would let LLVM delete the NaN checks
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


# ----------------------------------------------------------------------------- inlined calls
# Kernels receive the integrator step and the wind sampler as dispatcher arguments. numba's
# ``inline="always"`` acts only on calls to global (or closure) dispatchers, so ``step(...)``
# on an argument compiles to a real call: for the physics step that meant ~35 arguments and a
# returned tuple going through the stack every step, and a loop that LLVM cannot vectorise.
# ``call_step(step, ...)`` / ``call_wind(wind, ...)`` are overloaded with ``inline="always"``:
# at typing time the implementation for a given dispatcher is a forwarder that calls it as a
# *global*, so the untyped inliner pastes its body (and, recursively, the bodies it calls
# the same way) into the kernel. Without JIT they are plain calls.


def _def(name: str, n_args: int, body: str, ns: dict[str, Any]) -> Callable[..., Any]:
    """``def name(f, a0, ..., a{n-1}): return <body>(a0, ...)`` compiled in namespace ``ns``."""
    args = ", ".join(f"a{i}" for i in range(n_args))
    exec(f"def {name}(f, {args}):\n    return {body}({args})\n", ns)
    return ns[name]  # type: ignore[no-any-return,unused-ignore]


def _make_inlining_call(n_args: int, name: str) -> Callable[..., Any]:
    """A function ``name(f, a0, ..., a{n-1})`` = ``f(a0, ...)`` whose numba implementation for
    a dispatcher ``f`` calls it as a global (so its body is inlined when it is ``inline``)."""
    from numba.core import types
    from numba.extending import overload

    stub = _def(name, n_args, "f", {})
    stub.__module__ = __name__
    stub.__doc__ = f"``f(a0, ..., a{n_args - 1})`` with the body of ``f`` inlined."
    forwarders: dict[int, Callable[..., Any]] = {}
    generic = _def("fwd", n_args, "f", {})

    def select(f: Any, *args: Any) -> Callable[..., Any] | None:
        if isinstance(f, types.Dispatcher):
            disp = f.dispatcher
            if id(disp) not in forwarders:
                forwarders[id(disp)] = _def("fwd", n_args, "TARGET", {"TARGET": disp})
            return forwarders[id(disp)]
        return generic

    ns: dict[str, Any] = {"select": select}
    args = ", ".join(f"a{i}" for i in range(n_args))
    exec(f"def typer(f, {args}):\n    return select(f, {args})\n", ns)
    options = {k: v for k, v in JIT_FLAGS.items() if k != "cache"}  # inlined: nothing to cache
    overload(stub, inline="always", jit_options=options)(ns["typer"])  # type: ignore[arg-type]
    return stub


#: ``call_step(step, p, y, t, cl, cd, cpsi, spsi, wind, wdata, wrng)``: an integrator step,
#: inlined into the calling kernel.
call_step = _make_inlining_call(10, "call_step")
#: ``call_wind(wind, wdata, wrng, t, x, y, z)``: a wind sampler, inlined into the caller.
call_wind = _make_inlining_call(6, "call_wind")
