""":class:`CompiledVectorEnv`: what the compiled vector environments share.

A task's vector environment (:class:`~kitetow.vector_env.KiteTowVectorEnv`,
:class:`~kitetow.vector_env.KitePumpVectorEnv`) keeps N environments in arrays and advances
them with one call of a compiled kernel per step. This base class holds everything that does
not depend on the task: the checks of ``num_envs``, ``autoreset_mode`` and ``render_mode``,
per-environment seeding (a numpy Generator per environment, seeded as a single env's
``np_random``), ``reset`` with Gymnasium's ``reset_mask``, the modes of the kernel's rows,
Gymnasium's next-step and same-step autoreset bookkeeping, ``final_obs`` / ``final_info``,
the status entry of the info dicts, and pickling (the compiled entry points are bound again).

A subclass allocates ``_modes``, ``_status``, ``_res`` and ``_final_res`` (one result row per
environment: the kernel writes each step's and each restart's values there, and the last
values of an ended episode into ``_final_res`` in same-step mode) and implements the hooks
below (``_kernel_function``, ``_kernel_args``, ``_start_env``, ``_draw_next_env``,
``_set_actions``, ``_rewards``, ``_observations``, ``_info``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from kitetow._jit import fast_entry
from kitetow.physics.layout import CRASHED, NONFINITE, STATUS_NAMES, TIME_LIMIT
from kitetow.vector_env.kernels import (
    INFO_PRESENT,
    INFO_STARTED,
    INFO_STEPPED,
    MODE_IDLE,
    MODE_RESET,
    MODE_STEP,
    info_arrays,
)

_STATUS_ARRAY = np.array([STATUS_NAMES[k] for k in sorted(STATUS_NAMES)], dtype=object)
# terminated[status] (a crash or a non-finite state) and truncated[status] (the time limit)
_TERMINATED = np.array([k in (CRASHED, NONFINITE) for k in sorted(STATUS_NAMES)])
_TRUNCATED = np.array([k == TIME_LIMIT for k in sorted(STATUS_NAMES)])


class InfoLayout:
    """The info keys of a task's vector env that come from its result rows.

    ``present``, ``stepped``, ``started``: (name, column) of the keys of steps and resets, of
    steps only, of resets only; the column :data:`~kitetow.vector_env.kernels.INFO_DISTANCE` is the result column
    ``distance_col`` minus the episode's start x (``distance``). ``int_keys``: keys given as
    int64 (the rest are float64). Besides these every info has ``status``.
    """

    def __init__(
        self,
        present: Sequence[tuple[str, int]],
        stepped: Sequence[tuple[str, int]] = (),
        started: Sequence[tuple[str, int]] = (),
        *,
        distance_col: int = 0,
        int_keys: Sequence[str] = (),
    ) -> None:
        keys = [*present, *stepped, *started]
        self.names = tuple(name for name, _ in keys)
        self.mask_names = ("_status", *("_" + name for name in self.names))
        self.cols = np.array([j for _, j in keys], dtype=np.int64)
        groups = [INFO_PRESENT] * len(present) + [INFO_STEPPED] * len(stepped)
        self.groups = np.array(groups + [INFO_STARTED] * len(started), dtype=np.int64)
        self.distance_col = int(distance_col)
        self.int_keys = tuple(int_keys)
        #: value rows of the three groups: [0, a), [a, b), [b, len(names))
        self.a, self.b = len(present), len(present) + len(stepped)

    def __repr__(self) -> str:
        return f"InfoLayout({self.names!r})"


def check_autoreset_mode(autoreset_mode: AutoresetMode | str) -> AutoresetMode:
    """``autoreset_mode`` as an :class:`AutoresetMode` (NEXT_STEP or SAME_STEP), else a
    ``ValueError`` naming the two."""
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError as err:
        raise ValueError(
            f"autoreset_mode = {autoreset_mode!r}: must be AutoresetMode.NEXT_STEP or "
            "AutoresetMode.SAME_STEP"
        ) from err
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(f"autoreset_mode = {mode}: must be AutoresetMode.NEXT_STEP or SAME_STEP")
    return mode


class CompiledVectorEnv(VectorEnv[Any, Any, Any]):
    """N environments of one task in arrays, advanced by one compiled call per step."""

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    #: The single environment's Gymnasium id (named in messages).
    env_id: str = ""
    #: Per-environment info keys the SB3 ``VecEnv`` copies into ``infos[i]`` at an episode end.
    final_info_keys: tuple[str, ...] = ()
    #: Info keys of a reset (the SB3 ``VecEnv``'s ``reset_infos``).
    reset_info_keys: frozenset[str] = frozenset()
    #: ``"discrete"`` (integer actions) or ``"box"`` (float rows), set by the subclass.
    action_mode: str = "discrete"
    #: Attributes holding compiled functions (dropped when pickled, bound again after).
    _unpicklable: tuple[str, ...] = ("_kernel", "_args", "_info_kernel")
    #: The info keys taken from the result rows (set by the subclass).
    info_layout: InfoLayout

    # subclass state (allocated by the subclass's __init__)
    _modes: NDArray[np.int64]
    _status: NDArray[np.int64]
    _res: NDArray[np.float64]
    _final_res: NDArray[np.float64]
    _x0: NDArray[np.float64]  # each episode's start x [m] (the origin of a distance key)

    def _init_common(
        self,
        num_envs: int,
        autoreset_mode: AutoresetMode | str,
        render_mode: str | None,
        decision_interval: float,
        single_observation_space: gym.Space[Any],
        single_action_space: gym.Space[Any],
    ) -> None:
        """Check and set what every compiled vector environment has."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise ValueError(f"num_envs = {num_envs!r}: must be an integer >= 1")
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs}: must be >= 1")
        mode = check_autoreset_mode(autoreset_mode)
        if render_mode is not None:
            raise ValueError(
                f"render_mode = {render_mode!r}: the vector environment does not render; "
                f"render a single {self.env_id} instead"
            )
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.metadata = {
            **self.metadata,
            "autoreset_mode": mode,
            "render_fps": 1.0 / decision_interval,
        }
        self.autoreset_mode = mode
        self.single_observation_space = single_observation_space
        self.single_action_space = single_action_space
        self.observation_space = batch_space(single_observation_space, self.num_envs)
        self.action_space = batch_space(single_action_space, self.num_envs)
        self._gens: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._started = False

    # ------------------------------------------------------------------ hooks
    def _kernel_function(self) -> Callable[..., Any]:
        """The compiled step kernel (a numba dispatcher)."""
        raise NotImplementedError

    def _kernel_args(self) -> tuple[Any, ...]:
        """The kernel's arguments (buffers updated in place, so the tuple stays valid)."""
        raise NotImplementedError

    def _prepare_kernels(self) -> None:
        """Set what :meth:`_kernel_args` needs besides the arrays (compiled functions)."""

    def _start_env(
        self, i: int, gen: np.random.Generator, options: dict[str, Any], predrawn: bool
    ) -> None:
        """Start an episode in environment ``i`` (its row of ``_res`` gets the reset's values)
        and draw the random parts of its next episode start from ``gen``. ``predrawn``: the
        random parts of this start are the ones drawn ahead from the same generator (the next
        draws of a generator that goes on), else they are drawn from ``gen`` now (a new seed).
        """
        raise NotImplementedError

    def _draw_next_env(self, i: int, gen: np.random.Generator) -> None:
        """Draw the random parts of environment ``i``'s next episode start from ``gen``."""
        raise NotImplementedError

    def _set_actions(self, actions: Any) -> None:
        """Check the batch of actions and write it into the kernel's action buffer."""
        raise NotImplementedError

    def _rewards(self, res: NDArray[np.float64]) -> NDArray[np.float64]:
        """The rewards of result rows ``res``."""
        raise NotImplementedError

    def _observations(self, res: NDArray[np.float64], final: bool) -> Any:
        """The batched observations of result rows ``res`` (``final``: of the ended episodes)."""
        raise NotImplementedError

    def _single_observation(self, obs: Any) -> Any:
        """One environment's observation as the single environment returns it."""
        return obs

    def _info(
        self,
        res: NDArray[np.float64],
        status: NDArray[np.int64],
        stepped: NDArray[np.bool_],
        started: NDArray[np.bool_],
    ) -> dict[str, Any]:
        """Gymnasium's dict of arrays (with ``_key`` masks) of the step info of the
        environments ``stepped`` and the reset info of those ``started``, from their result
        rows ``res`` (:attr:`info_layout`; the arrays are fresh, one compiled pass).

        Keys of both kinds take the row of either (the kernels write the reset's values,
        e.g. time 0, into the same entries); keys of one kind only are present if an
        environment is of that kind and masked to it; absent entries are 0 (None for
        ``status``), as :class:`gymnasium.vector.SyncVectorEnv` does.
        """
        lay = self.info_layout
        n = self.num_envs
        vals = np.empty((len(lay.names), n))
        masks = np.empty((len(lay.names) + 1, n), dtype=np.bool_)
        n_present = self._info_kernel(
            res, lay.cols, lay.groups, lay.distance_col, self._x0, stepped, started, vals, masks
        )
        if n_present == 0:
            return {}
        st = _STATUS_ARRAY[status]
        any_started = bool(started.any())
        if any_started:
            st[started] = "running"
        if n_present < n:
            st[~masks[0]] = None
        info: dict[str, Any] = {"status": st}
        a, b = lay.a, lay.b
        info.update(zip(lay.names[:a], vals[:a], strict=True))
        info.update(zip(lay.mask_names[: a + 1], masks[: a + 1], strict=True))
        if stepped.any():
            info.update(zip(lay.names[a:b], vals[a:b], strict=True))
            info.update(zip(lay.mask_names[a + 1 : b + 1], masks[a + 1 : b + 1], strict=True))
        if any_started:
            info.update(zip(lay.names[b:], vals[b:], strict=True))
            info.update(zip(lay.mask_names[b + 1 :], masks[b + 1 :], strict=True))
        for key in lay.int_keys:
            if key in info:
                info[key] = info[key].astype(np.int64)
        return info

    def _on_started(self, idx: NDArray[np.intp], res: NDArray[np.float64]) -> None:
        """Environments ``idx`` started an episode inside the step (result rows ``res``)."""

    # ------------------------------------------------------------------ kernels, pickling
    def _bind_kernels(self) -> None:
        """Compile (or load) the step kernel and take its entry point for these types."""
        self._prepare_kernels()
        kernel = self._kernel_function()
        args = self._kernel_args()
        saved = self._modes.copy()
        self._modes[:] = MODE_IDLE  # a warm-up call that touches nothing
        kernel(*args)
        self._modes[:] = saved
        self._kernel = fast_entry(kernel, args)
        self._args = args
        lay = self.info_layout
        none = np.zeros(self.num_envs, dtype=np.bool_)
        info_args = (
            self._res, lay.cols, lay.groups, lay.distance_col, self._x0, none, none,
            np.empty((len(lay.names), self.num_envs)),
            np.empty((len(lay.names) + 1, self.num_envs), dtype=np.bool_),
        )  # fmt: skip
        info_arrays(*info_args)
        self._info_kernel = fast_entry(info_arrays, info_args)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for key in self._unpicklable:
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_kernels()

    # ------------------------------------------------------------------ seeding
    def _generator(self, i: int, seed: int | None) -> tuple[np.random.Generator, bool]:
        """Environment i's Generator, seeded as ``gym.Env.reset(seed=seed)`` seeds np_random,
        and whether it goes on (not seeded now, so its next start is already drawn)."""
        gen = self._gens[i]
        if seed is not None or gen is None:
            gen, _ = seeding.np_random(seed)
            self._gens[i] = gen
            return gen, False
        return gen, True

    def _draw_next(self, indices: Any) -> None:
        """Draw the next episode starts of environments ``indices``."""
        for i in indices:
            gen = self._gens[i]
            assert gen is not None
            self._draw_next_env(i, gen)

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, Sequence):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(
                    f"seed: a list of seeds must have num_envs = {n} entries, got {len(seeds)}"
                )
            return seeds
        raise ValueError(f"seed = {seed!r}: must be None, an int or a list of num_envs ints")

    def _reset_mask(self, mask: Any) -> NDArray[np.bool_]:
        n = self.num_envs
        if mask is None:
            return np.ones(n, dtype=np.bool_)
        mask = np.asarray(mask)
        if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(
                f"options['reset_mask'] = {mask!r}: must be a bool array of shape ({n},) "
                "with at least one True"
            )
        if not self._started and not mask.all():
            raise ValueError("options['reset_mask']: the first reset must reset every env")
        return mask

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode in every environment (or those of ``options["reset_mask"]``).

        ``seed``: None (continue each environment's generator; fresh entropy the first time),
        an int (environment i gets ``seed + i``) or a sequence of N ints or Nones. The other
        ``options`` go to every environment as the single environment's ``reset`` takes them;
        Gymnasium's ``reset_mask`` (a bool array of shape (N,)) resets only those.
        """
        seeds = self._seeds(seed)
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
        opts = dict(options or {})
        mask = self._reset_mask(opts.pop("reset_mask", None))
        for i in np.flatnonzero(mask).tolist():
            gen, goes_on = self._generator(i, seeds[i])
            self._start_env(i, gen, opts, goes_on)
        self._autoreset[mask] = False
        self._started = True
        res = self._res.copy()
        none = np.zeros(self.num_envs, dtype=np.bool_)
        return self._observations(res, False), self._info(res, self._status, none, mask)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Advance every environment by one decision (one compiled call)."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._set_actions(actions)
        resetting = self._autoreset.copy()
        modes = self._modes
        modes[:] = MODE_STEP
        modes[resetting] = MODE_RESET
        self._kernel(*self._args)
        status = self._status.copy()
        res = self._res.copy()
        terminated = _TERMINATED[status]
        truncated = _TRUNCATED[status]
        ended = terminated | truncated
        reward = self._rewards(res)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            started = resetting
            self._autoreset = ended
            info_extra: dict[str, Any] = {}
        else:
            started = ended
            info_extra = self._final_entries(status, ended)
            if ended.any():  # the ended rows of res hold the new episode's start
                reward[ended] = self._rewards(self._final_res[ended])
        idx = np.flatnonzero(started)
        if idx.size:
            self._on_started(idx, res)
        info = self._info(res, status, ~started, started)
        info.update(info_extra)
        if idx.size:
            self._draw_next(idx.tolist())
        return self._observations(res, False), reward, terminated, truncated, info

    def _final_entries(self, status: NDArray[np.int64], ended: NDArray[np.bool_]) -> dict[str, Any]:
        """``final_obs`` and ``final_info`` (with masks) of the episodes that ended this step."""
        if not ended.any():
            return {}
        final = self._final_res.copy()
        none = np.zeros(self.num_envs, dtype=np.bool_)
        final_info = self._info(final, status, ended, none)
        fobs = np.full(self.num_envs, None, dtype=object)
        obs_f = self._observations(final, True)
        for i in np.flatnonzero(ended).tolist():
            fobs[i] = self._single_observation(obs_f[i])
        return {
            "final_obs": fobs,
            "_final_obs": ended.copy(),
            "final_info": final_info,
            "_final_info": ended.copy(),
        }

    # ------------------------------------------------------------------ helpers
    def _check_discrete(self, actions: Any, n_actions: int) -> NDArray[Any]:
        """``actions`` as an array of N integers in [0, n_actions), else a ``ValueError``."""
        n = self.num_envs
        a = np.asarray(actions)
        if a.shape != (n,) or not (
            np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.bool_)
        ):
            raise ValueError(
                f"actions: must be {n} integers in [0, {n_actions}) (shape ({n},)), got shape "
                f"{a.shape} dtype {a.dtype}"
            )
        if a.size and (a.min() < 0 or a.max() > n_actions - 1):
            raise ValueError(f"actions = {a}: every action must be in [0, {n_actions})")
        return a

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no processes, no figures)."""
