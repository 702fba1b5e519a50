"""One validated parameter tree for kitetow, loaded from and dumped to TOML.

>>> from kitetow.config import Config
>>> Config().tether.length
50.0

Unknown keys, wrong types and out-of-range values raise :class:`ConfigError` naming the file,
the key path and the value. Derived values (grids in radians, decision counts) are properties,
never stored. See ``docs/config.md`` for every key with its unit.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import Field, ValidationError, ValidationInfo, field_validator

from kitetow.config.base import ConfigError, StrictModel, format_validation_error
from kitetow.config.physics import (
    AeroConfig,
    AtmosphereConfig,
    ControlConfig,
    EpisodeConfig,
    InitialConfig,
    IntegratorConfig,
    KiteConfig,
    TetherConfig,
    VehicleConfig,
)
from kitetow.config.rl import (
    EvaluateConfig,
    ObservationConfig,
    RewardConfig,
    SarsaConfig,
    TrainConfig,
)
from kitetow.config.wind import (
    Z_MAX_TETHER,
    ConstantWindConfig,
    GriddedWindConfig,
    LinearWindConfig,
    LogNoiseWindConfig,
    LogWindConfig,
    SyntheticParams,
    SyntheticWindConfig,
    WindConfig,
    resolve_z_max,
)

__all__ = [
    "AeroConfig",
    "AtmosphereConfig",
    "Config",
    "ConfigError",
    "ConstantWindConfig",
    "ControlConfig",
    "EpisodeConfig",
    "EvaluateConfig",
    "GriddedWindConfig",
    "InitialConfig",
    "IntegratorConfig",
    "KiteConfig",
    "LinearWindConfig",
    "LogNoiseWindConfig",
    "LogWindConfig",
    "ObservationConfig",
    "RewardConfig",
    "SarsaConfig",
    "SyntheticParams",
    "SyntheticWindConfig",
    "TetherConfig",
    "TrainConfig",
    "VehicleConfig",
    "WindConfig",
    "dump_config",
    "load_config",
    "parse_config",
]


class Config(StrictModel):
    """The whole parameter tree. Defaults reproduce the paper's run ``norail_final2``."""

    seed: int = Field(0, ge=0, description="the one seed every random stream is spawned from")
    kite: KiteConfig = KiteConfig()
    tether: TetherConfig = TetherConfig()
    vehicle: VehicleConfig = VehicleConfig()
    aero: AeroConfig = AeroConfig()
    atmosphere: AtmosphereConfig = AtmosphereConfig()
    integrator: IntegratorConfig = IntegratorConfig()
    control: ControlConfig = ControlConfig()
    episode: EpisodeConfig = EpisodeConfig()
    initial: InitialConfig = InitialConfig()
    wind: WindConfig = ConstantWindConfig()
    observation: ObservationConfig = ObservationConfig()
    reward: RewardConfig = RewardConfig()
    sarsa: SarsaConfig = SarsaConfig()
    train: TrainConfig = TrainConfig()
    evaluate: EvaluateConfig = EvaluateConfig()

    @field_validator("wind")
    @classmethod
    def _z_max_follows_the_tether(cls, wind: Any, info: ValidationInfo) -> Any:
        """Resolve ``wind.z_max = "tether"`` to the tether length; refuse one below it."""
        tether = info.data.get("tether")  # absent if the tether section is invalid
        return wind if tether is None else resolve_z_max(wind, tether.length)

    def replace(self, **sections: Any) -> Config:
        """A copy with some sections replaced (validated again).

        A ``wind.z_max`` equal to the old tether length follows a new ``tether`` section.
        """
        data = self.model_dump()
        follows = data["wind"].get("z_max") == self.tether.length
        if follows and "tether" in sections and "wind" not in sections:
            data["wind"]["z_max"] = Z_MAX_TETHER
        for k, v in sections.items():
            data[k] = v.model_dump() if isinstance(v, StrictModel) else v
        return parse_config(data)


def parse_config(data: dict[str, Any], source: str | Path | None = None) -> Config:
    """Validate a nested dict (e.g. parsed TOML) into a :class:`Config`."""
    try:
        return Config.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None


def load_config(path: str | Path) -> Config:
    """Load and validate a TOML configuration file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read configuration file ({err.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    return parse_config(data, source=path)


def _to_toml_data(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_toml_data(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list | tuple):
        return [_to_toml_data(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dump_config(config: Config, path: str | Path | None = None) -> str:
    """Serialise ``config`` to TOML (every key, defaults included); write it if ``path`` is given."""
    text = tomli_w.dumps(_to_toml_data(config.model_dump(mode="python")))
    if path is not None:
        Path(path).write_text(text, encoding="utf-8")
    return text
