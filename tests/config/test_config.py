"""Configuration: defaults, TOML round trip, and errors that name file, key and value."""

from __future__ import annotations

from pathlib import Path

import pytest

from kitetow.config import Config, ConfigError, dump_config, load_config, parse_config
from kitetow.config._registry import INTEGRATOR_NAMES
from kitetow.physics.integrators import (
    INTEGRATORS,
    ORDER,
    REGISTRY,
    STAGES,
    WIND_AT_START,
    integrator,
)


def test_defaults_are_the_papers_faithful_set() -> None:
    c = Config()
    assert (c.kite.mass, c.kite.area, c.tether.length) == (1.0, 5.0, 50.0)
    assert (c.vehicle.mass, c.vehicle.friction_coefficient) == (40.0, 0.4)
    assert (c.atmosphere.air_density, c.atmosphere.gravity) == (1.225, 9.806)
    assert c.aero.alpha_deg == (6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0)
    assert c.integrator.scheme == "semi_implicit_euler"
    assert c.integrator.dt == 1e-3
    assert c.control.decision_interval == 0.25
    assert c.control.psi_deg == tuple(float(v) for v in range(-15, 16, 3))
    assert c.episode.crash_height == 1.0
    assert c.initial.theta0_deg == 60.0
    assert c.episode.n_decisions(c.control.decision_interval) == 1401


def test_toml_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    dump_config(Config(), path)
    assert load_config(path) == Config()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("[kite]\ncolour = 'red'\n", ["bad.toml", "kite.colour", "'red'", "unknown key"]),
        ("[kite]\nmass = -1.0\n", ["bad.toml", "kite.mass", "-1.0", "greater than 0"]),
        ("[kite]\nmass = 'heavy'\n", ["bad.toml", "kite.mass", "'heavy'"]),
        (
            "[aero]\nalpha_deg = [6.0, 4.0]\ncl = [1, 1]\ncd = [0.1, 0.1]\n",
            ["aero.alpha_deg", "strictly increasing"],
        ),
        ("[aero]\ncl = [1.0]\n", ["aero", "same length"]),
        (
            "[integrator]\nscheme = 'leapfrog'\n",
            ["integrator.scheme", "leapfrog", "semi_implicit_euler"],
        ),
        ("[wind]\nkind = 'hurricane'\n", ["wind", "hurricane"]),
        ("[control]\npsi_step_deg = 4.0\n", ["control", "multiple"]),
        ("[initial]\nvehicle_x_range = [10.0, 0.0]\n", ["initial.vehicle_x_range", "lo <= hi"]),
        ("seed = 1\n[tether]\nlength = 0\n", ["tether.length", "greater than 0"]),
    ],
)
def test_bad_values_are_named(tmp_path: Path, text: str, fragments: list[str]) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(_write(tmp_path, text))
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_unparseable_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_config(_write(tmp_path, "[kite\nmass = 1"))
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read"):
        load_config(tmp_path / "nope.toml")


def test_config_is_frozen_and_replace_validates() -> None:
    c = Config()
    with pytest.raises(ValueError, match="frozen"):
        c.kite.mass = 2.0  # type: ignore[misc]
    c2 = c.replace(kite={"mass": 2.0, "area": 5.0})
    assert c2.kite.mass == 2.0
    with pytest.raises(ConfigError, match=r"kite\.mass"):
        c.replace(kite={"mass": -2.0, "area": 5.0})


def _all_fields() -> list[tuple[str, str, str]]:
    """(section.key, description, annotation) of every leaf field of the default tree."""
    rows = []
    from kitetow.config.reference import OPTIONAL_SECTIONS

    c = Config()
    for section_name in Config.model_fields:
        section = getattr(c, section_name)
        if section is None:  # an optional section: its model's fields
            section = OPTIONAL_SECTIONS[section_name]()
        for name, info in getattr(type(section), "model_fields", {}).items():
            if name == "kind":
                continue
            rows.append((f"{section_name}.{name}", info.description or "", str(info.annotation)))
    return rows


def test_every_field_documents_its_unit() -> None:
    for key, description, annotation in _all_fields():
        if "float" in annotation or "int" in annotation:
            assert "[" in description, f"{key}: no [unit] in {description!r}"
            assert "]" in description, f"{key}: no [unit] in {description!r}"


def test_degrees_only_in_fields_named_deg() -> None:
    """An angle in degrees is always named *_deg; the radian views are derived properties."""
    for key, description, _ in _all_fields():
        assert ("[deg]" in description) == key.endswith("_deg"), key
    c = Config()
    assert c.initial.theta0_rad == pytest.approx(3.141592653589793 / 3)
    assert c.control.psi_rad[0] == pytest.approx(-15 * 3.141592653589793 / 180)


def test_integrator_names_match_the_registry() -> None:
    assert set(INTEGRATOR_NAMES) == set(INTEGRATORS)


def test_integrator_registry_entries() -> None:
    """One entry per scheme; the dict views and the lookup agree with it."""
    for name, entry in REGISTRY.items():
        assert entry.name == name
        assert integrator(name) is entry
        assert INTEGRATORS[name] is entry.step
        assert (ORDER[name], STAGES[name], WIND_AT_START[name]) == (
            entry.order,
            entry.stages,
            entry.wind_at_start,
        )
    assert REGISTRY["semi_implicit_euler"].wind_at_start
    assert not REGISTRY["rk4"].wind_at_start
    with pytest.raises(ValueError, match="unknown integrator 'euler'; valid: semi_implicit_euler"):
        integrator("euler")


def test_parse_config_accepts_partial_dicts() -> None:
    c = parse_config({"seed": 3, "wind": {"kind": "log", "v_ref": 2.0}})
    assert c.seed == 3
    assert c.wind.kind == "log"


@pytest.mark.parametrize("kind", ["gridded", "synthetic"])
def test_wind_z_max_follows_the_tether_length(tmp_path: Path, kind: str) -> None:
    wind = {"kind": kind, "path": "flow.nc"} if kind == "gridded" else {"kind": kind}
    c = parse_config({"tether": {"length": 40.0}, "wind": wind})
    assert c.wind.z_max == 40.0  # type: ignore[union-attr]
    assert c.wind.z_max_m == 40.0  # type: ignore[union-attr]
    path = tmp_path / "c.toml"
    assert "z_max = 40.0" in dump_config(c, path)  # the dump shows the value used
    assert load_config(path) == c
    # an explicit value at or above the tether length is kept; a new tether length is followed
    assert parse_config({"wind": {**wind, "z_max": 60.0}}).wind.z_max == 60.0  # type: ignore[union-attr]
    assert c.replace(tether={"length": 45.0}).wind.z_max == 45.0  # type: ignore[union-attr]
    # a section on its own does not know the tether: its default tether length is used
    assert Config.model_fields["tether"].default.length == 50.0
    cfg_cls = type(c.wind)
    assert cfg_cls.model_validate(wind).z_max_m == 50.0  # type: ignore[attr-defined]


def test_wind_z_max_below_the_tether_is_named(tmp_path: Path) -> None:
    text = "[wind]\nkind = 'gridded'\npath = 'flow.nc'\nz_max = 30.0\n"
    with pytest.raises(ConfigError) as info:
        load_config(_write(tmp_path, text))
    message = str(info.value)
    for fragment in ("bad.toml", "wind.z_max = 30.0", "tether length", "50.0 m"):
        assert fragment in message, (fragment, message)
