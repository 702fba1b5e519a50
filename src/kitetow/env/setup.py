"""The options of an environment shell, validated once (:class:`EnvSetup`): spaces, packed
arrays, the episode start, the action check and the info dictionaries.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from kitetow.config import Config
from kitetow.env.kernels import FeatureBundle
from kitetow.env.spaces import (
    _RESET_OPTIONS,
    _STATUS,
    ACTION_MODES,
    AP_BOX,
    AP_MAX_DALPHA,
    AP_MAX_DPSI,
    BOX_FEATURES,
    DEFAULT_FEATURES,
    N_AP,
    RESET_INFO_FLOATS,
    STEP_INFO_FLOATS,
    V_N_STEPS,
    V_VX,
)
from kitetow.physics.decision import N_ACTIONS, max_spacing, reset_state
from kitetow.physics.layout import (
    P_DT,
    P_N_MAX,
    P_R,
    S_IALPHA,
    S_IPSI,
    S_WIND_T0,
)
from kitetow.physics.params import PhysicsBundle
from kitetow.rl.bundles import Bundles, TaskBundle, build
from kitetow.rl.episode import initial_params, reset_env_py
from kitetow.rl.spaces import ObservationSpace
from kitetow.wind import WindSource, make_wind


@dataclass(frozen=True)
class EnvSetup:
    """Everything a kitetow environment shell fixes at construction, shared by
    :class:`KiteTowEnv` and :class:`kitetow.vector_env.KiteTowVectorEnv`.

    :meth:`build` validates the constructor options; the episode start (:meth:`start_episode`),
    the action check (:meth:`action_vector`) and the info dictionaries (:meth:`step_info`,
    :meth:`reset_info`) are the same for one environment and for each of a vector's.
    """

    config: Config
    wind: WindSource
    #: The kernels' bundles of ``config`` and ``wind`` (:func:`kitetow.rl.bundles.build`).
    bundles: Bundles
    phys: PhysicsBundle
    space: ObservationSpace
    task: TaskBundle
    rp: NDArray[np.float64]
    ic: NDArray[np.float64]
    duration: float
    decision_interval: float
    max_decisions: int
    observation: str
    features: tuple[str, ...]
    codes: NDArray[np.int64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    #: ``(codes, low, high)`` as the kernels take them.
    fb: FeatureBundle
    speed_bound: float
    action: str
    rate_limit: bool
    ap: NDArray[np.float64]
    observation_space: spaces.Space[Any]
    action_space: spaces.Space[Any]

    @classmethod
    def build(
        cls,
        config: Config | None = None,
        *,
        observation: str = "discrete",
        features: Sequence[str] | None = None,
        action: str = "discrete",
        rate_limit: bool = True,
        wind: WindSource | None = None,
        duration: float | None = None,
        speed_bound: float = 100.0,
    ) -> EnvSetup:
        """Validate the options (``ValueError`` naming the bad one) and pack the arrays."""
        config = Config() if config is None else config
        if not isinstance(config, Config):
            raise TypeError(f"config = {config!r}: must be a kitetow.config.Config or None")
        if observation not in ("discrete", "box"):
            raise ValueError(f"observation = {observation!r}: must be 'discrete' or 'box'")
        if features is not None and observation != "box":
            raise ValueError("features are only used with observation='box'")
        if action not in ACTION_MODES:
            raise ValueError(f"action = {action!r}: must be one of {sorted(ACTION_MODES)}")
        if not isinstance(rate_limit, bool):
            raise ValueError(f"rate_limit = {rate_limit!r}: must be True or False")
        if not (math.isfinite(speed_bound) and speed_bound > 0):
            raise ValueError(f"speed_bound = {speed_bound}: must be finite and > 0 m/s")
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration = {duration}: must be finite and > 0 s")
        wind = make_wind(config.wind) if wind is None else wind
        bundles = build(config, wind, duration=duration)
        phys = bundles.phys
        space = bundles.space
        t_end = float(phys.p[P_N_MAX] * phys.p[P_DT])
        dt_dec = float(config.control.decision_interval)
        if observation == "discrete":
            feats: tuple[str, ...] = ()
            low = np.zeros(0)
            high = np.zeros(0)
            obs_space: spaces.Space[Any] = spaces.Discrete(space.n_states)
        else:
            feats = tuple(DEFAULT_FEATURES if features is None else features)
            low, high = _feature_bounds(phys, feats, float(speed_bound))
            obs_space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )
        ap = np.zeros(N_AP)
        act_space: spaces.Space[Any]
        if action == "discrete":
            act_space = spaces.Discrete(N_ACTIONS)
        else:
            ap[AP_BOX] = 1.0
            # one grid step per decision at most: the largest spacing of each grid
            ap[AP_MAX_DALPHA] = max_spacing(phys.alpha) if rate_limit else math.inf
            ap[AP_MAX_DPSI] = max_spacing(phys.psi) if rate_limit else math.inf
            lo = np.array([phys.alpha[0], phys.psi[0]], dtype=np.float32)
            hi = np.array([phys.alpha[-1], phys.psi[-1]], dtype=np.float32)
            act_space = spaces.Box(lo, hi, dtype=np.float32)
        codes = np.asarray([BOX_FEATURES[f][0] for f in feats], dtype=np.int64)
        return cls(
            config=config,
            wind=wind,
            bundles=bundles,
            phys=phys,
            space=space,
            task=bundles.task,
            rp=bundles.task.rp,
            ic=bundles.task.ic,
            duration=t_end,
            decision_interval=dt_dec,
            #: Steps of a full episode (T / dt_dec + 1; the last one integrates one physics step).
            max_decisions=math.floor(t_end / dt_dec + 1e-9) + 1,
            observation=observation,
            features=feats,
            codes=codes,
            low=low,
            high=high,
            fb=FeatureBundle(codes, low, high),
            speed_bound=float(speed_bound),
            action=action,
            rate_limit=rate_limit,
            ap=ap,
            observation_space=obs_space,
            action_space=act_space,
        )

    def action_vector(self, action: Any, act: NDArray[np.float64]) -> None:
        """Check one action and write it into ``act`` (float64[2], the kernels' form).

        Discrete: an integer in [0, 9) (``act[0]``). Box: two finite numbers (alpha, psi) [rad];
        values outside the space are clipped by the kernel (the targets of a command).
        """
        if self.action == "discrete":
            a = operator.index(action)
            if not 0 <= a < N_ACTIONS:
                raise ValueError(f"action = {action!r}: must be an integer in [0, {N_ACTIONS})")
            act[0] = a
            return
        arr = np.asarray(action, dtype=np.float64)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"action = {action!r}: must be two finite numbers (alpha, psi) [rad]")
        act[0] = arr[0]
        act[1] = arr[1]

    def start_episode(
        self, s: NDArray[np.float64], wrng: NDArray[np.uint64], options: dict[str, Any] | None
    ) -> tuple[float, float]:
        """Start an episode in ``s`` with the draws from ``wrng``; returns (x0, y0) [m].

        The trainer's start (:func:`kitetow.rl.episode.reset_env`), then the ``options``
        overrides (``x0``, ``y0`` [m], ``alpha0_deg``, ``psi0_deg``, ``wind_time_offset`` [s]).
        """
        opts = dict(options or {})
        unknown = set(opts) - _RESET_OPTIONS
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; valid: {sorted(_RESET_OPTIONS)}"
            )
        ic = self.ic
        if "alpha0_deg" in opts or "psi0_deg" in opts:
            ic = initial_params(
                self.config,
                float(self.wind.time_offset_range),
                opts.get("alpha0_deg"),
                opts.get("psi0_deg"),
            )
        ph = self.phys
        x0, y0 = reset_env_py(s, ph.p, ic, wrng, ph.n_alpha, ph.n_psi)
        if {"x0", "y0", "wind_time_offset"} & opts.keys():
            x0 = _finite_option(opts, "x0", x0)
            y0 = _finite_option(opts, "y0", y0)
            t0 = _finite_option(opts, "wind_time_offset", float(s[S_WIND_T0]))
            if t0 < 0:
                raise ValueError(f"reset option wind_time_offset = {t0}: must be >= 0 s")
            ini = self.config.initial
            reset_state(
                s, ph.p, x0, y0, ini.theta0_rad, ini.phi0_rad, int(s[S_IALPHA]),
                int(s[S_IPSI]), t0,
            )  # fmt: skip
        return float(x0), float(y0)

    @staticmethod
    def reset_info(v: list[float]) -> dict[str, Any]:
        """The ``info`` of a reset from the result vector ``v`` (``V_*``)."""
        info: dict[str, Any] = {"status": "running", "distance": 0.0}
        for key, j in RESET_INFO_FLOATS:
            info[key] = v[j]
        return info

    @staticmethod
    def step_info(v: list[float], status: int, x0: float) -> dict[str, Any]:
        """The ``info`` of a step from the result vector ``v``, the status and the start x0."""
        info: dict[str, Any] = {"status": _STATUS[status], "distance": v[V_VX] - x0}
        for key, j in STEP_INFO_FLOATS:
            info[key] = v[j]
        info["physics_steps"] = int(v[V_N_STEPS])
        return info


def _feature_bounds(
    ph: PhysicsBundle, features: Sequence[str], speed_bound: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(low, high) of the Box features [SI units]; ``ValueError`` for an unknown name."""
    unknown = [f for f in features if f not in BOX_FEATURES]
    if unknown or not features:
        raise ValueError(
            f"features = {list(features)}: need at least one of {', '.join(BOX_FEATURES)}"
            + (f" (unknown: {unknown})" if unknown else "")
        )
    if len(set(features)) != len(features):
        raise ValueError(f"features = {list(features)}: each feature at most once")
    r = float(ph.p[P_R])
    t_end = float((ph.p[P_N_MAX] + 1.0) * ph.p[P_DT])
    table = {
        "alpha": (float(ph.alpha.min()), float(ph.alpha.max())),
        "psi": (float(ph.psi.min()), float(ph.psi.max())),
        "beta": (-0.5 * math.pi, 0.5 * math.pi),
        "kite_height": (-r, r),
        "kite_x_rel": (-r, r),
        "kite_y_rel": (-r, r),
        "time": (0.0, t_end),
    }
    lo = np.array([table.get(f, (-speed_bound, speed_bound))[0] for f in features])
    hi = np.array([table.get(f, (-speed_bound, speed_bound))[1] for f in features])
    # the float32 space must contain the float32 cast of every clipped float64 value
    return lo.astype(np.float32).astype(np.float64), hi.astype(np.float32).astype(np.float64)


def _finite_option(opts: dict[str, Any], key: str, default: float) -> float:
    """``opts[key]`` as a finite float (``default`` when absent); ``ValueError`` otherwise."""
    if key not in opts:
        return default
    try:
        value = float(opts[key])
    except (TypeError, ValueError) as err:
        raise ValueError(f"reset option {key} = {opts[key]!r}: must be a number") from err
    if not math.isfinite(value):
        raise ValueError(f"reset option {key} = {value}: must be finite")
    return value
