"""kitetow: kite-towed vehicle simulation, turbulent wind and reinforcement-learning control.

Reproduces and extends Orzan, Leone, Mazzolini, Oyero & Celani, "Optimizing Airborne Wind Energy
with Reinforcement Learning". Importing the package registers the Gymnasium environment
``kitetow/KiteTow-v0`` and ``kitetow/KitePump-v0`` (the environment modules are imported only by ``gymnasium.make`` and, for
the compiled vector environment, ``gymnasium.make_vec``).

Layers (``docs/architecture.md``): config -> physics | wind -> rl -> env | runs -> analysis -> cli.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("kitetow")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"


def _register_env() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # gymnasium is a core dependency; be quiet if a stripped install lacks it
        return
    if "kitetow/KiteTow-v0" not in registry:
        register(
            id="kitetow/KiteTow-v0",
            entry_point="kitetow.env:KiteTowEnv",
            vector_entry_point="kitetow.vector_env:KiteTowVectorEnv",
        )
    if "kitetow/KitePump-v0" not in registry:
        register(
            id="kitetow/KitePump-v0",
            entry_point="kitetow.pump_env:KitePumpEnv",
            vector_entry_point="kitetow.vector_env:KitePumpVectorEnv",
        )


_register_env()

__all__ = ["__version__"]
