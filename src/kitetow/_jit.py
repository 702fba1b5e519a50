"""One place for the numba compilation flags of every kernel in the package.

It is also the only module that touches numba internals, each behind one documented function
with a safe fallback: :func:`_stable_identity` (a dispatcher UUID fixed by name, for the cache),
:func:`_package_locator` (cache files named by their path inside the package),
:func:`_fixed_tuple` (an array's values as a tuple), :func:`_prefetch` (a cache hint,
LLVM's ``llvm.prefetch``) and :func:`fast_entry` (a compiled overload's entry point, skipping
the dispatch). On import it also sets numba's CPU features (:func:`_configure_vectors`).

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
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

# ----------------------------------------------------------------------------- cache location
#: Subpackages without compiled code: editing them does not invalidate the kernel cache.
_NO_KERNELS = ("cli", "config", "analysis", "deeprl", "sweep")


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

#: The package directory (cache paths of its kernels are relative to it).
_PACKAGE_DIR = Path(__file__).resolve().parent


def prune_cache(keep: Path, older_than_s: float = _STALE_AFTER_S) -> list[Path]:
    """Remove the cache directories beside ``keep`` not used for ``older_than_s``; the removed.

    Called once per cache directory, when the first kernel of a new source digest is saved
    (:func:`prepare_cache_dir`; never on import), and by ``kitetow cache clean``.
    """
    removed: list[Path] = []
    now = time.time()
    with contextlib.suppress(OSError):
        for old in keep.parent.iterdir():
            if old != keep and old.is_dir() and now - old.stat().st_mtime > older_than_s:
                shutil.rmtree(old, ignore_errors=True)
                removed.append(old)
    return removed


def _package_locator() -> type | None:
    """A numba cache locator for the kernels of this package, or None (another numba).

    numba's own locator for ``$NUMBA_CACHE_DIR`` files a kernel under a hash of its source
    file's *absolute* directory, so a second checkout or a moved one of the same commit
    compiles everything again. This one files it under the module's path inside the package
    (``physics/decision.py`` -> ``<cache_dir>/kitetow/physics``); freshness stays numba's check of the
    source file's SHA-256, and :func:`cache_dir` already keys the whole tree by the digest of
    every kernel source. Uses numba's ``caching.UserProvidedCacheLocator`` and
    ``CacheImpl._locator_classes`` (internal; without them numba's default applies).
    """
    try:
        from numba.core import caching

        base = caching.UserProvidedCacheLocator
        impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
        locators = impl._locator_classes  # type: ignore[union-attr]
    except (ImportError, AttributeError):
        return None

    class PackageCacheLocator(base):  # type: ignore[misc,valid-type]
        """Cache path relative to the package: shared by every checkout of one source."""

        def __init__(self, py_func: Any, py_file: str) -> None:
            super().__init__(py_func, py_file)
            rel = Path(py_file).resolve().relative_to(_PACKAGE_DIR)
            root = numba.config.CACHE_DIR  # type: ignore[attr-defined]
            self._cache_path = os.path.join(root, "kitetow", *rel.parent.parts)
            self._defined = False

        def ensure_cache_path(self) -> None:
            # numba calls this when the kernel is defined (the folder must be writable, else
            # numba falls back to __pycache__) and again before it saves a compiled kernel.
            super().ensure_cache_path()
            if self._defined:
                prepare_cache_dir()  # a kernel was compiled
            else:
                _mark_in_use()
            self._defined = True

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            try:
                Path(py_file).resolve().relative_to(_PACKAGE_DIR)
            except ValueError:
                return None  # not a kitetow module: numba's own locators
            return super().from_function(py_func, py_file)

    if not any(getattr(c, "__name__", "") == "PackageCacheLocator" for c in locators):
        locators.insert(0, PackageCacheLocator)
    return PackageCacheLocator


def _configure_cache() -> None:
    """Point numba's cache at :func:`cache_dir` (for every cached kernel of the process, the
    user's own too, so that a kernel calling kitetow's is keyed by kitetow's source) and file
    the package's kernels by their path inside the package.

    Runs on import and only sets numba's configuration: nothing is written or removed. The
    directory itself is made by numba when the first kernel is defined (as its own
    ``__pycache__`` folders are), and :func:`prepare_cache_dir` runs when the first kernel
    is compiled."""
    numba.config.CACHE_DIR = str(cache_dir())  # type: ignore[attr-defined]
    _package_locator()


#: Name of the marker file in a cache directory whose stale siblings were pruned.
_PRUNED_MARKER = ".pruned"
_prepared: list[Path] = []
_in_use: list[bool] = []


def _mark_in_use() -> None:
    """Refresh the time stamp of the cache directory, once per process (when numba makes the
    folder of the first kernel defined), so that :func:`prune_cache` of another source keeps
    it while it is used."""
    if not _in_use:
        _in_use.append(True)
        with contextlib.suppress(OSError):
            Path(numba.config.CACHE_DIR).touch()  # type: ignore[attr-defined]


def prepare_cache_dir() -> Path | None:
    """Mark the cache directory in use (its time stamp) and, the first time a kernel of this
    source is compiled, remove the stale directories beside it (:func:`prune_cache`).

    Called before the first kernel of the process is saved to the cache (never on import);
    later calls do nothing. Returns the directory, or None when numba's cache is elsewhere
    (``__pycache__``) or the directory cannot be written."""
    if _prepared:
        return _prepared[0]
    root = getattr(numba.config, "CACHE_DIR", "")
    if not root:
        return None
    d = Path(root)
    try:
        d.mkdir(parents=True, exist_ok=True)
        d.touch()
        marker = d / _PRUNED_MARKER
        if not marker.exists():
            prune_cache(d)
            marker.touch()
    except OSError:  # unwritable: numba reports or falls back on its own
        return None
    _prepared.append(d)
    return d


_configure_cache()

#: Environment variable: the vector width [bits] LLVM prefers in the kernels on a CPU with
#: AVX-512, "512" (the default) or "256" (LLVM's own choice on most such CPUs).
VECTOR_BITS_ENV = "KITETOW_VECTOR_BITS"


def _vector_features(host_features: str, setting: str | None) -> str | None:
    """The CPU feature string for numba's code generator, or None to leave numba's default.

    LLVM's tuning for many AVX-512 CPUs prefers 256-bit vectors (``prefer-256-bit``); the SIMD
    batch kernel (16 environments per call) runs 2 zmm iterations per step instead of 4 ymm
    and is 20 % faster per core on the machines of docs/physics.md. The arithmetic is the same
    IEEE operations lane by lane, so results do not depend on the width
    (tests/physics/test_batch.py compares both). ``setting`` is :data:`VECTOR_BITS_ENV`'s
    value; a value other than 256 or 512 is an error naming it.
    """
    bits = (setting or "512").strip()
    if bits not in ("256", "512"):
        raise ValueError(f"{VECTOR_BITS_ENV}={setting!r}: expected 256 or 512 (vector bits)")
    if bits == "256" or "+avx512f" not in host_features.split(","):
        return None
    return host_features + ",-prefer-256-bit"


def _configure_vectors() -> None:
    """Apply :func:`_vector_features` to numba's configuration, on import (before any kernel
    is compiled; the cache keys kernels by the feature string, so each width has its own).

    numba's configuration is per process: code of the user's own compiled after this import
    gets the same preference. ``NUMBA_CPU_NAME`` or ``NUMBA_CPU_FEATURES`` set by the user
    take precedence (nothing is changed)."""
    config: Any = numba.config
    if config.CPU_NAME is not None or config.CPU_FEATURES is not None:
        return
    from llvmlite import binding

    features = _vector_features(
        binding.get_host_cpu_features().flatten(), os.environ.get(VECTOR_BITS_ENV)
    )
    if features is not None:
        config.CPU_FEATURES = features


_configure_vectors()

#: libgomp's spin count kitetow sets when the user sets neither it nor ``OMP_WAIT_POLICY``:
#: about 50 us of spinning before a waiting thread sleeps (docs/physics.md, "Two threads").
GOMP_SPINS = "3000"


def _openmp_defaults(environ: Mapping[str, str]) -> dict[str, str]:
    """The OpenMP variables to set in ``environ`` (the process environment) before numba's
    OpenMP threading layer loads libgomp.

    Between two parallel kernels (a trainer round, a vector-env step) the worker thread waits
    for tens of microseconds. libgomp's default spins for about 5 ms: fine on an idle machine,
    but a busy process on one of the cores turns that spinning into stolen time (the trainer at
    0.3-0.5e5 decisions/s instead of 1.7e5 with sleeping threads); sleeping at once
    (``OMP_WAIT_POLICY=PASSIVE``) costs a wake-up per kernel on an idle machine (1.6e5 instead
    of 3.1e5). :data:`GOMP_SPINS` keeps the idle figure and gives 1.25e5 on the busy machine.
    A value the user set for either variable wins (nothing is set)."""
    if "GOMP_SPINCOUNT" in environ or "OMP_WAIT_POLICY" in environ:
        return {}
    return {"GOMP_SPINCOUNT": GOMP_SPINS}


os.environ.update(_openmp_defaults(os.environ))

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


def _fixed_tuple_py(array: Any, length: int) -> Any:
    return tuple(array[:length])


def _fixed_tuple() -> Any:
    """``fixed_tuple(array, length)``: the first ``length`` values of the 1-D ``array`` as a
    tuple (``length`` a compile-time constant, e.g. a module-level int; no bounds check).

    numba's ``numba.np.unsafe.ndarray.to_fixed_tuple`` (internal) in compiled code; a plain
    tuple under ``NUMBA_DISABLE_JIT`` or if numba no longer has it."""
    if getattr(numba.config, "DISABLE_JIT", False):
        return _fixed_tuple_py
    try:
        from numba.np.unsafe.ndarray import to_fixed_tuple
    except ImportError:
        return _fixed_tuple_py
    return to_fixed_tuple


fixed_tuple = _fixed_tuple()


def _prefetch() -> Any:
    """``prefetch(array, index)`` in compiled code: a hint to bring the cache line of
    ``array[index]`` (a 1-D contiguous array, an unsigned index) into the caches, LLVM's
    ``llvm.prefetch`` (read, high locality). No bounds check, no fault and no result: an index
    outside the array only wastes the hint. A no-op without the JIT."""

    def prefetch_py(array: Any, index: Any) -> None:
        return None

    if getattr(numba.config, "DISABLE_JIT", False):
        return prefetch_py
    try:
        from llvmlite import ir
        from numba.core import cgutils, types
        from numba.extending import intrinsic
    except ImportError:  # another numba: the hint is dropped, results are the same
        return prefetch_py

    @intrinsic
    def prefetch(typingctx: Any, array: Any, index: Any) -> Any:
        if not (isinstance(array, types.Array) and array.ndim == 1 and array.layout == "C"):
            return None
        if not isinstance(index, types.Integer):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            ptr = builder.gep(ary.data, [args[1]])
            i8p = builder.bitcast(ptr, ir.IntType(8).as_pointer())
            i32 = ir.IntType(32)
            fnty = ir.FunctionType(ir.VoidType(), [i8p.type, i32, i32, i32])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
            builder.call(fn, [i8p, i32(0), i32(3), i32(1)])  # read, high locality, data
            return context.get_dummy_value()

        return types.void(array, index), codegen

    return prefetch


prefetch = _prefetch()


def njit(func: F) -> F:
    """Compile ``func`` with the package-wide flags."""
    return _stable_identity(numba.njit(**JIT_FLAGS)(func), func)


def _callee_dispatcher() -> type | None:
    """The dispatcher class of :func:`njit_callee` / :func:`njit_inline`, or None (no JIT).

    A subclass of numba's ``CPUDispatcher`` (public class, stable constructor) whose Python-level
    ``__call__`` goes to a lazily compiled ordinary twin: a function compiled without the
    CPython wrapper must never be entered from Python (the call would jump to a missing
    wrapper), and tests and interactive users do call the small kernels directly.
    """
    if getattr(numba.config, "DISABLE_JIT", False):
        return None
    from numba.core.registry import CPUDispatcher

    class CalleeDispatcher(CPUDispatcher):
        """A kernel compiled for calls from other kernels; Python calls use a twin."""

        _twin: Any = None

        def __call__(self, *args: Any, **kwargs: Any) -> Any:
            if self._twin is None:
                opts = {k: v for k, v in self.targetoptions.items() if k not in _CALLEE_ONLY}
                self._twin = numba.njit(cache=True, **opts)(self.py_func)
                python_twins.append(self.py_func.__qualname__)
            return self._twin(*args, **kwargs)

    return CalleeDispatcher


#: Options of a callee that its Python twin does not take.
_CALLEE_ONLY = ("no_cpython_wrapper", "no_cfunc_wrapper", "forceinline", "nopython")

#: Qualified names of the callees that were called from Python in this process (each such
#: call compiled a twin; a product code path that shows up here should use :func:`njit`).
python_twins: list[str] = []

_CALLEE = _callee_dispatcher()


def njit_callee(func: F, *, forceinline: bool = False) -> F:
    """Compile ``func`` for calls from other kernels only (not cached, no Python wrappers).

    numba gives every compiled function a CPython wrapper and a C-callable wrapper, compiles
    each to machine code and writes it to the cache. A function called only from other
    kernels needs none of that: the caller links its code (LLVM may inline it) and the caller's
    cache entry holds it. Dropping the wrappers and the cache entry removed about a third of
    the compile time of a first ``kitetow train`` (``benchmarks/compile.py``). Calling it from
    Python still works: the first such call compiles an ordinary, cached twin (listed in
    :data:`python_twins`).
    """
    if _CALLEE is None:
        return func
    options = {k: v for k, v in JIT_FLAGS.items() if k != "cache"}  # never cached
    options.update(nopython=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
    if forceinline:
        options["forceinline"] = True
    disp = _CALLEE(py_func=func, locals={}, targetoptions=options)
    return _stable_identity(disp, func)


def njit_inline(func: F) -> F:
    """Compile ``func`` with the package-wide flags; LLVM inlines it into every caller.

    Used for every function called inside the physics step (equations, integrators, wind
    samplers, random numbers). ``forceinline`` gives the compiled function LLVM's
    ``alwaysinline`` attribute: numba types and compiles it once per signature, and LLVM pastes
    its body into each caller, where the reference counting of its array arguments is pruned
    and the whole step is optimised (and, in the batch kernel, vectorised) as one body.
    Without inlining every step would be a real call with ~35 arguments and a returned tuple
    going through the stack, about 3x slower. This also holds for calls to a function passed
    as an argument (the integrator step, the wind sampler): numba resolves those at compile
    time to the compiled overload, a direct call that LLVM inlines like any other.

    numba's IR-level ``inline="always"`` would give the same machine code, but it deep-copies
    and re-types the callee's IR at every call site of every specialisation (an RK4 step
    inlines the wind and the equations four times): 10-200 s per kernel against 2-5 s.

    A callee (:func:`njit_callee`): not cached, no Python wrappers.
    """
    return njit_callee(func, forceinline=True)


def njit_parallel(func: F) -> F:
    """Compile ``func`` with the package-wide flags and ``parallel=True`` (prange loops)."""
    return _stable_identity(numba.njit(parallel=True, **JIT_FLAGS)(func), func)
