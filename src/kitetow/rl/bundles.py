"""The typed bundles the compiled kernels take, built from the configuration once.

A compiled kernel above the physics step (the trainer's chunk, the environment step, the
vector environment step, the evaluation's episode loop) takes its fixed inputs as a few named
values instead of long lists of arrays:

* :class:`~kitetow.physics.params.PhysicsBundle` ``(p, cl, cd, alpha, psi)``: the physics
  parameter vector and the aerodynamic and control tables;
* :class:`TaskBundle` ``(edges, rp, sp, ic)``: the observation grid, the reward, schedule
  and initial-condition parameters of the RL task;
* the integrator step, the wind sampler with its data, and the batch kernel's wind hooks stay
  separate arguments (:class:`WindArgs` carries them on the Python side): a tuple holding two or
  more compiled functions would become one of numba's first-class function types, whose calls
  are indirect and cannot be inlined into the physics step.

Both bundles are flat NamedTuples of arrays, which numba passes by value into any kernel,
also into the body of a parallel (``prange``) loop; a tuple nested in a tuple would not go
there. :func:`build` makes them from a configuration and a wind in one place; the trainer, the
evaluator, the Gymnasium environment, the vector environment and :func:`kitetow.sim.simulate`
take its :class:`Bundles`, so each configuration is packed once per use.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from kitetow.config import Config
from kitetow.physics.batch import BATCH_FUSED, batch_wind
from kitetow.physics.integrators import Integrator, integrator
from kitetow.physics.params import PhysicsBundle, pack
from kitetow.rl.episode import initial_params
from kitetow.rl.rewards import reward_params
from kitetow.rl.schedules import schedule_params
from kitetow.rl.spaces import ObservationSpace


class TaskBundle(NamedTuple):
    """The fixed parameters of the RL task, as one value for the compiled kernels.

    Attributes:
        edges: beta bin edges of the observation [rad] (``n_beta + 1`` increasing values).
        rp: reward parameters (``RP_*`` of :mod:`kitetow.rl.rewards`), SI units.
        sp: learner and schedule parameters (``SP_*`` of :mod:`kitetow.rl.schedules`).
        ic: initial-condition parameters (``IC_*`` of :mod:`kitetow.rl.episode`), SI units.
    """

    edges: NDArray[np.float64]
    rp: NDArray[np.float64]
    sp: NDArray[np.float64]
    ic: NDArray[np.float64]


@dataclass(frozen=True)
class WindArgs:
    """The wind as the physics kernels receive it: separate arguments, not one tuple.

    Attributes:
        kernel: the compiled sampler (the source's staged form in the batch kernel's staged
            mode), ``kernel(data, rng, t, x, y, z) -> (u, v, w)`` [m/s].
        data: its read-only data tuple.
        prefetch, lane_step: the hooks of the SIMD batch kernel
            (:func:`kitetow.physics.batch.batch_mode`; the scalar kernels ignore them).
        batch: True when these are the batch kernel's hooks and wind function.
    """

    kernel: Any
    data: Any
    prefetch: Any
    lane_step: Any
    batch: bool


@dataclass(frozen=True)
class Bundles:
    """Everything fixed that the compiled kernels of one configuration take.

    Attributes:
        config: the validated configuration.
        wind: the wind source (:class:`kitetow.wind.base.WindSource`).
        phys: the physics bundle (:func:`kitetow.physics.params.pack`).
        task: the RL task's parameters (:class:`TaskBundle`).
        space: the observation grid.
        integrator: the registry entry of ``config.integrator.scheme``.
        batch_wind: what :func:`kitetow.physics.batch.batch_wind` says of this integrator and
            wind: the batch kernel's hooks and wind function, or None if it does not take them.
    """

    config: Config
    wind: Any
    phys: PhysicsBundle
    task: TaskBundle
    space: ObservationSpace
    integrator: Integrator
    batch_wind: tuple[tuple[Any, Any], Any] | None

    @property
    def step(self) -> Any:
        """The compiled integrator step."""
        return self.integrator.step

    @property
    def batch_capable(self) -> bool:
        """True when the SIMD batch kernel takes this integrator and wind."""
        return self.batch_wind is not None

    def wind_args(self, batch: bool, data: Any = None) -> WindArgs:
        """The wind arguments of the batch kernel (``batch`` and :attr:`batch_capable`) or of
        the scalar kernels; ``data`` replaces the source's data tuple (e.g. as a tuple)."""
        data = self.wind.data if data is None else data
        if batch and self.batch_wind is not None:
            (prefetch, lane_step), kernel = self.batch_wind
            return WindArgs(kernel, data, prefetch, lane_step, True)
        prefetch, lane_step = BATCH_FUSED
        return WindArgs(self.wind.kernel, data, prefetch, lane_step, False)

    def with_ic(self, ic: NDArray[np.float64]) -> Bundles:
        """The same bundles with other initial-condition parameters (``IC_*``)."""
        return dataclasses.replace(self, task=self.task._replace(ic=ic))


def build(
    config: Config,
    wind: Any = None,
    *,
    duration: float | None = None,
    budget: int | None = None,
) -> Bundles:
    """Pack ``config`` (and ``wind``, default :func:`kitetow.wind.make_wind` of
    ``config.wind``) into the kernels' bundles.

    ``duration`` [s] overrides the episode length (``config.episode.duration``), ``budget``
    [decisions] the one the schedules are scaled to (``config.train.budget_decisions``).
    """
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(config.wind)
    entry = integrator(config.integrator.scheme)
    space = ObservationSpace.from_config(config)
    task = TaskBundle(
        edges=space.beta_edges,
        rp=reward_params(config),
        sp=schedule_params(config, budget),
        ic=initial_params(config, float(wind.time_offset_range)),
    )
    return Bundles(
        config=config,
        wind=wind,
        phys=pack(config, duration=duration),
        task=task,
        space=space,
        integrator=entry,
        batch_wind=batch_wind(entry.wind_at_start, wind),
    )
