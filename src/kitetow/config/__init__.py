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
from pydantic import (
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

from kitetow.config.base import KEY_ERROR, ConfigError, StrictModel, format_validation_error
from kitetow.config.deeprl import DeepRLConfig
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
from kitetow.config.pump import PumpConfig
from kitetow.config.rl import (
    EvaluateConfig,
    ObservationConfig,
    RewardConfig,
    SarsaConfig,
    TrainConfig,
    apply_sarsa_preset,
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
    "DeepRLConfig",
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
    "PumpConfig",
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
    "read_toml",
    "resolve_paths_in",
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
    deeprl: DeepRLConfig | None = None
    pump: PumpConfig | None = None

    @model_serializer(mode="wrap")
    def _omit_absent_deeprl(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Leave ``deeprl`` and ``pump`` out of the dump when they are not set: a tabular run's
        configuration (file, hash, checkpoint compatibility) is the same as before the sections
        existed."""
        data: dict[str, Any] = handler(self)
        for optional in ("deeprl", "pump"):
            if data.get(optional, 0) is None:
                del data[optional]
        return data

    @model_validator(mode="before")
    @classmethod
    def _presets(cls, data: Any) -> Any:
        """Fill in the keys of ``sarsa.preset`` that the configuration leaves out."""
        return apply_sarsa_preset(data) if isinstance(data, dict) else data

    @field_validator("wind")
    @classmethod
    def _z_max_follows_the_tether(cls, wind: Any, info: ValidationInfo) -> Any:
        """Resolve ``wind.z_max = "tether"`` to the tether length; refuse one below it."""
        tether = info.data.get("tether")  # absent if the tether section is invalid
        return wind if tether is None else resolve_z_max(wind, tether.length)

    @model_validator(mode="after")
    def _sections_agree(self) -> Config:
        """Rules that span sections, checked here so that a file valid for ``kitetow config
        check`` is valid for every command that runs it."""
        dt, interval = self.integrator.dt, self.control.decision_interval
        n = interval / dt
        if abs(n - round(n)) > 1e-6 * max(1.0, n):  # the rule of physics.params.steps_per
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: not a whole number of physics steps (integrator.dt = {dt} s); "
                "expected a multiple of integrator.dt",
                {"key": "control.decision_interval", "value": interval, "dt": dt},
            )
        if self.pump is not None and self.pump.time_constant < dt:
            raise PydanticCustomError(
                KEY_ERROR,
                "{key} = {value}: below the physics step (integrator.dt = {dt} s); expected at "
                "least integrator.dt",
                {"key": "pump.time_constant", "value": self.pump.time_constant, "dt": dt},
            )
        for key, value, grid in (
            ("initial.alpha0_deg", self.initial.alpha0_deg, self.aero.alpha_deg),
            ("initial.psi0_deg", self.initial.psi0_deg, self.control.psi_deg),
        ):
            if value != "random" and not any(abs(g - float(value)) < 1e-9 for g in grid):
                raise PydanticCustomError(
                    KEY_ERROR,
                    "{key} = {value}: not a value of the grid {grid} [deg]; expected one of "
                    "them or 'random'",
                    {"key": key, "value": value, "grid": [round(g, 9) for g in grid]},
                )
        return self

    def with_absolute_paths(self, base: str | Path | None = None) -> Config:
        """A copy whose relative file names (:data:`PATH_KEYS`) are made absolute against
        ``base`` (default: the working directory); ``self`` if there are none."""
        root = Path.cwd() if base is None else Path(base)
        data = self.model_dump(mode="python")
        changed = False
        for section, key in PATH_KEYS:
            value = data[section].get(key)
            if value is not None and not Path(value).expanduser().is_absolute():
                data[section][key] = root / Path(value).expanduser()
                changed = True
        return parse_config(data) if changed else self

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
        raise ConfigError(format_validation_error(err, source, data)) from None


def load_config(path: str | Path, *, resolve_paths: bool = False) -> Config:
    """Load and validate a TOML configuration file.

    With ``resolve_paths``, a relative file name in the file (``wind.path``,
    ``sarsa.q_init_path``) is taken relative to the directory of ``path`` and returned absolute,
    so that the configuration means the same from any working directory and can be stored
    elsewhere (the command line always does this). Without it the names are kept as written.
    """
    path = Path(path)
    data = read_toml(path)
    if resolve_paths:
        data = resolve_paths_in(data, path.resolve().parent)
    return parse_config(data, source=path)


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of the TOML configuration file ``path`` (not validated); a
    :class:`ConfigError` naming the file when it cannot be read or is not TOML."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: not a UTF-8 text file (byte {err.start}: {err.reason}); expected a TOML "
            "configuration"
        ) from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read configuration file ({err.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None


#: Keys whose values are file names (relative names are relative to the configuration file).
PATH_KEYS: tuple[tuple[str, str], ...] = (("wind", "path"), ("sarsa", "q_init_path"))


def resolve_paths_in(data: dict[str, Any], base: Path) -> dict[str, Any]:
    """``data`` (parsed TOML) with the relative file names of :data:`PATH_KEYS` made absolute
    against the folder ``base``."""
    out = dict(data)
    for section, key in PATH_KEYS:
        sec = out.get(section)
        if isinstance(sec, dict) and isinstance(sec.get(key), str) and sec[key]:
            value = Path(sec[key]).expanduser()
            out[section] = {**sec, key: str(value if value.is_absolute() else base / value)}
    return out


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
