"""Gridded wind: frames of a flow on a (time, z, y, x) grid, sampled by a compiled kernel.

Modules (each with one job; this package re-exports their public names)
-----------------------------------------------------------------------
* :mod:`~kitetow.wind.gridded.layout`: the sampler's data blob (parameter header, z lookup
  table, padded frames), the held levels and the memory estimate (numpy, no kernels);
* :mod:`~kitetow.wind.gridded.samplers`: the compiled samplers and :class:`SamplingOptions`,
  the one record of the five sampling options;
* :mod:`~kitetow.wind.gridded.source`: :class:`GriddedWind` and :func:`load_gridded`;
* :mod:`~kitetow.wind.gridded.io`: the netCDF format: open, validate, read, write, describe.

File format (netCDF, written by :func:`save_gridded`, which every generator uses)
----------------------------------------------------------------------------------
* dims ``(time, z, y, x)``; float32 variables ``u``, ``v``, ``w`` [m/s], attribute
  ``units = "m s-1"`` (x streamwise, y spanwise, z up);
* coordinates ``time`` [s], uniform, starting at 0; ``z`` [m], height above the ground, strictly
  increasing, possibly non-uniform (e.g. Chebyshev); ``y``, ``x`` [m], uniform and periodic
  (x_i = x[0] + i dx for i < nx, the periodic image is not stored);
* global attributes ``x_period``, ``y_period`` [m] (= nx dx, ny dy), ``kind``, ``params`` (JSON),
  ``param_hash``, ``kitetow_version``, ``created`` and solver details where relevant.

Sampling rules (``docs/wind.md``)
---------------------------------
* **Space**: trilinear. x and y are periodic with the file's periods, for any real coordinate
  (negative ones included: the original code's truncation toward zero is not reproduced).
* **Height**: the kite's height z maps to ``z + z_offset`` in the file (ground = bottom wall by
  default). Above the highest held level the values of that level are used (the kite cannot
  climb above the tether length, and the loader keeps one level beyond ``z_max``). Below the
  lowest level, ``below_first_level = "wall"`` interpolates linearly to zero at the ground (a
  zero level is added at the ground when the file has none: no slip), ``"clamp"`` uses the
  lowest level. Below the ground the ground value is used (the kite crashes at 1 m anyway).
  The cell of a non-uniform z axis is found with a uniform lookup table (one table read and at
  most a step or two, no search).
* **Time**: frame k = floor(t / dt_frame) mod n_frames, held constant over each frame
  (``"hold"``, the paper's zero-order hold), or linear between frame k and k + 1
  (``"linear"``; after the last frame it blends into frame 0). The flow clock wraps after
  n_frames dt_frame seconds.
* Every component is multiplied by ``amplification``.

Memory: the frames are held as one float32 array ``(time, z, y + 1, x + 1, 3)`` (the three
components of a grid point are adjacent and the periodic images of the first row and column are
stored, so one trilinear sample reads 4 runs of 6 floats per frame and never wraps between its
corners), restricted to the heights the kite can reach (``z_max``).
:attr:`GriddedWind.resident_bytes` reports the size (:func:`resident_bytes_estimate` before
loading).
"""

from kitetow.wind.gridded.errors import GriddedWindError
from kitetow.wind.gridded.io import (
    COMPONENTS,
    DIMS,
    VELOCITY_UNITS,
    check_finite,
    info,
    make_dataset,
    open_gridded,
    save_gridded,
    validate_dataset,
)
from kitetow.wind.gridded.layout import N_G, level_range, resident_bytes_estimate
from kitetow.wind.gridded.samplers import (
    KERNELS,
    BelowFirstLevel,
    SamplingKeywords,
    SamplingOptions,
    TimeInterpolation,
    gridded_hold_kernel,
    gridded_linear_kernel,
    sample_points,
)
from kitetow.wind.gridded.source import GriddedWind, load_gridded

__all__ = [
    "COMPONENTS",
    "DIMS",
    "KERNELS",
    "N_G",
    "VELOCITY_UNITS",
    "BelowFirstLevel",
    "GriddedWind",
    "GriddedWindError",
    "SamplingKeywords",
    "SamplingOptions",
    "TimeInterpolation",
    "check_finite",
    "gridded_hold_kernel",
    "gridded_linear_kernel",
    "info",
    "level_range",
    "load_gridded",
    "make_dataset",
    "open_gridded",
    "resident_bytes_estimate",
    "sample_points",
    "save_gridded",
    "validate_dataset",
]
