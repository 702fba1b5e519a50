"""The SIMD batch kernel equals the scalar decision kernel to rounding, with the same statuses."""

from __future__ import annotations

import numpy as np
import pytest

from kitetow._rng import seed_states
from kitetow.physics import layout as L
from kitetow.physics import pack, reset_state, run_decision
from kitetow.physics.batch import (
    BATCH_FUSED,
    BATCH_LANES,
    BATCH_PREFETCHED,
    BATCH_STAGED,
    batch_mode,
    batch_wind,
    batch_wind_data,
    run_decision_batch,
)
from kitetow.physics.integrators import WIND_AT_START, get_integrator
from kitetow.wind import ConstantWind, LinearWind, LogNoiseWind, LogWind
from kitetow.wind.gridded import GriddedWind
from tests.conftest import config_with


def _start(pa: object, rng: np.random.Generator, n: int) -> np.ndarray:
    env = np.zeros((n, L.N_STATE))
    for k in range(n):
        reset_state(
            env[k], pa.p, rng.uniform(0, 100), rng.uniform(-20, 20),  # type: ignore[attr-defined]
            rng.uniform(0.3, 1.3), rng.uniform(-0.5, 0.5), int(rng.integers(0, 12)),
            int(rng.integers(0, 11)), 0.0,
        )  # fmt: skip
    return env


def _gridded(time_interpolation: str, z: np.ndarray) -> GriddedWind:
    """A turbulent-looking field: 12 m/s mean plus 2 m/s noise, periodic 320 x 180 m."""
    rng = np.random.default_rng(3)
    frames = rng.standard_normal((6, z.size, 18, 32, 3)).astype(np.float32) * 2.0
    frames[..., 0] += 12.0
    return GriddedWind(
        frames, z, x0=0.0, dx=10.0, y0=-90.0, dy=10.0, dt_frame=1.5,
        time_interpolation=time_interpolation,  # type: ignore[arg-type]
    )  # fmt: skip


_UNIFORM_Z = np.linspace(0.0, 60.0, 13)
_CHEBYSHEV_Z = 50.0 * (1.0 - np.cos(np.linspace(0.0, np.pi / 2, 17)))


@pytest.mark.parametrize(
    ("scheme", "wind", "n_env"),
    [
        ("semi_implicit_euler", ConstantWind((12.0, 0.0, 0.0)), BATCH_LANES),
        ("semi_implicit_euler", LinearWind(8.0, 0.14), 5),
        ("rk4", LinearWind(10.0, 0.05), BATCH_LANES),
        ("semi_implicit_euler", LogWind(2.4, 0.1), 11),
        ("semi_implicit_euler", LogNoiseWind(2.4, 0.1, (1.5, 0.3, 0.3)), BATCH_LANES),
        ("semi_implicit_euler", _gridded("hold", _UNIFORM_Z), BATCH_LANES),
        ("semi_implicit_euler", _gridded("linear", _CHEBYSHEV_Z), 7),
    ],
    ids=["constant", "linear", "linear-rk4", "log", "lognoise", "gridded-hold", "gridded-linear"],
)
def test_batch_equals_scalar(scheme: str, wind: object, n_env: int) -> None:
    """Decision by decision from the same states: same statuses and step counts, states and
    outputs equal to rounding; some lanes crash, some reach the time limit, some are idle.
    Arithmetic winds are fused into the vectorised step, the others prefetched per lane, each
    lane drawing from its own stream as the scalar kernel does."""
    cfg = config_with(episode={"duration": 6.0})
    pa = pack(cfg)
    step = get_integrator(scheme)
    vec, sto = wind.vectorisable, wind.stochastic  # type: ignore[attr-defined]
    mode = batch_mode(WIND_AT_START[scheme], vec, sto)
    assert mode == (BATCH_FUSED if vec and not sto else BATCH_PREFETCHED)
    rng = np.random.default_rng(7)
    env = _start(pa, rng, BATCH_LANES)
    env_rng = seed_states(0, BATCH_LANES)
    ref_rng = env_rng.copy()
    rows = np.sort(rng.choice(BATCH_LANES, n_env, replace=False)).astype(np.int64)
    outs = np.zeros((BATCH_LANES, L.N_OUT))
    status = np.full(BATCH_LANES, -1, dtype=np.int64)
    seen = set()
    data = wind.data  # type: ignore[attr-defined]
    variants = (data, batch_wind_data(data)) if isinstance(wind, ConstantWind) else (data,)
    for wdata in variants:
        for _ in range(30):
            acts = rng.integers(0, 9, BATCH_LANES)
            ref = env.copy()
            out_ref = np.zeros((BATCH_LANES, L.N_OUT))
            st_ref = np.full(BATCH_LANES, -1, dtype=np.int64)
            for k in rows:
                st_ref[k] = run_decision(
                    ref[k], pa.p, pa.cl, pa.cd, pa.psi, int(acts[k]), step,
                    wind.kernel, wind.data, ref_rng[k], out_ref[k],  # type: ignore[attr-defined]
                )  # fmt: skip
            status[:] = -1
            run_decision_batch(
                env, rows, pa.p, pa.cl, pa.cd, pa.psi, acts, step,
                wind.kernel, wdata, env_rng, *mode, outs, status,  # type: ignore[attr-defined]
            )  # fmt: skip
            np.testing.assert_array_equal(env_rng, ref_rng)  # the same draws, lane by lane
            np.testing.assert_array_equal(status, st_ref)
            np.testing.assert_array_equal(outs[rows, L.O_N_STEPS], out_ref[rows, L.O_N_STEPS])
            np.testing.assert_allclose(env, ref, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(outs, out_ref, rtol=1e-9, atol=1e-9)
            idle = np.setdiff1d(np.arange(BATCH_LANES), rows)
            assert np.all(status[idle] == -1)
            for k in rows:
                seen.add(int(status[k]))
                if status[k] != L.RUNNING:
                    reset_state(env[k], pa.p, 10.0, 0.0, 1.0, 0.0, 7, 5, 0.0)
    assert {L.RUNNING, L.CRASHED} <= seen or {L.RUNNING, L.TIME_LIMIT} <= seen


@pytest.mark.parametrize(
    ("time_interpolation", "z", "amplification"),
    [("hold", _UNIFORM_Z, 1.0), ("linear", _CHEBYSHEV_Z, 1.3), ("hold", _CHEBYSHEV_Z, 1.0)],
    ids=["hold-uniform", "linear-table", "hold-table"],
)
def test_staged_gridded_equals_scalar_bit_for_bit(
    time_interpolation: str, z: np.ndarray, amplification: float
) -> None:
    """A gridded wind in the staged mode (cell and frame cached per lane, the blend and the
    cell check vectorised): bit for bit the scalar kernel, while the kites cross cells, frames
    and the periodic box (starts far outside it in x and y, at flow times beyond the series)."""
    wind = _gridded(time_interpolation, z)
    if amplification != 1.0:
        wind = GriddedWind(
            wind.frames.copy(), wind.z, x0=0.0, dx=10.0, y0=-90.0, dy=10.0, dt_frame=1.5,
            time_interpolation=time_interpolation, amplification=amplification,  # type: ignore[arg-type]
        )  # fmt: skip
    cfg = config_with(episode={"duration": 8.0})
    pa = pack(cfg)
    step = get_integrator("semi_implicit_euler")
    hooks = batch_wind(WIND_AT_START["semi_implicit_euler"], wind)
    assert hooks is not None
    assert hooks[0] == BATCH_STAGED
    assert hooks[1] is wind.staged
    rng = np.random.default_rng(11)
    env = np.zeros((BATCH_LANES, L.N_STATE))
    for k in range(BATCH_LANES):
        reset_state(
            env[k], pa.p, rng.uniform(-2000.0, 2000.0), rng.uniform(-500.0, 500.0),
            rng.uniform(0.3, 1.3), rng.uniform(-0.5, 0.5), int(rng.integers(0, 12)),
            int(rng.integers(0, 11)), rng.uniform(0.0, 20.0),
        )  # fmt: skip
    env_rng = seed_states(0, BATCH_LANES)
    rows = np.arange(BATCH_LANES, dtype=np.int64)
    outs = np.zeros((BATCH_LANES, L.N_OUT))
    status = np.zeros(BATCH_LANES, dtype=np.int64)
    ref = env.copy()
    out_ref = np.zeros_like(outs)
    st_ref = np.zeros_like(status)
    for _ in range(40):
        acts = rng.integers(0, 9, BATCH_LANES)
        for k in rows:
            st_ref[k] = run_decision(
                ref[k], pa.p, pa.cl, pa.cd, pa.psi, int(acts[k]), step, wind.kernel,
                wind.data, env_rng[k], out_ref[k],
            )  # fmt: skip
        run_decision_batch(
            env, rows, pa.p, pa.cl, pa.cd, pa.psi, acts, step, hooks[1], wind.data, env_rng,
            *hooks[0], outs, status,
        )  # fmt: skip
        np.testing.assert_array_equal(status, st_ref)
        np.testing.assert_array_equal(env, ref)
        np.testing.assert_array_equal(outs, out_ref)
        for k in rows:
            if status[k] != L.RUNNING:
                x0 = rng.uniform(-2000.0, 2000.0)
                reset_state(env[k], pa.p, x0, 0.0, 1.0, 0.0, 7, 5, rng.uniform(0.0, 20.0))
                reset_state(ref[k], pa.p, x0, 0.0, 1.0, 0.0, 7, 5, float(env[k, L.S_WIND_T0]))


def test_z_row_starts_are_the_lookup_thresholds() -> None:
    """The exact start of every row of a table of levels: the compiled lookup gives row r on
    [starts[r], starts[r + 1]) and a different row one float below starts[r]."""
    from kitetow.wind.gridded.samplers import _z_rows

    wind = _gridded("hold", _CHEBYSHEV_Z)
    blob, starts = wind.data
    rng = np.random.default_rng(2)
    z = np.concatenate(
        [rng.uniform(-5.0, 60.0, 4000), starts[1:-1], np.nextafter(starts[1:-1], -np.inf)]
    )
    got = np.empty(z.size, dtype=np.int64)
    _z_rows(blob, z, got)
    np.testing.assert_array_equal(got, np.searchsorted(starts, z, side="right") - 1)
    assert np.all(np.diff(starts) > 0)
    assert starts.size == _CHEBYSHEV_Z.size + 2


_WIDTH_RUN = """
import hashlib
import numpy as np
import numba
from kitetow._rng import seed_states
from kitetow.physics import layout as L, pack, reset_state
from kitetow.physics.batch import BATCH_LANES, batch_wind, run_decision_batch
from kitetow.physics.integrators import get_integrator
from kitetow.wind import ConstantWind
from tests.conftest import config_with
from tests.physics.test_batch import _UNIFORM_Z, _gridded

field = _gridded("linear", _UNIFORM_Z)
pa = pack(config_with(episode={"duration": 8.0}))
step = get_integrator("semi_implicit_euler")
h = hashlib.sha256()
for wind in (ConstantWind((12.0, 0.0, 0.0)), field):
    (prefetch, lane_step), kernel = batch_wind(True, wind)
    env = np.zeros((BATCH_LANES, L.N_STATE))
    for k in range(BATCH_LANES):
        reset_state(env[k], pa.p, 37.0 * k, 5.0 * k - 40.0, 0.3 + 0.06 * k, 0.1, k % 12, k % 11,
                    0.7 * k)
    env_rng = seed_states(0, BATCH_LANES)
    rows = np.arange(BATCH_LANES, dtype=np.int64)
    outs = np.zeros((BATCH_LANES, L.N_OUT))
    status = np.zeros(BATCH_LANES, dtype=np.int64)
    for i in range(30):
        acts = (np.arange(BATCH_LANES) * 7 + i) % 9
        run_decision_batch(env, rows, pa.p, pa.cl, pa.cd, pa.psi, acts, step, kernel, wind.data,
                           env_rng, prefetch, lane_step, outs, status)
        h.update(env.tobytes())
        h.update(outs.tobytes())
        h.update(status.tobytes())
print(numba.config.CPU_FEATURES is not None, h.hexdigest())
"""


def test_batch_results_do_not_depend_on_the_vector_width() -> None:
    """The batch kernel compiled for 512-bit vectors (2 zmm iterations per step of 16 lanes,
    kitetow's default on AVX-512 CPUs) and for 256-bit ones (4 ymm iterations) gives the same
    bits, in a constant wind (fused) and a gridded one (staged)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from llvmlite import binding

    if "+avx512f" not in binding.get_host_cpu_features().flatten().split(","):
        pytest.skip("this CPU has no AVX-512: one vector width only")
    root = Path(__file__).resolve().parents[2]
    digests = {}
    for bits in ("512", "256"):
        env = {**os.environ, "KITETOW_VECTOR_BITS": bits}
        env.pop("NUMBA_CPU_FEATURES", None)
        env.pop("NUMBA_CPU_NAME", None)
        out = subprocess.run(
            [sys.executable, "-c", _WIDTH_RUN], cwd=root, env=env, capture_output=True,
            text=True, check=True,
        )  # fmt: skip
        digests[bits] = out.stdout.split()[-2:]
    assert digests["512"][0] == "True"  # the 512-bit preference was applied
    assert digests["256"][0] == "False"
    assert digests["512"][1] == digests["256"][1]
