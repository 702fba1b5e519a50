"""A wind named on the command line (``--wind SPEC``): a wind kind with its defaults, or the
``[wind]`` table of a TOML file, validated as a configuration file's wind section.

>>> from kitetow.config import Config
>>> spec = WindSpec.parse("linear")
>>> spec.name, spec.config_for(Config()).wind.kind
('linear', 'linear')

A file may hold other tables (a run's ``config.toml`` names the wind that run trained in);
only its ``[wind]`` table is read, and relative file names in it (``path``) are relative to
the file. The table is validated together with the configuration it joins
(:meth:`WindSpec.config_for`), so ``z_max = "tether"`` is that configuration's tether length
and every error names the file, the key, the value and what was expected.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kitetow.config import (
    Config,
    ConfigError,
    parse_config,
    read_toml,
    resolve_paths_in,
)
from kitetow.config._registry import WIND_KINDS


@dataclass(frozen=True)
class WindSpec:
    """One wind to fly in.

    Attributes
    ----------
    name
        Short name (the kind, or the file's stem; for a file called ``config.toml``, the name of
        its folder, e.g. a run directory): labels a column of a generalization matrix and a
        folder of its cells.
    spec
        The text it was parsed from (a kind or a file name, as given).
    table
        The ``[wind]`` table (parsed TOML, file names made absolute), not yet validated.
    source
        Where errors say the table comes from (the file, or ``--wind KIND``).
    """

    name: str
    spec: str
    table: dict[str, Any] = field(compare=False)
    source: str

    @classmethod
    def parse(cls, spec: str, option: str = "--wind") -> WindSpec:
        """A wind kind (:data:`~kitetow.config._registry.WIND_KINDS`, with its defaults) or a
        TOML file holding a ``[wind]`` table; a :class:`ConfigError` naming ``option`` and
        ``spec`` if it is neither."""
        if spec in WIND_KINDS:
            return cls(spec, spec, {"kind": spec}, f"{option} {spec}")
        path = Path(spec).expanduser()
        if not path.exists():
            raise ConfigError(
                f"{option} {spec!r}: not a wind kind ({', '.join(WIND_KINDS)}) and no such file; "
                "expected a kind or a TOML file with a [wind] table"
            )
        if path.is_dir():
            raise ConfigError(
                f"{option} {spec!r}: is a directory; expected a wind kind "
                f"({', '.join(WIND_KINDS)}) or a TOML file with a [wind] table"
            )
        data = resolve_paths_in(read_toml(path), path.resolve().parent)
        table = data.get("wind")
        if not isinstance(table, dict):
            found = "no [wind] table" if table is None else f"wind = {table!r} is not a table"
            raise ConfigError(
                f"{path}: {found}; expected a [wind] table with its kind (see docs/config.md)"
            )
        stem = path.stem
        if stem == "config":  # a run's config.toml: the run's name says more
            stem = path.resolve().parent.name or stem
        return cls(stem, spec, table, str(path))

    def config_for(self, config: Config) -> Config:
        """``config`` with its wind section replaced by this wind, validated as a configuration
        file's wind section (a :class:`ConfigError` naming :attr:`source`, key and value)."""
        data = config.model_dump(mode="python")
        data["wind"] = dict(self.table)
        return parse_config(data, source=self.source)


def wind_json(config: Config) -> str:
    """The validated wind section of ``config`` as canonical JSON (what an evaluation records)."""
    return json.dumps(config.wind.model_dump(mode="json"), sort_keys=True)


def describe_wind(section: Any) -> str:
    """A short description of a validated wind section, for tables and figure labels (SI units)."""
    kind = section.kind
    if kind == "constant":
        return "constant ({:g}, {:g}, {:g}) m/s".format(*section.velocity)
    if kind == "linear":
        return f"linear {section.v_ground:g} m/s + {section.shear:g}/s z"
    if kind in ("log", "lognoise"):
        text = f"{kind} v_ref {section.v_ref:g} m/s, z0 {section.z0:g} m"
        if kind == "lognoise":
            text += ", sigma ({:g}, {:g}, {:g}) m/s".format(*section.sigma)
        return text
    if kind == "gridded":
        text = f"gridded {Path(section.path).name}"
    elif kind == "synthetic":
        text = f"synthetic {section.params.mean.shape}, seed {section.params.seed}"
    else:  # pragma: no cover - a kind registered later
        return str(kind)
    if section.frozen_mean:
        text += ", mean profile"
    if section.amplification != 1.0:
        text += f", x{section.amplification:g}"
    return text


__all__ = ["WindSpec", "describe_wind", "wind_json"]
