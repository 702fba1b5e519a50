"""The compiled kernels agree with the same code run as plain Python (NUMBA_DISABLE_JIT=1)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.physics._flight import flight

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_compiled_equals_pure_python(tmp_path: Path) -> None:
    out = tmp_path / "ref.npy"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run(
        [sys.executable, "-m", "tests.physics._flight", str(out)], cwd=ROOT, env=env, check=True
    )
    reference = np.load(out)
    compiled = flight("semi_implicit_euler")
    # Same random stream, same branches; only FMA contraction differs (rounding level).
    np.testing.assert_allclose(compiled, reference, rtol=1e-9, atol=1e-9)
    assert np.any(compiled[:, -1] == 0)  # the flight is not trivially over
