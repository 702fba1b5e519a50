"""One place for the numba compilation flags of every kernel in the package.

It is also the only module that touches numba internals, each behind one documented function
with a safe fallback: :func:`_stable_identity` (a dispatcher UUID fixed by name, for the cache)
and :func:`fast_entry` (a compiled overload's entry point, skipping the dispatch).

``fastmath`` is off (strict IEEE arithmetic): ``nnan``/``ninf`` would let LLVM delete the NaN
checks that turn a numerical blow-up into a status code, ``reassoc`` would make results depend
on vectorisation choices, and even ``contract`` (fused multiply-add) and ``arcp`` (reciprocals)
make the same inlined code round differently in different callers, so results would not be
bit-identical across compilation contexts (e.g. a run resumed after a kill).

Set ``NUMBA_DISABLE_JIT=1`` to run every kernel as plain Python (the slow reference path used by
``tests/physics/test_reference_path.py``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

# ----------------------------------------------------------------------------- cache location
#: Subpackages without compiled code: editing them does not invalidate the kernel cache.
_NO_KERNELS = ("cli", "config", "analysis")


def source_digest(package_dir: Path | None = None) -> str:
    """16 hex digits of SHA-256 over the source of every module that may hold kernels.

    numba checks a cached kernel only against the file it is defined in; a kernel that inlines
    functions from other files (the physics step inlines the wind sampler, the integrator and
    the equations) would otherwise be loaded stale after any of those files changed, and
    silently compute with the old code (seen here: a changed sampler layout read as garbage
    wind by a cached training kernel).
    """
    root = package_dir or Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        if rel.parts[0] in _NO_KERNELS:
            continue
        h.update(str(rel).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where the kernels of this exact source are cached.

    ``$NUMBA_CACHE_DIR`` (or ``$KITETOW_CACHE/numba``, default ``~/.cache/kitetow/numba``)
    ``/<python>-<numba>-<source digest>``: a new digest (any edit, another version) starts an
    empty cache; identical sources share one.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or str(
        Path(os.environ.get("KITETOW_CACHE") or Path.home() / ".cache" / "kitetow") / "numba"
    )
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}-numba{numba.__version__}"
    return Path(base) / f"{tag}-{source_digest()}"


#: Cache directories of other sources untouched for this long are removed [s].
_STALE_AFTER_S = 7 * 86400.0


def _configure_cache() -> None:
    """Point numba's cache at :func:`cache_dir` before any kernel is decorated, and remove the
    directories of other sources not used for :data:`_STALE_AFTER_S`."""
    with contextlib.suppress(OSError):  # unwritable home: numba falls back to __pycache__
        d = cache_dir()
        d.mkdir(parents=True, exist_ok=True)
        d.touch()
        numba.config.CACHE_DIR = str(d)  # type: ignore[attr-defined]
        now = time.time()
        for old in d.parent.iterdir():
            if old != d and old.is_dir() and now - old.stat().st_mtime > _STALE_AFTER_S:
                shutil.rmtree(old, ignore_errors=True)


_configure_cache()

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


def fast_entry(fn: Callable[..., Any], args: tuple[Any, ...]) -> Callable[..., Any]:
    """``fn`` itself, or its compiled entry point for the types of ``args`` (same results).

    A numba dispatcher resolves the argument types at every call; for dispatcher-typed
    arguments (integrator step, wind sampler) that costs ~30 us, more than a whole decision.
    The entry point of the compiled overload skips that lookup. ``fn`` must already have been
    called with ``args`` (so the overload exists). Uses numba's ``typeof_pyval`` and
    ``overloads[sig].entry_point`` (internal; if anything is not as expected, e.g. plain Python
    under ``NUMBA_DISABLE_JIT`` or another numba version, this returns the dispatcher).
    """
    try:
        sig = tuple(fn.typeof_pyval(a) for a in args)  # type: ignore[attr-defined]
        entry = fn.overloads[sig].entry_point  # type: ignore[attr-defined]
    except (AttributeError, KeyError, TypeError):
        return fn
    return entry if callable(entry) else fn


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
#
# On Python 3.11 numba prints ``NumbaIRAssumptionWarning: variable '...' is not in scope`` (an
# internal pedantic check) when a body inlined through an ``overload(inline="always")`` that
# holds a branch (``a if c else b``, ``if``) is inlined twice into one function: rk4 calls the
# wind four times per step, so the log, lognoise and gridded samplers trigger it there (not
# with semi-implicit Euler). numba issue #9489 (open; not on Python 3.12); our code is valid
# IR, and a compiled rk4 flight (lognoise, gridded) equals the NUMBA_DISABLE_JIT run bit for bit.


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
