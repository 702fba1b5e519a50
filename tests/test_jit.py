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
    f = pkg / "wind" / "gridded.py"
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
