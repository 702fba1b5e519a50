"""Gridded wind fields for the benchmark scripts (one definition, so that they measure alike).

Import it from a script in this directory as ``from _fields import benchmark_field``.
"""

from __future__ import annotations

import math

import numpy as np

from kitetow.wind.gridded import GriddedWind


def benchmark_field(
    nx: int, ny: int, nz_channel: int, n_frames: int, seed: int = 0, uniform_z: bool = False
) -> GriddedWind:
    """A random field: log-like mean profile plus unit-variance noise, Chebyshev z levels (or,
    with ``uniform_z``, ``nz_channel`` uniform levels from the ground to 50 m)."""
    rng = np.random.default_rng(seed)
    zc = 50.0 * (1.0 - np.cos(np.pi * (np.arange(nz_channel) + 0.5) / nz_channel))  # Gauss points
    z = np.linspace(0.0, 50.0, nz_channel) if uniform_z else zc[zc <= 52.0]
    lx, ly = 2 * math.pi * 50.0, math.pi * 50.0
    frames = np.empty((n_frames, z.size, ny, nx, 3), dtype=np.float32)
    mean = (15.0 * np.log1p(z / 0.01) / np.log1p(50.0 / 0.01)).astype(np.float32)
    for k in range(n_frames):
        frames[k] = rng.standard_normal((z.size, ny, nx, 3), dtype=np.float32)
        frames[k, :, :, :, 0] += mean[:, None, None]
    return GriddedWind(frames, z, x0=0.0, dx=lx / nx, y0=-ly / 2, dy=ly / ny, dt_frame=0.2)
