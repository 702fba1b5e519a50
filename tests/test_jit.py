"""The kernel cache is keyed by the source of every module that may hold kernels."""

from __future__ import annotations

import shutil
from pathlib import Path

import numba
import pytest

import kitetow
from kitetow import _jit


def _copy_package(tmp_path: Path) -> Path:
    root = Path(kitetow.__file__).resolve().parent
    dst = tmp_path / "kitetow"
    shutil.copytree(root, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_digest_follows_kernel_sources_only(tmp_path: Path) -> None:
    pkg = _copy_package(tmp_path)
    d0 = _jit.source_digest(pkg)
    assert d0 == _jit.source_digest(Path(kitetow.__file__).resolve().parent)
    # an edit of a file with kernels inlined elsewhere (the wind sampler) changes the digest
    f = pkg / "wind" / "gridded" / "samplers.py"
    f.write_text(f.read_text() + "\n# edited\n")
    d1 = _jit.source_digest(pkg)
    assert d1 != d0
    # an edit of the CLI (no kernels) does not
    c = pkg / "cli" / "__init__.py"
    c.write_text(c.read_text() + "\n# edited\n")
    assert _jit.source_digest(pkg) == d1


def test_numba_uses_the_digest_directory(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    assert Path(numba.config.CACHE_DIR) == _jit.cache_dir()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    d = _jit.cache_dir()
    assert d.parent == tmp_path
    assert d.name.endswith(_jit.source_digest())


_CHUNK = """
import json
import kitetow
from kitetow.config import parse_config
from kitetow.rl.trainer import Trainer
tr = Trainer(parse_config({"train": {"budget_decisions": 200}}))
st = tr.init_state()
tr.run_chunk(st, 5)
print(json.dumps({"file": kitetow.__file__, "q": st.q.tolist()}))
"""


def test_two_checkouts_share_one_cache(tmp_path: Path) -> None:
    """Kernels are filed by their path inside the package: a second copy of the same source
    at another path loads them (no new index files) and computes the same."""
    import json
    import os
    import subprocess
    import sys

    cache = tmp_path / "cache"
    results = []
    for name in ("a", "b"):
        src = tmp_path / name / "src"
        src.mkdir(parents=True)
        _copy_package(src)
        env = {**os.environ, "KITETOW_CACHE": str(cache), "PYTHONPATH": str(src)}
        env.pop("NUMBA_CACHE_DIR", None)
        out = subprocess.run(
            [sys.executable, "-c", _CHUNK], env=env, capture_output=True, text=True, check=True
        )
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
        indexes = sorted(p.relative_to(cache) for p in cache.rglob("*.nbi"))
        if name == "a":
            first = indexes
    assert results[0]["file"].startswith(str(tmp_path / "a"))
    assert results[1]["file"].startswith(str(tmp_path / "b"))
    assert results[0]["q"] == results[1]["q"]
    assert indexes == first  # the second checkout wrote no index of its own
    assert any("kitetow/rl" in str(p) for p in first)


def test_prune_cache_removes_only_stale_siblings(tmp_path: Path) -> None:
    import os
    import time

    keep, fresh, stale = tmp_path / "keep", tmp_path / "fresh", tmp_path / "stale"
    for d in (keep, fresh, stale):
        d.mkdir()
    old = time.time() - 30 * 86400
    os.utime(stale, (old, old))
    os.utime(keep, (old, old))
    assert _jit.prune_cache(keep) == [stale]
    assert keep.exists()
    assert fresh.exists()
    assert not stale.exists()


def test_openmp_spin_count_is_set_only_when_the_user_sets_nothing() -> None:
    assert _jit._openmp_defaults({}) == {"GOMP_SPINCOUNT": _jit.GOMP_SPINS}
    assert _jit._openmp_defaults({"GOMP_SPINCOUNT": "infinite"}) == {}
    assert _jit._openmp_defaults({"OMP_WAIT_POLICY": "PASSIVE"}) == {}
    assert _jit._openmp_defaults({"PATH": "/bin"}) == {"GOMP_SPINCOUNT": _jit.GOMP_SPINS}


def test_the_kernels_module_sets_the_spin_count_in_a_fresh_process() -> None:
    """kitetow._jit (imported before any kernel is compiled, so before libgomp loads)."""
    import os
    import subprocess
    import sys

    code = "import os, kitetow._jit; print(os.environ.get('GOMP_SPINCOUNT'))"
    env = {k: v for k, v in os.environ.items() if k not in ("GOMP_SPINCOUNT", "OMP_WAIT_POLICY")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == _jit.GOMP_SPINS
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "None"


def test_vector_features_prefer_512_bits_only_with_avx512() -> None:
    avx512 = "+avx2,+avx512f,+fma"
    assert _jit._vector_features(avx512, None) == avx512 + ",-prefer-256-bit"
    assert _jit._vector_features(avx512, "512") == avx512 + ",-prefer-256-bit"
    assert _jit._vector_features(avx512, "256") is None
    assert _jit._vector_features("+avx2,-avx512f,+fma", None) is None
    with pytest.raises(ValueError, match=r"KITETOW_VECTOR_BITS='128'.*256 or 512"):
        _jit._vector_features(avx512, "128")
