"""The wind interface: a Python object that owns a compiled sampler and its data.

Every wind source exposes

* ``kernel``: a numba-compiled function ``kernel(data, rng, t, x, y, z) -> (u_x, u_y, u_z)``
  giving the wind velocity [m/s] in the world frame (x streamwise, y spanwise, z up, ground at
  z = 0) at time ``t`` [s] and position ``(x, y, z)`` [m]. ``rng`` is the uint64[4] generator
  state of the environment (:mod:`kitetow._rng`), used only by stochastic sources, so results
  do not depend on the number of threads.
* ``data``: a tuple of numpy arrays the kernel reads (never written during a run).
* ``time_offset_range``: episodes may start at a flow time drawn uniformly in
  [0, time_offset_range) [s]; 0 means every episode starts at flow time 0.

The physics kernels receive ``(kernel, data)`` as arguments, so :mod:`kitetow.physics` never
imports this package and numba compiles one specialisation per wind kind (no if-chain over
kinds in the hot loop).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from kitetow._rng import seed_states


class WindSource(ABC):
    """Base class of every wind source."""

    #: Registered name of the kind (the ``kind`` key of the wind configuration).
    kind: str = ""
    #: The sampler is deterministic arithmetic on its arguments and data (no random numbers,
    #: no gathers from tables), so the SIMD batch kernel can inline it into its vectorised step
    #: (:func:`kitetow.physics.batch.batch_mode`); other winds are sampled for the lanes
    #: before each step.
    vectorisable: bool = False
    #: The sampler draws from the environment's random stream ``rng``.
    stochastic: bool = False
    #: Rows of the batch kernel's per-lane scratch that :attr:`staged` uses (0: no staged form).
    staged_rows: int = 0

    @property
    def staged(self) -> Callable[..., tuple[float, float, float]] | None:
        """The sampler in the batch kernel's staged form, or None (the default).

        One compiled function ``staged(lane, rng, t, x, y, z, form)`` with ``lane = (data, zs,
        b, k)``: the source's :attr:`data`, the batch kernel's 2-D float64 scratch ``zs``, and
        the lane's place in it, rows ``b .. b + staged_rows`` of column ``k``. ``form`` is a
        constant at each call site (the inlined code keeps one branch):

        * 1, the *stage*: a scalar call for one lane, before a step, whenever the check failed
          (and before the first step). It may read :attr:`data` and write the lane's rows;
          returns zeros.
        * 0, the *evaluation*: the wind at the point from the lane's rows only, vectorisable
          arithmetic (no loads from :attr:`data`, no gathers, no random numbers), equal to
          :attr:`kernel` bit for bit wherever the check passes.
        * 2, the *check*, after every step at the lane's new point: ``(1.0, 0.0, 0.0)`` while
          the rows still give :attr:`kernel`'s value there, ``(0.0, 0.0, 0.0)`` otherwise
          (vectorisable, as the evaluation).

        See :data:`kitetow.physics.batch.BATCH_STAGED` and ``docs/physics.md``.
        """
        return None

    @property
    @abstractmethod
    def kernel(self) -> Callable[..., tuple[float, float, float]]:
        """The compiled sampler ``kernel(data, rng, t, x, y, z) -> (u, v, w)``."""

    @property
    @abstractmethod
    def data(self) -> tuple[Any, ...]:
        """The arrays the sampler reads."""

    @property
    def time_offset_range(self) -> float:
        """Width of the window of random flow-time offsets at episode start [s]."""
        return 0.0

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (kind and parameters) for run metadata."""

    def velocity(self, t: float, x: float, y: float, z: float, seed: int = 0) -> np.ndarray:
        """Wind [m/s] at one point, from Python (slow; for tests and plots)."""
        rng = seed_states(seed, 1)[0]
        return np.array(self.kernel(self.data, rng, float(t), float(x), float(y), float(z)))

    def sample_profile(
        self, z: np.ndarray, t: float = 0.0, x: float = 0.0, y: float = 0.0
    ) -> np.ndarray:
        """Wind at heights ``z`` [m] above one ground point, shape ``(len(z), 3)`` [m/s]."""
        return np.stack([self.velocity(t, x, y, float(zi)) for zi in np.asarray(z)])

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.describe().items() if k != "kind")
        return f"{type(self).__name__}({params})"
