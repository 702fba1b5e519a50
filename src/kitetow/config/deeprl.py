"""Configuration of the deep-RL baselines (stable-baselines3 on the Gymnasium environment).

The section ``[deeprl]`` is optional: a configuration without it is a tabular SARSA run, and
its dump (and hence :func:`kitetow.rl.trainer.config_hash`) is the same as before the section
existed. The algorithm-specific ``kwargs`` are checked against the stable-baselines3 class
when a run starts (:func:`kitetow.deeprl.algos.check_kwargs`), because this layer may not
import the optional extra.

The Box feature names are listed here (:data:`BOX_FEATURE_NAMES`) because the configuration
may not import :mod:`kitetow.env`; the tests check they are the environment's.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from kitetow.config.base import KEY_ERROR, StrictModel

#: Algorithms of :mod:`kitetow.deeprl.algos` and the action spaces each accepts.
ALGO_ACTIONS: dict[str, tuple[str, ...]] = {
    "dqn": ("discrete",),
    "ppo": ("discrete", "box"),
    "sac": ("box",),
    "td3": ("box",),
}
#: Tasks a deep-RL run trains on: ``kitetow/KiteTow-v0`` or ``kitetow/KitePump-v0``.
TASKS: tuple[str, ...] = ("tow", "pump")
#: Algorithms whose policy is a distribution to draw actions from (``deeprl.stochastic``).
STOCHASTIC_ALGOS: tuple[str, ...] = ("ppo", "sac")
#: Algorithms that take exploration noise on their actions (``deeprl.action_noise``).
NOISE_ALGOS: tuple[str, ...] = ("sac", "td3")

#: The models of a deep-RL run an evaluation can fly (``deeprl.select``, ``--model``).
ModelChoice = Literal["final", "best"]
MODEL_CHOICES: tuple[str, ...] = get_args(ModelChoice)
#: Features of the environment's Box observation (:data:`kitetow.env.BOX_FEATURES`).
BOX_FEATURE_NAMES: tuple[str, ...] = (
    "alpha", "psi", "beta", "kite_height", "kite_x_rel", "kite_y_rel", "kite_vx", "kite_vy",
    "kite_vz", "vehicle_vx", "vehicle_vy", "time",
)  # fmt: skip
#: Arguments of the stable-baselines3 classes that other keys of the section set.
RESERVED_KWARGS: dict[str, str] = {
    "policy": "the policy is always 'MlpPolicy'",
    "env": "the environments are made from the configuration",
    "seed": "set the top-level seed",
    "learning_rate": "set deeprl.learning_rate",
    "action_noise": "set deeprl.action_noise",
    "gamma": "set deeprl.gamma",
    "device": "runs are on the CPU",
    "verbose": "progress is shown by kitetow",
    "tensorboard_log": "metrics are written into the run directory",
    "_init_setup_model": "internal to stable-baselines3",
}


def stochastic_refusal(algo: str) -> str | None:
    """Why ``algo``'s actions cannot be drawn from its policy (``deeprl.stochastic``,
    ``--stochastic``), or None when they can."""
    if algo in STOCHASTIC_ALGOS:
        return None
    need = " or ".join(repr(a) for a in STOCHASTIC_ALGOS)
    return f"algo {algo!r} has no action distribution to draw from; use {need}"


class DeepRLConfig(StrictModel):
    """Deep-RL baseline with stable-baselines3: algorithm, budget, networks, optimiser."""

    task: Literal["tow", "pump"] = Field(
        "tow",
        description=(
            "'tow': the towing task (kitetow/KiteTow-v0); 'pump': the pumping ground station "
            "(kitetow/KitePump-v0, its [pump] section; Discrete(27) or Box(3) actions, the "
            "Box(14) observation) [-]"
        ),
    )
    algo: Literal["dqn", "ppo", "sac", "td3"] = Field(
        "ppo", description="algorithm: 'dqn' (Discrete actions), 'ppo', 'sac' or 'td3' (Box) [-]"
    )
    action: Literal["discrete", "box"] | None = Field(
        None,
        description=(
            "action space: 'discrete' (the paper's 9 actions; pump: 27) or 'box' (continuous "
            "(alpha, psi) targets; pump: and the reel command); default: 'box' for sac and "
            "td3, 'discrete' otherwise [-]"
        ),
    )
    observation: Literal["discrete", "box"] = Field(
        "box",
        description="'box': continuous features; 'discrete': the paper's 792 states, one-hot [-]",
    )
    features: tuple[str, ...] | None = Field(
        None,
        description=(
            "Box features in order (names of docs/env.md); default alpha, psi, beta; box only [-]"
        ),
    )
    scale_observation: bool = Field(
        True,
        description=(
            "map each Box feature from its observation bounds to [-1, 1] as the networks' "
            "input layer (saved with the model); box observation only [-]"
        ),
    )
    scale_action: bool = Field(
        False,
        description=(
            "show Box actions to the algorithm as [-1, 1], mapped onto the action bounds "
            "(stable-baselines3's recommendation; the evaluation maps the model's actions from "
            "its own action space); box action only [-]"
        ),
    )
    total_decisions: int = Field(
        1_000_000,
        gt=0,
        description=(
            "training budget summed over the environments; an on-policy run finishes its last "
            "rollout [decisions]"
        ),
    )
    n_envs: int = Field(1, ge=1, description="environments stepped in lockstep [-]")
    net_arch: tuple[int, ...] = Field(
        (64, 64), min_length=1, description="hidden layer widths of every network [units]"
    )
    learning_rate: float = Field(3e-4, gt=0, description="optimiser step size [-]")
    gamma: float = Field(0.99, ge=0, le=1, description="discount factor per decision [-]")
    checkpoint_every_decisions: int = Field(
        50_000, ge=1, description="decisions between atomic checkpoints [decisions]"
    )
    validation_episodes: int = Field(
        0,
        ge=0,
        description=(
            "episodes the policy flies at every checkpoint (acting as deeprl.stochastic says), "
            "from starts and wind streams of their own (not the test episodes'); the best model "
            "so far is kept as best_model.zip (0: no validation) [-]"
        ),
    )
    validation_duration: float | None = Field(
        None,
        gt=0,
        description=(
            "length of a validation episode; default evaluate.duration (towing) or "
            "pump.duration (pumping) [s]"
        ),
    )
    select: ModelChoice = Field(
        "final",
        description=(
            "the model that evaluations of the run fly: 'final' (model.zip) or 'best' (the "
            "best validation score: mean distance for towing, mean reel power over the episode "
            "for pumping; needs validation_episodes > 0) [-]"
        ),
    )
    action_noise: float | tuple[float, ...] | None = Field(
        None,
        description=(
            "standard deviation of the Gaussian exploration noise added to the actions of "
            "sac or td3, as a fraction of each action's half range: one number, or one per "
            "action (towing: alpha, psi; pumping: alpha, psi, reel command); a numpy stream "
            "of the seed, saved with the model; default 0.1 for td3 (its authors' value; it "
            "has no other exploration), 0 for sac; 0: none [-]"
        ),
    )
    stochastic: bool = Field(
        False,
        description=(
            "validations and evaluations draw each action from the policy's action "
            "distribution (a numpy stream per episode, reproducible; ppo and sac) instead of "
            "taking its most likely action [-]"
        ),
    )
    torch_threads: int = Field(
        1, ge=1, description="torch intra-op threads (1: results independent of the machine) [-]"
    )
    kwargs: dict[str, Any] = Field(
        default_factory=dict,
        description=(
            "further keyword arguments of the stable-baselines3 class, e.g. n_steps, "
            "batch_size, buffer_size (checked against its signature when the run starts)"
        ),
    )

    @field_validator("net_arch")
    @classmethod
    def _positive_widths(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if any(w < 1 for w in v):
            raise ValueError(f"layer widths {list(v)}: every width must be >= 1")
        return v

    @field_validator("features")
    @classmethod
    def _known_features(cls, v: tuple[str, ...] | None) -> tuple[str, ...] | None:
        if v is None:
            return v
        unknown = [f for f in v if f not in BOX_FEATURE_NAMES]
        if unknown or not v:
            raise ValueError(
                f"unknown features {unknown}; valid: {', '.join(BOX_FEATURE_NAMES)}"
                if unknown
                else "need at least one feature"
            )
        if len(set(v)) != len(v):
            raise ValueError(f"features {list(v)}: each feature at most once")
        return v

    @field_validator("kwargs")
    @classmethod
    def _not_reserved(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, value in v.items():
            if key in RESERVED_KWARGS:
                raise PydanticCustomError(
                    KEY_ERROR,
                    "{key} = {value}: not allowed in deeprl.kwargs; {why}",
                    {"key": f"deeprl.kwargs.{key}", "value": repr(value),
                     "why": RESERVED_KWARGS[key]},
                )  # fmt: skip
        return v

    @model_validator(mode="after")
    def _consistent(self) -> DeepRLConfig:
        if self.action is not None and self.action not in ALGO_ACTIONS[self.algo]:
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: algo {algo} needs {need}",
                {"key": "deeprl.action", "value": repr(self.action), "algo": repr(self.algo),
                 "need": " or ".join(repr(a) for a in ALGO_ACTIONS[self.algo])},
            )  # fmt: skip
        if self.scale_action and self.action_kind != "box":
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: only Box actions are scaled (deeprl.action = {action})",
                {"key": "deeprl.scale_action", "value": "true", "action": repr(self.action_kind)},
            )
        if self.select == "best" and self.validation_episodes == 0:
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: a best model needs validations (set deeprl.validation_episodes)",
                {"key": "deeprl.select", "value": "'best'"},
            )
        noise = self.action_noise
        values: tuple[float, ...] = (
            () if noise is None else (noise if isinstance(noise, tuple) else (noise,))
        )
        if noise is not None and not (values and all(v >= 0 for v in values)):
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: expected a standard deviation >= 0, or one per action",
                {"key": "deeprl.action_noise", "value": noise},
            )
        if self.action_noise is not None and self.algo not in NOISE_ALGOS:
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: only sac and td3 add noise to their actions (algo {algo})",
                {"key": "deeprl.action_noise", "value": self.action_noise,
                 "algo": repr(self.algo)},
            )  # fmt: skip
        why = stochastic_refusal(self.algo) if self.stochastic else None
        if why is not None:
            raise PydanticCustomError(
                KEY_ERROR, "{key} = {value}: {why}",
                {"key": "deeprl.stochastic", "value": "true", "why": why},
            )  # fmt: skip
        if self.task == "pump":
            self._check_pump()
        if self.features is not None and self.observation != "box":
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: features are only used with deeprl.observation = 'box'",
                {"key": "deeprl.features", "value": list(self.features)},
            )
        return self

    def _check_pump(self) -> None:
        """The pumping env has one observation (Box(14)); its actions are Discrete(27) or
        Box(3), which the generic check matches with the algorithm."""
        for key, value, want in (
            ("observation", self.observation, ("box",)),
            ("features", self.features, (None,)),
        ):
            if value not in want:
                raise PydanticCustomError(
                    KEY_ERROR,
                    "{key} = {value}: the pump task has one observation (the Box of the 14 "
                    "features of docs/pump.md); leave it unset",
                    {"key": f"deeprl.{key}", "value": repr(value)},
                )

    @property
    def noise_sigma(self) -> float | tuple[float, ...]:
        """The exploration noise's standard deviation, ``action_noise`` (one number or one per
        action) or the algorithm's default (0.1 for td3, else 0) [fraction of the half
        range]."""
        if self.action_noise is not None:
            return self.action_noise
        return 0.1 if self.algo == "td3" else 0.0

    @property
    def action_kind(self) -> str:
        """The action space, ``action`` or the algorithm's default (``"discrete"``/``"box"``)."""
        return self.action if self.action is not None else ALGO_ACTIONS[self.algo][0]
