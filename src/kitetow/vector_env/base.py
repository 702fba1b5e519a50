""":class:`CompiledVectorEnv`: what the compiled vector environments share.

A task's vector environment (:class:`~kitetow.vector_env.KiteTowVectorEnv`,
:class:`~kitetow.vector_env.KitePumpVectorEnv`) keeps N environments in arrays and advances
them with one call of a compiled kernel per step. This base class holds everything that does
not depend on the task: the checks of ``num_envs``, ``autoreset_mode`` and ``render_mode``,
per-environment seeding (a numpy Generator per environment, seeded as a single env's
``np_random``), ``reset`` with Gymnasium's ``reset_mask``, the modes of the kernel's rows,
Gymnasium's next-step and same-step autoreset bookkeeping, the rewards, flags and info dicts
(filled after the step kernel by a second compiled pass, :func:`~.kernels.step_arrays`),
``final_obs`` / ``final_info``, and pickling (the compiled entry points are bound again).

A subclass allocates ``_modes``, ``_status``, ``_res`` and ``_final_res`` (one result row per
environment: the kernel writes each step's and each restart's values there, and the last
values of an ended episode into ``_final_res`` in same-step mode), ``_x0`` and ``_final_x0``;
it sets :attr:`~CompiledVectorEnv.info_layout` (the info keys' result columns) and
:attr:`~CompiledVectorEnv.reward_cols`, and implements the hooks below
(``_kernel_function``, ``_kernel_args``, ``_start_env``, ``_set_actions``,
``_observations``, and ``_draw_next_env`` when it draws no streams ahead).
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
from kitetow._rng import kernel_streams
from kitetow.physics.layout import STATUS_NAMES
from kitetow.vector_env.kernels import (
    INFO_PRESENT,
    INFO_STARTED,
    INFO_STEPPED,
    MODE_IDLE,
    MODE_RESET,
    MODE_STEP,
    info_arrays,
    step_arrays,
)

_STATUS_ARRAY = np.array([STATUS_NAMES[k] for k in sorted(STATUS_NAMES)], dtype=object)
_INT64 = np.dtype(np.int64)
# a step writes the autoreset flags into the modes as they are
assert (MODE_STEP, MODE_RESET) == (False, True)


class InfoLayout:
    """The info keys of a task's vector env that come from its result rows.

    ``present``, ``stepped``, ``started``: (name, column) of the keys of steps and resets, of
    steps only, of resets only; the column :data:`~kitetow.vector_env.kernels.INFO_DISTANCE`
    is the result column ``distance_col`` minus the episode's start x (``distance``), which a
    started episode takes from the result column ``x0_col`` (-1: no start x). ``int_keys``: keys given as int64 (the
    rest are float64). Besides these every info has ``status``.
    """

    def __init__(
        self,
        present: Sequence[tuple[str, int]],
        stepped: Sequence[tuple[str, int]] = (),
        started: Sequence[tuple[str, int]] = (),
        *,
        distance_col: int = 0,
        x0_col: int = -1,
        int_keys: Sequence[str] = (),
    ) -> None:
        keys = [*present, *stepped, *started]
        self.names = tuple(name for name, _ in keys)
        self.mask_names = ("_status", *("_" + name for name in self.names))
        self.cols = np.array([j for _, j in keys], dtype=np.int64)
        groups = [INFO_PRESENT] * len(present) + [INFO_STEPPED] * len(stepped)
        self.groups = np.array(groups + [INFO_STARTED] * len(started), dtype=np.int64)
        self.distance_col = int(distance_col)
        self.x0_col = int(x0_col)
        self.int_keys = tuple(int_keys)
        #: value rows of the three groups: [0, a), [a, b), [b, len(names))
        self.a, self.b = len(present), len(present) + len(stepped)
        a, b = self.a, self.b
        # the names of the rows an info holds: (values, masks) with every group, without the
        # started group (the rows zipped with these end early), the present group alone
        self.with_all = (self.names, self.mask_names)
        self.without_started = (self.names[:b], self.mask_names[: b + 1])
        self.present_only = (self.names[:a], self.mask_names[: a + 1])
        self.started_only = (self.names[b:], self.mask_names[b + 1 :])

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
    _unpicklable: tuple[str, ...] = ("_kernel", "_args", "_info_kernel", "_step_kernel")
    #: The info keys taken from the result rows (set by the subclass).
    info_layout: InfoLayout
    #: The result columns whose sum is the reward (set by the subclass).
    reward_cols: NDArray[np.int64]
    #: Kernel streams drawn ahead per environment (0: the subclass draws each next start in
    #: ``_draw_next_env``; M > 0: the episode starts take the streams of ``_streams`` in order,
    #: M at a time from the environment's generator).
    streams_ahead: int = 0

    # subclass state (allocated by the subclass's __init__)
    _modes: NDArray[np.int64]
    _status: NDArray[np.int64]
    _res: NDArray[np.float64]
    _final_res: NDArray[np.float64]
    _x0: NDArray[np.float64]  # each episode's start x [m] (the origin of a distance key)
    _final_x0: NDArray[np.float64]  # the start x of the episode that ended in the step [m]
    _next_rng: NDArray[np.uint64]  # the kernel stream of each environment's next episode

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
        self._streams = np.zeros((self.num_envs, self.streams_ahead, 4), dtype=np.uint64)
        self._stream_pos = np.zeros(self.num_envs, dtype=np.int64)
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
        """Draw the random parts of environment ``i``'s next episode start from ``gen`` (a
        subclass with :attr:`streams_ahead` = 0; with M > 0 the starts take the streams drawn
        ahead and this is never called)."""
        raise NotImplementedError

    def _set_actions(self, actions: Any) -> None:
        """Check the batch of actions and write it into the kernel's action buffer."""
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
        x0: NDArray[np.float64] | None = None,
    ) -> dict[str, Any]:
        """Gymnasium's dict of arrays (with ``_key`` masks) of the step info of the
        environments ``stepped`` and the reset info of those ``started``, from their result
        rows ``res`` (:attr:`info_layout`, one compiled pass; distances from the start x
        ``x0``, default the current episodes').

        Keys of both kinds take the row of either (the kernels write the reset's values,
        e.g. time 0, into the same entries); keys of one kind only are present if an
        environment is of that kind and masked to it; absent entries are 0 (None for
        ``status``), as :class:`gymnasium.vector.SyncVectorEnv` does.
        """
        lay = self.info_layout
        k, n = len(lay.names), self.num_envs
        vals, masks = np.empty((k, n)), np.empty((k + 1, n), dtype=np.bool_)
        n_present = self._info_kernel(
            res, lay.cols, lay.groups, lay.distance_col, self._x0 if x0 is None else x0,
            stepped, started, vals, masks,
        )  # fmt: skip
        return self._info_dict(
            status, list(vals), list(masks), n_present, bool(stepped.any()), started,
            bool(started.any()),
        )  # fmt: skip

    def _info_dict(
        self,
        status: NDArray[np.int64],
        vals: list[NDArray[np.float64]],
        masks: list[NDArray[np.bool_]],
        n_present: int,
        any_stepped: bool,
        started: NDArray[np.bool_],
        any_started: bool,
    ) -> dict[str, Any]:
        """The info dict of the filled rows of the value and mask blocks (a kind's keys only
        if an environment of that kind is present)."""
        if n_present == 0:
            return {}
        st = _STATUS_ARRAY[status]
        if any_started:
            st[started] = "running"
        if n_present < self.num_envs:
            st[~masks[0]] = None
        lay = self.info_layout
        info: dict[str, Any] = {"status": st}
        if any_stepped:
            names, mask_names = lay.with_all if any_started else lay.without_started
            info.update(zip(names, vals))  # noqa: B905 (the rows of the groups left out end it)
            info.update(zip(mask_names, masks))  # noqa: B905
        else:
            names, mask_names = lay.present_only
            info.update(zip(names, vals))  # noqa: B905
            info.update(zip(mask_names, masks))  # noqa: B905
            if any_started:
                names, mask_names = lay.started_only
                info.update(zip(names, vals[lay.b :], strict=True))
                info.update(zip(mask_names, masks[lay.b + 1 :], strict=True))
        for key in lay.int_keys:
            if key in info:
                info[key] = info[key].astype(np.int64)
        return info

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
        k = len(lay.names)
        idle = np.full(self.num_envs, MODE_IDLE, dtype=np.int64)  # no environment starts
        step_args = (
            self._res, self._status, idle, False, self._final_res, self.reward_cols,
            lay.x0_col, lay.cols, lay.groups, lay.distance_col, self._x0, self._final_x0,
            self._autoreset.copy(), self._streams, self._stream_pos, self._next_rng,
            np.empty((k + 1, self.num_envs)), np.empty((k + 4, self.num_envs), dtype=np.bool_),
        )  # fmt: skip
        step_arrays(*step_args)  # compiles (or loads); writes only the scratch arrays
        self._step_kernel = fast_entry(step_arrays, step_args)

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

    def _draw_streams(self, i: int) -> None:
        """Draw environment i's next :attr:`streams_ahead` kernel streams from its generator."""
        gen = self._gens[i]
        assert gen is not None
        self._streams[i] = kernel_streams(gen, self.streams_ahead)
        self._stream_pos[i] = 0

    def _take_stream(self, i: int) -> NDArray[np.uint64]:
        """Environment i's next kernel stream of those drawn ahead (drawing more if none is
        left)."""
        if self._stream_pos[i] >= self.streams_ahead:
            self._draw_streams(i)
        k = int(self._stream_pos[i])
        self._stream_pos[i] = k + 1
        return self._streams[i, k].copy()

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
        none = np.zeros(self.num_envs, dtype=np.bool_)
        return self._observations(self._res, False), self._info(self._res, self._status, none, mask)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Advance every environment by one decision (one compiled call), then fill the
        rewards, flags and info arrays in a second (:func:`.kernels.step_arrays`)."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._set_actions(actions)
        self._modes[:] = self._autoreset  # MODE_RESET where the episode ended, else MODE_STEP
        self._kernel(*self._args)
        n = self.num_envs
        lay = self.info_layout
        same = self.autoreset_mode == AutoresetMode.SAME_STEP
        k = len(lay.names)
        floats = np.empty((k + 1, n))
        bools = np.empty((k + 4, n), dtype=np.bool_)
        n_started, n_ended, n_used_up = self._step_kernel(
            self._res, self._status, self._modes, same, self._final_res, self.reward_cols,
            lay.x0_col, lay.cols, lay.groups, lay.distance_col, self._x0, self._final_x0,
            self._autoreset, self._streams, self._stream_pos, self._next_rng, floats, bools,
        )  # fmt: skip
        reward, *vals = floats
        terminated, truncated, started, *masks = bools
        status = self._status
        info = self._info_dict(status, vals, masks, n, n_started < n, started, n_started > 0)
        if same and n_ended:
            info.update(self._final_entries(status, terminated | truncated))
        obs = self._observations(self._res, False)
        if n_used_up:
            for i in np.flatnonzero(self._stream_pos >= self.streams_ahead).tolist():
                self._draw_streams(i)
        if n_started and not self.streams_ahead:
            self._draw_next(np.flatnonzero(started).tolist())
        return obs, reward, terminated, truncated, info

    def _final_entries(self, status: NDArray[np.int64], ended: NDArray[np.bool_]) -> dict[str, Any]:
        """``final_obs`` and ``final_info`` (with masks) of the episodes that ended this step."""
        if not ended.any():
            return {}
        final = self._final_res
        none = np.zeros(self.num_envs, dtype=np.bool_)
        final_info = self._info(final, status, ended, none, self._final_x0)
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
        a = actions if type(actions) is np.ndarray else np.asarray(actions)
        if a.dtype == _INT64 and a.shape == (n,):  # the usual case: one reduction for both ends
            if a.view(np.uint64).max() > n_actions - 1:  # a negative one wraps to >= 2**63
                raise ValueError(f"actions = {a}: every action must be in [0, {n_actions})")
            return a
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

    def _check_box(self, actions: Any, dim: int, what: str) -> NDArray[Any]:
        """``actions`` as N finite rows of ``dim`` targets (``what`` names them, with units),
        else a ``ValueError``."""
        n = self.num_envs
        a = np.asarray(actions)
        if a.shape != (n, dim) or not np.issubdtype(a.dtype, np.number):
            raise ValueError(
                f"actions: must be {n} rows of {what} (shape ({n}, {dim})), got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"actions: every target of {what} must be finite")
        return a

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (no processes, no figures)."""
