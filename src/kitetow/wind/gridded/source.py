"""The gridded wind source: frames held in the sampler's blob, built from arrays or a file.

:class:`GriddedWind` lays out the blob (:mod:`~kitetow.wind.gridded.layout`), fills it from an
array or straight from a dataset in the file format (:mod:`~kitetow.wind.gridded.io`) and hands
the physics one of the compiled samplers (:mod:`~kitetow.wind.gridded.samplers`).
:func:`load_gridded` opens, validates and holds a file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Unpack

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kitetow._rng import seed_states
from kitetow.wind.base import WindSource
from kitetow.wind.gridded.errors import GriddedWindError
from kitetow.wind.gridded.io import open_gridded, read_frames, validate_dataset
from kitetow.wind.gridded.layout import (
    N_G,
    ZAxis,
    blob_layout,
    header,
    held_levels,
    level_range,
    pad_periodic,
)
from kitetow.wind.gridded.samplers import (
    KERNELS,
    STAGED_KERNELS,
    STAGED_ROWS,
    BelowFirstLevel,
    SamplingKeywords,
    SamplingOptions,
    TimeInterpolation,
    sample_points,
    z_row_starts,
)

if TYPE_CHECKING:  # xarray is imported lazily (it costs about 0.5 s)
    import xarray as xr

    from kitetow.config import GriddedWindConfig


class GriddedWind(WindSource):
    """Wind sampled from frames held in memory (the rules: :mod:`kitetow.wind.gridded`).

    Parameters
    ----------
    frames
        Velocities, shape ``(n_frames, nz, ny, nx, 3)`` [m/s]; copied to float32.
    z
        Heights of the levels in the file's coordinate, strictly increasing, ``(nz,)`` [m].
    x0, dx, y0, dy
        First coordinate and spacing of the periodic x and y axes [m].
    dt_frame
        Time between frames [s].
    source
        Where the frames came from (file name), for messages and :meth:`describe`.
    attrs
        Global attributes of the file (kept for :meth:`describe`).
    **options
        The fields of :class:`~kitetow.wind.gridded.samplers.SamplingOptions`:
        ``time_interpolation`` (``"hold"``, zero-order hold as in the paper, or ``"linear"``),
        ``amplification`` (factor on every component [-]), ``random_time_offset`` (if true,
        :attr:`time_offset_range` is the length of the series [s]), ``z_offset`` (height of
        the ground in the file's z coordinate [m]) and ``below_first_level`` (``"wall"``: add
        a zero level at the ground if the lowest level is above it, no slip; ``"clamp"``:
        constant below the lowest level).

    Notes
    -----
    The kernel's ``data`` is a tuple of one float32 array (the layout is described above
    :data:`~kitetow.wind.gridded.layout.G_INV_DX`): parameters, z tables and the frames
    ``(n_frames, nz, ny + 1, nx + 1, 3)``, in which the periodic images of the first row and
    column are stored (about 3 % more memory) so that a sample never wraps between its corners.
    """

    kind = "gridded"

    def __init__(
        self,
        frames: ArrayLike,
        z: ArrayLike,
        *,
        x0: float,
        dx: float,
        y0: float,
        dy: float,
        dt_frame: float,
        source: str = "<memory>",
        attrs: Mapping[str, Any] | None = None,
        **options: Unpack[SamplingKeywords],
    ) -> None:
        opts = SamplingOptions(**options)
        arr = np.asarray(frames)
        if arr.ndim != 5 or arr.shape[4] != 3 or min(arr.shape[:4]) < 1:
            raise GriddedWindError(
                f"{source}: frames must have shape (time, z, y, x, 3), got {arr.shape}"
            )
        interior = self._allocate(arr.shape[0], z, arr.shape[2], arr.shape[3], opts, source)
        interior[...] = arr
        self._finish(
            x0=x0, dx=dx, y0=y0, dy=dy, dt_frame=dt_frame, options=opts, source=source,
            attrs=attrs,
        )  # fmt: skip

    def _allocate(
        self, nt: int, z: ArrayLike, ny: int, nx: int, options: SamplingOptions, source: str
    ) -> NDArray[np.float32]:
        """Allocate the blob for ``nt`` frames on levels ``z``; return the view to fill.

        The view is ``(nt, nz, ny, nx, 3)``, the levels of the file (the added ground level,
        if any, is zero already).
        """
        z_offset = options.z_offset
        zc, wall = held_levels(z, z_offset, options.below_first_level, source)
        try:
            zt, o_lut, o_frames, size = blob_layout(nt, zc - z_offset, ny, nx)
        except GriddedWindError as err:
            raise GriddedWindError(f"{source}: {err}") from None
        nz = zc.size
        blob = np.zeros(size, dtype=np.float32)
        blob[o_lut : o_lut + zt.table.size] = zt.table.reshape(-1)
        self._blob = blob
        self._z = zc
        self._wall = wall
        self._tables: tuple[ZAxis, int] = (zt, o_lut)
        self._padded = blob[o_frames:].reshape(nt, nz, ny + 1, nx + 1, 3)
        return self._padded[:, int(wall) :, :ny, :nx, :]

    def _finish(
        self,
        *,
        x0: float,
        dx: float,
        y0: float,
        dy: float,
        dt_frame: float,
        options: SamplingOptions,
        source: str,
        attrs: Mapping[str, Any] | None,
    ) -> None:
        """Check the options, fill the periodic images and the parameter header."""
        where = source
        options.checked_time_interpolation(where)
        for name, val in (
            ("dx", dx),
            ("dy", dy),
            ("dt_frame", dt_frame),
            ("amplification", options.amplification),
        ):
            if not (math.isfinite(val) and val > 0):
                raise GriddedWindError(f"{where}: {name} = {val!r} must be finite and > 0")
        for name, val in (("x0", x0), ("y0", y0)):
            if not math.isfinite(val):
                raise GriddedWindError(f"{where}: {name} = {val!r} must be finite")
        padded = self._padded
        pad_periodic(padded)
        zt, o_lut = self._tables
        self._blob[: 2 * N_G] = header(
            self._blob.size, padded.shape, zt, o_lut, x0=x0, dx=dx, y0=y0, dy=dy,
            dt_frame=dt_frame, amplification=options.amplification, where=where,
        )  # fmt: skip
        # the sampler's data: the blob and, for a table of levels, where each of its rows
        # starts (the staged sampler's z intervals; one -inf for uniform levels)
        starts = z_row_starts(self._blob) if not zt.uniform else np.full(1, -np.inf)
        self._data: tuple[Any, ...] = (self._blob, starts)
        self._dx, self._dy, self._dt = float(dx), float(dy), float(dt_frame)
        self._x0, self._y0 = float(x0), float(y0)
        self.options = options.normalised()
        self.source = source
        self.attrs: dict[str, Any] = dict(attrs or {})

    # ------------------------------------------------------------------ the options
    @property
    def time_interpolation(self) -> TimeInterpolation:
        """``"hold"`` or ``"linear"`` (:class:`~kitetow.wind.gridded.samplers.SamplingOptions`)."""
        return self.options.time_interpolation

    @property
    def amplification(self) -> float:
        """Factor on every component [-]."""
        return self.options.amplification

    @property
    def random_time_offset(self) -> bool:
        """Whether episodes start at a random flow time (:attr:`time_offset_range`)."""
        return self.options.random_time_offset

    @property
    def z_offset(self) -> float:
        """Height of the ground in the file's z coordinate [m]."""
        return self.options.z_offset

    @property
    def below_first_level(self) -> BelowFirstLevel:
        """``"wall"`` or ``"clamp"``: the rule below the lowest level of the file."""
        return self.options.below_first_level

    # ------------------------------------------------------------------ WindSource interface
    @property
    def kernel(self) -> Callable[..., tuple[float, float, float]]:
        return KERNELS[self.time_interpolation]

    staged_rows = STAGED_ROWS

    @property
    def staged(self) -> Callable[..., tuple[float, float, float]] | None:
        """The staged form of :attr:`kernel` (the cell's corners cached per lane)."""
        return STAGED_KERNELS[self.time_interpolation]

    @property
    def data(self) -> tuple[Any, ...]:
        return self._data

    @property
    def time_offset_range(self) -> float:
        """The series length n_frames dt_frame [s] with ``random_time_offset``, else 0."""
        return self.period if self.random_time_offset else 0.0

    def describe(self) -> dict[str, Any]:
        nt, nz, ny, nx, _ = self.frames.shape
        return {
            "kind": self.kind,
            "source": self.source,
            "param_hash": str(self.attrs.get("param_hash", "")),
            "field_kind": str(self.attrs.get("kind", "")),
            "shape_tzyx": [int(nt), int(nz), int(ny), int(nx)],
            "dt_frame": self._dt,
            "x_period": self.x_period,
            "y_period": self.y_period,
            "z_levels": [float(self._z[0]), float(self._z[-1])],
            "time_interpolation": self.time_interpolation,
            "amplification": self.amplification,
            "random_time_offset": self.random_time_offset,
            "z_offset": self.z_offset,
            "below_first_level": self.below_first_level,
            "frozen_mean": bool(self.attrs.get("frozen_mean", 0)),
        }

    def mean_profile(self) -> GriddedWind:
        """The flow's mean profile as a source of its own: at each held level the average of
        the frames over x, y and time, the same at every point and time (one frame).

        The shear of the flow without its turbulence; the levels, the periods, the options
        and the length of the series (:attr:`period`, for random time offsets) stay.
        """
        f = self.frames
        nt, nz, ny, nx, _ = f.shape
        mean = np.zeros((nz, 3))
        for k in range(nt):  # frame by frame: no float64 copy of the whole series
            mean += f[k].mean(axis=(1, 2), dtype=np.float64)
        mean /= nt
        one = np.broadcast_to(mean.astype(np.float32)[None, :, None, None, :], (1, nz, ny, nx, 3))
        return GriddedWind(
            one, self._z, x0=self._x0, dx=self._dx, y0=self._y0, dy=self._dy,
            dt_frame=self.period, source=f"mean profile of {self.source}",
            attrs={**self.attrs, "frozen_mean": 1}, **self.options._asdict(),
        )  # fmt: skip

    def with_options(
        self,
        *,
        time_interpolation: TimeInterpolation | None = None,
        random_time_offset: bool | None = None,
    ) -> GriddedWind:
        """A source sharing these frames (no copy) with another time rule or offset option.

        (The amplification lives in the shared data; build a new source to change it.)
        """
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        if time_interpolation is not None:
            new.options = new.options._replace(
                time_interpolation=time_interpolation
            ).checked_time_interpolation(self.source)
        if random_time_offset is not None:
            new.options = new.options._replace(random_time_offset=bool(random_time_offset))
        return new

    # ------------------------------------------------------------------ properties
    @property
    def frames(self) -> NDArray[np.float32]:
        """The held frames ``(n_frames, nz, ny, nx, 3)`` [m/s], a view without the periodic images."""
        return self._padded[:, :, :-1, :-1, :]

    @property
    def z(self) -> NDArray[np.float64]:
        """Held levels in the file's z coordinate [m] (with the added ground level, if any)."""
        return self._z

    @property
    def n_frames(self) -> int:
        """Number of frames [-]."""
        return int(self._padded.shape[0])

    @property
    def dt_frame(self) -> float:
        """Time between frames [s]."""
        return self._dt

    @property
    def period(self) -> float:
        """Length of the series, after which the flow clock wraps [s]."""
        return self.n_frames * self._dt

    @property
    def x_period(self) -> float:
        """Streamwise period of the box [m]."""
        return (int(self._padded.shape[3]) - 1) * self._dx

    @property
    def y_period(self) -> float:
        """Spanwise period of the box [m]."""
        return (int(self._padded.shape[2]) - 1) * self._dy

    @property
    def resident_bytes(self) -> int:
        """Bytes held in memory by the sampler's data (frames and tables) [B]."""
        return int(self._blob.nbytes)

    # ------------------------------------------------------------------ helpers
    def sample(self, t: ArrayLike, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
        """Wind at many points (broadcast together) through the compiled kernel, ``(..., 3)`` [m/s].

        ``z`` is the height above the ground [m], as the physics passes it.
        """
        tb, xb, yb, zb = np.broadcast_arrays(
            *(np.asarray(q, dtype=np.float64) for q in (t, x, y, z))
        )
        shape = tb.shape
        out = np.empty((tb.size, 3))
        rng = seed_states(0, 1)[0]
        sample_points(
            self.kernel, self._data, rng,
            np.ascontiguousarray(tb.ravel()), np.ascontiguousarray(xb.ravel()),
            np.ascontiguousarray(yb.ravel()), np.ascontiguousarray(zb.ravel()), out,
        )  # fmt: skip
        return out.reshape((*shape, 3))

    @classmethod
    def from_dataset(
        cls,
        ds: xr.Dataset,
        *,
        z_max: float | None = None,
        source: str = "<dataset>",
        **options: Unpack[SamplingKeywords],
    ) -> GriddedWind:
        """Validate a dataset in the file format and hold the levels the kite can reach.

        ``z_max`` is the highest height above the ground the kite can reach [m] (normally the
        tether length); levels up to the first one at or above it are kept (one cell beyond),
        together with the highest level at or below the ground. ``None`` keeps every level.
        ``options`` are the fields of :class:`~kitetow.wind.gridded.samplers.SamplingOptions`.
        The values are read in pieces straight into the resident array (peak memory is the
        resident array plus about 64 MB).
        """
        opts = SamplingOptions(**options)
        geom = validate_dataset(ds, source)
        z_all = geom["z"]
        lo, hi = level_range(z_all, z_max, opts.z_offset)
        obj = object.__new__(cls)
        interior = obj._allocate(
            ds.sizes["time"], z_all[lo : hi + 1], ds.sizes["y"], ds.sizes["x"], opts, source
        )
        read_frames(ds, slice(lo, hi + 1), source, interior)
        obj._finish(
            x0=geom["x0"], dx=geom["dx"], y0=geom["y0"], dy=geom["dy"], dt_frame=geom["dt"],
            options=opts, source=source, attrs=dict(ds.attrs),
        )  # fmt: skip
        return obj

    @classmethod
    def from_config(cls, cfg: GriddedWindConfig) -> GriddedWind:
        """Load the file named by a ``kind = "gridded"`` configuration section."""
        return load_gridded(
            cfg.path, z_max=cfg.z_max_m, **SamplingOptions.from_config(cfg)._asdict()
        )


def load_gridded(
    path: str | Path, *, z_max: float | None = None, **options: Unpack[SamplingKeywords]
) -> GriddedWind:
    """Read, validate and hold a gridded wind file (see :meth:`GriddedWind.from_dataset`).

    ``options`` are the fields of :class:`~kitetow.wind.gridded.samplers.SamplingOptions`.
    Raises :class:`GriddedWindError` naming the file and the variable for a missing variable,
    wrong dims or units, a non-monotonic or non-uniform axis, a period that does not match the
    spacing, or non-finite velocities in the levels that are held.
    """
    p = Path(path)
    with open_gridded(p) as ds:
        return GriddedWind.from_dataset(ds, z_max=z_max, source=str(p), **options)
