"""The stable-baselines3 algorithms of the deep-RL baselines, imported lazily.

``DQN`` (Discrete actions), ``PPO`` (Discrete or Box) and ``SAC`` / ``TD3`` (Box), all with
``MlpPolicy``. torch and stable-baselines3 are the optional extra ``deeprl``; importing this
module does not import them, :func:`sb3` does (with an install hint when they are missing).
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from kitetow.config import Config, ConfigError, DeepRLConfig

INSTALL_HINT = (
    "deep-RL baselines need the optional extra 'deeprl' (stable-baselines3 and torch): "
    "pip install 'kitetow[deeprl]'"
)
#: ``deeprl.algo`` -> stable-baselines3 class name.
ALGORITHMS: dict[str, str] = {"dqn": "DQN", "ppo": "PPO", "sac": "SAC", "td3": "TD3"}
#: Algorithms that learn from a replay buffer (saved with every checkpoint).
OFF_POLICY: frozenset[str] = frozenset({"dqn", "sac", "td3"})


def sb3() -> Any:
    """The ``stable_baselines3`` module; ``ImportError`` with the install hint if missing."""
    try:
        import stable_baselines3
        import torch  # noqa: F401  (stable-baselines3 imports it too; named in the hint)
    except ImportError as err:
        raise ImportError(f"{INSTALL_HINT} ({err})") from err
    return stable_baselines3


def algorithm_class(algo: str) -> Any:
    """The stable-baselines3 class of ``deeprl.algo``."""
    if algo not in ALGORITHMS:
        raise ConfigError(f"deeprl.algo = {algo!r}: valid: {', '.join(ALGORITHMS)}")
    return getattr(sb3(), ALGORITHMS[algo])


def check_kwargs(dc: DeepRLConfig) -> None:
    """``ConfigError`` naming ``deeprl.kwargs.<key>`` for a key that is not an argument of
    the algorithm's class (with the valid ones), or one another key of the section sets."""
    cls = algorithm_class(dc.algo)
    params = inspect.signature(cls.__init__).parameters
    valid = sorted(k for k in params if k not in ("self", "policy", "env", "_init_setup_model"))
    for key in dc.kwargs:
        if key not in params or key in ("self", "policy", "env"):
            raise ConfigError(
                f"invalid configuration: deeprl.kwargs.{key} = {dc.kwargs[key]!r}: not an "
                f"argument of stable_baselines3.{cls.__name__}; valid: {', '.join(valid)}"
            )
    if "policy_kwargs" in dc.kwargs and not isinstance(dc.kwargs["policy_kwargs"], dict):
        raise ConfigError(
            f"invalid configuration: deeprl.kwargs.policy_kwargs = "
            f"{dc.kwargs['policy_kwargs']!r}: expected a table"
        )


def set_torch_determinism(threads: int) -> None:
    """Make torch reproducible on the CPU: ``threads`` intra-op threads and deterministic
    kernels (process-wide settings of torch; a run sets them before building its model)."""
    import torch

    torch.set_num_threads(int(threads))
    torch.use_deterministic_algorithms(True)


def _model_kwargs(config: Config) -> dict[str, Any]:
    dc = deeprl_section(config)
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in dc.kwargs.items()}
    policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
    policy_kwargs.setdefault("net_arch", list(dc.net_arch))
    if dc.scale_observation and dc.observation == "box":
        from kitetow.deeprl.features import BoundsScaledExtractor

        policy_kwargs.setdefault("features_extractor_class", BoundsScaledExtractor)
    return {
        **kwargs,
        "learning_rate": dc.learning_rate,
        "gamma": dc.gamma,
        "policy_kwargs": policy_kwargs,
        "seed": config.seed,
        "device": "cpu",
        "verbose": 0,
    }


def make_model(config: Config, venv: Any) -> Any:
    """A new model of ``config.deeprl`` on the vector env ``venv`` (seeded with
    ``config.seed``). A value of ``deeprl.kwargs`` that the class refuses is a
    ``ConfigError`` naming the section."""
    dc = deeprl_section(config)
    check_kwargs(dc)
    set_torch_determinism(dc.torch_threads)
    cls = algorithm_class(dc.algo)
    kwargs = _model_kwargs(config)
    sigma = dc.noise_sigma
    if np.any(np.asarray(sigma) > 0):
        from kitetow.deeprl.noise import GaussianActionNoise

        dim = int(venv.action_space.shape[0])
        if isinstance(sigma, tuple) and len(sigma) != dim:
            raise ConfigError(
                f"invalid configuration: deeprl.action_noise = {list(sigma)}: {len(sigma)} "
                f"values for {dim} actions (one number, or one per action)"
            )
        kwargs["action_noise"] = GaussianActionNoise(sigma, venv.num_envs, dim, config.seed)
    try:
        return cls("MlpPolicy", venv, **kwargs)
    except (TypeError, ValueError, AssertionError) as err:
        raise ConfigError(
            f"invalid configuration: deeprl.kwargs = {dc.kwargs!r}: "
            f"stable_baselines3.{cls.__name__} refused them ({err})"
        ) from None


def load_model(config: Config, path: Any, venv: Any = None) -> Any:
    """The model saved at ``path`` (a ``.zip``), attached to ``venv`` if given."""
    dc = deeprl_section(config)
    set_torch_determinism(dc.torch_threads)
    cls = algorithm_class(dc.algo)
    return cls.load(path, env=venv, device="cpu")


def deeprl_section(config: Config) -> DeepRLConfig:
    """``config.deeprl``; ``ConfigError`` if the configuration has no ``[deeprl]`` section."""
    if config.deeprl is None:
        raise ConfigError(
            "invalid configuration: deeprl: required section is missing (a deep-RL run needs a "
            "[deeprl] table; see docs/deeprl.md)"
        )
    return config.deeprl
