"""stable-baselines3 ``VecEnv`` s directly over the compiled vector envs of both tasks.

No N Python environments: :class:`CompiledVecEnv` drives one compiled vector environment
(:class:`~kitetow.vector_env.CompiledVectorEnv`) in Gymnasium's same-step autoreset mode, which is
SB3's convention: ``step_wait`` returns the first observation of the new episode for an
environment that finished, with the last one in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` set for a time limit. Needs the ``deeprl`` extra
(``pip install 'kitetow[deeprl]'``); importing this module without stable-baselines3 raises an
ImportError saying so.

>>> from stable_baselines3 import PPO                    # doctest: +SKIP
>>> from kitetow.vector_env.sb3 import KiteTowVecEnv       # doctest: +SKIP
>>> venv = KiteTowVecEnv(64, observation="box", features=DEEP_FEATURES, action="box", seed=0)
>>> PPO("MlpPolicy", venv, seed=0).learn(100_000)        # doctest: +SKIP

:class:`KiteTowVecEnv` is the towing task's (:class:`~kitetow.vector_env.KiteTowVectorEnv`),
:class:`KitePumpVecEnv` the pumping task's (:class:`~kitetow.vector_env.KitePumpVectorEnv`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from kitetow.config import Config
from kitetow.env import DEEP_FEATURES
from kitetow.env.spaces import from_unit_box
from kitetow.vector_env import CompiledVectorEnv, KitePumpVectorEnv, KiteTowVectorEnv

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as err:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "kitetow.vector_env.sb3 needs stable-baselines3: pip install 'kitetow[deeprl]'"
    ) from err


class CompiledVecEnv(VecEnv):
    """stable-baselines3 ``VecEnv`` over one compiled vector environment ``vector_env`` (made
    in same-step autoreset mode); ``seed``: as for :class:`KiteTowVecEnv`.

    ``scale_action``: a Box action space is shown to the algorithm as ``Box(-1, 1)`` (the
    range stable-baselines3 recommends) and each action mapped affinely onto the environment's
    bounds before the step (-1 -> low, 1 -> high; beyond them the environment clips).

    ``infos[i]`` always holds ``TimeLimit.truncated``; at the end of an episode also
    ``terminal_observation`` and the last step's values of the vector env's
    ``final_info_keys``. :attr:`last_info` is the vector env's info of the last ``reset`` or
    step (Gymnasium's dict of float64 arrays with ``_key`` masks).
    """

    def __init__(
        self, vector_env: CompiledVectorEnv, *, seed: int | None = None, scale_action: bool = False
    ) -> None:
        if vector_env.autoreset_mode != gym.vector.AutoresetMode.SAME_STEP:
            raise ValueError(
                f"{type(self).__name__}: the vector environment must use SB3's same-step reset "
                "(autoreset_mode = AutoresetMode.SAME_STEP)"
            )
        self.vector_env = vector_env
        venv = self.vector_env
        space = venv.single_action_space
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None  # set: actions are scaled
        if scale_action:
            if not isinstance(space, gym.spaces.Box):
                raise ValueError(
                    f"scale_action: the action space is {space}, not a Box (nothing to scale)"
                )
            self._bounds = (space.low.astype(np.float64), space.high.astype(np.float64))
            space = gym.spaces.Box(-1.0, 1.0, space.shape, np.float32)
        super().__init__(venv.num_envs, venv.single_observation_space, space)
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None
        self.last_info: dict[str, Any] = {}

    # ------------------------------------------------------------------ the VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every environment with the pending seeds and options (then forget them)."""
        seeds = self._seeds
        seed_arg: list[int | None] | None = None if all(s is None for s in seeds) else seeds
        options = self._options[0] if self._options and self._options[0] else None
        if any(o != self._options[0] for o in self._options):
            raise ValueError(
                f"set_options: {type(self).__name__} takes the same options for every env"
            )
        obs, info = self.vector_env.reset(seed=seed_arg, options=options)
        self.last_info = info
        self.reset_infos = _split_info(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the actions of the next :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One decision of every environment: (obs, rewards, dones, infos) in SB3's form."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async(actions)")
        actions = np.asarray(self._actions)
        if self.vector_env.action_mode == "discrete":
            actions = actions.reshape(self.num_envs).astype(np.int64, copy=False)
        elif self._bounds is not None:
            actions = from_unit_box(actions.astype(np.float64), *self._bounds)
        obs, reward, terminated, truncated, info = self.vector_env.step(actions)
        self._actions = None
        self.last_info = info
        dones = terminated | truncated
        time_limit = truncated & ~terminated
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": False} for _ in range(self.num_envs)]
        if dones.any():
            final_obs = info["final_obs"]
            final_info = info["final_info"]
            for i in np.flatnonzero(dones).tolist():
                d = infos[i]
                d["TimeLimit.truncated"] = bool(time_limit[i])
                d["terminal_observation"] = final_obs[i]
                for key in self.vector_env.final_info_keys:
                    d[key] = final_info[key][i]
                self.reset_infos[i] = {
                    k: v[i]
                    for k, v in info.items()
                    if not k.startswith("_") and k in self.vector_env.reset_info_keys
                }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the vector environment."""
        self.vector_env.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds ``seed + i`` for the next :meth:`reset` (SB3's convention, as the base class)."""
        return super().seed(seed)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """An attribute of the (shared) environment, once per index: the spaces, ``config``,
        ``render_mode``, ``features``... of :class:`~kitetow.vector_env.KiteTowVectorEnv`
        (``observation_space`` and ``action_space`` are the single environment's)."""
        idx = list(self._get_indices(indices))
        if attr_name == "observation_space":
            value: Any = self.vector_env.single_observation_space
        elif attr_name == "action_space":
            value = self.action_space
        else:
            value = getattr(self.vector_env, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the shared vector environment (all indices at once only)."""
        idx = list(self._get_indices(indices))
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}): the environments share one compiled vector env; "
                "set an attribute for all of them (indices=None)"
            )
        setattr(self.vector_env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the shared vector environment once; its result for every index."""
        idx = list(self._get_indices(indices))
        result = getattr(self.vector_env, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        """False for every index: the environments are not Gymnasium-wrapped."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No images (the vector environment does not render)."""
        return [None for _ in range(self.num_envs)]


def _split_info(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's dict of arrays as a list of per-environment dicts (present keys only)."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, values in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        for i in range(n):
            if mask is None or mask[i]:
                out[i][key] = values[i]
    return out


def _no_autoreset_kwarg(name: str, kwargs: dict[str, Any]) -> None:
    if "autoreset_mode" in kwargs:
        raise ValueError(f"autoreset_mode: {name} always uses SB3's same-step reset")


class KiteTowVecEnv(CompiledVecEnv):
    """stable-baselines3 ``VecEnv`` of ``num_envs`` kite environments in one compiled call.

    Args:
        num_envs: number of environments N [-].
        config: the configuration (default ``Config()``).
        seed: seed of the first reset (environment i gets ``seed + i``); None: fresh entropy.
            ``seed()`` before a ``reset()`` sets it again, as for any SB3 ``VecEnv``.
        scale_action: with ``action="box"``, show the actions as ``Box(-1, 1)`` and map them
            onto the (alpha, psi) bounds (:class:`CompiledVecEnv`).
        **kwargs: the options of :class:`~kitetow.vector_env.KiteTowVectorEnv`
            (``observation``, ``features``, ``action``, ``rate_limit``, ``wind``, ``duration``,
            ``speed_bound``, ``batch``).

    ``infos[i]`` always holds ``TimeLimit.truncated``; at the end of an episode also
    ``terminal_observation`` and the last step's ``status``, ``distance`` [m], ``time`` [s],
    ``vehicle_x``, ``vehicle_y`` [m] and ``reward_crash`` [m]. The underlying vector
    environment is :attr:`vector_env`; :attr:`last_info` is its info of the last ``reset`` or
    step (at an episode end the ended environments' rows hold the new episode's reset info
    and ``final_info`` the last step's), for consumers that need every step's values, e.g.
    the float64 reward terms ``reward_decision`` and ``reward_crash`` [m].
    """

    def __init__(
        self,
        num_envs: int = 1,
        config: Config | None = None,
        *,
        seed: int | None = None,
        scale_action: bool = False,
        **kwargs: Any,
    ) -> None:
        _no_autoreset_kwarg(type(self).__name__, kwargs)
        vector_env = KiteTowVectorEnv(
            num_envs, config, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **kwargs
        )
        super().__init__(vector_env, seed=seed, scale_action=scale_action)


class KitePumpVecEnv(CompiledVecEnv):
    """stable-baselines3 ``VecEnv`` of ``num_envs`` pumping environments in one compiled call.

    Args:
        num_envs: number of environments N [-].
        config: the configuration (default ``Config()``; its ``[pump]`` section).
        seed: seed of the first reset (environment i gets ``seed + i``); None: fresh entropy.
        scale_action: with ``action="box"``, show the actions as ``Box(-1, 1)`` and map them
            onto the (alpha, psi, reel command) bounds before each step.
        **kwargs: the options of :class:`~kitetow.vector_env.KitePumpVectorEnv` (``wind``,
            ``duration`` [s], ``speed_bound`` [m/s], ``tension_bound`` [N], ``action``,
            ``rate_limit``).

    At the end of an episode ``infos[i]`` holds ``terminal_observation`` and the last step's
    ``status``, ``time`` [s], ``energy``, ``reel_work`` [J], ``mean_power`` [W],
    ``peak_tension`` [N], ``tether_length`` [m], ``reel_speed`` [m/s], ``kite_height`` [m].
    """

    def __init__(
        self,
        num_envs: int = 1,
        config: Config | None = None,
        *,
        seed: int | None = None,
        scale_action: bool = False,
        **kwargs: Any,
    ) -> None:
        _no_autoreset_kwarg(type(self).__name__, kwargs)
        vector_env = KitePumpVectorEnv(
            num_envs, config, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **kwargs
        )
        super().__init__(vector_env, seed=seed, scale_action=scale_action)


__all__ = ["DEEP_FEATURES", "CompiledVecEnv", "KitePumpVecEnv", "KiteTowVecEnv"]
