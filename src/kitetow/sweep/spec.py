"""Sweep files: a base configuration plus axes (a grid) or listed trials, parsed and validated.

A sweep file is TOML::

    base = "train_quick.toml"      # a configuration file (relative to this file) or a table
    mode = "grid"                  # "grid": every combination of the axes; "list": [[trial]]
    evaluate = false               # run the standard evaluation after training
    cpus_per_trial = 1             # CPUs (and numba threads) of one trial on Ray

    [axes]                         # any dotted configuration key -> list of values
    seed = [0, 1, 2]
    wind = ["linear", "lognoise"]  # a wind kind (its defaults) or a table of wind keys
    sarsa.lr_n0 = [1e4, 3e4]

Every trial configuration is built and validated by :func:`load_sweep` before anything runs;
an unknown key or a bad value in any trial raises :class:`SweepError` naming the file, the
trial, the key, the value and what was expected.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kitetow.config import PATH_KEYS, Config, ConfigError, dump_config, parse_config

#: Keys a sweep file may hold at its top level.
TOP_KEYS: tuple[str, ...] = ("base", "mode", "evaluate", "cpus_per_trial", "axes", "trial")
MODES: tuple[str, ...] = ("grid", "list")
#: Characters of a trial name (it is a directory name).
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=+-]*$")
#: Characters a trial name may not hold (replaced by "-" in names made from values).
UNSAFE_NAME_CHARS = re.compile(r"[^A-Za-z0-9._=+-]+")


class SweepError(ValueError):
    """A sweep file, its manifest or its output directory is invalid. The message names the
    file, the key (or trial), the value and what was expected."""


@dataclass(frozen=True)
class Trial:
    """One trial of a sweep: its name (a directory name), the keys it sets and its config;
    ``listed``: the name of its ``[[trial]]`` table in list mode (None in grid mode), shared by
    the trials that cross it with ``[axes]``."""

    name: str
    values: dict[str, Any]
    config: Config
    listed: str | None = None

    @property
    def config_sha256(self) -> str:
        """SHA-256 of the configuration as the run directory stores it (every key)."""
        return config_digest(self.config)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed and validated sweep file."""

    path: Path
    mode: str
    axes: dict[str, list[Any]]
    trials: list[Trial]
    evaluate: bool = False
    cpus_per_trial: int = 1
    base: dict[str, Any] = field(default_factory=dict)

    @property
    def keys(self) -> list[str]:
        """Every configuration key some trial sets, in order of appearance (the table columns)."""
        out: dict[str, None] = {}
        for t in self.trials:
            out.update(dict.fromkeys(t.values))
        return list(out)


def config_digest(config: Config) -> str:
    """SHA-256 of ``config`` dumped to TOML with absolute file names (as in a run directory)."""
    return hashlib.sha256(dump_config(config.with_absolute_paths()).encode()).hexdigest()


# ----------------------------------------------------------------------------- helpers
def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"sarsa": {"lr0": x}}`` and ``{"sarsa.lr0": x}`` both as ``{"sarsa.lr0": x}``; a
    table under ``wind`` stays a value only when it is the whole ``wind`` value."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        full = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{full}."))
        else:
            out[full] = value
    return out


def _axes_of(table: Any, file: Path) -> dict[str, list[Any]]:
    """The axes table as ``dotted key -> list of values``."""
    if not isinstance(table, dict):
        raise SweepError(f"{file}: axes = {_show(table)}: expected a table of key = [values]")
    axes: dict[str, list[Any]] = {}

    def walk(sub: Mapping[str, Any], prefix: str) -> None:
        for key, value in sub.items():
            full = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(value, f"{full}.")
            elif not isinstance(value, list):
                raise SweepError(
                    f"{file}: axes.{full} = {_show(value)}: expected a list of values "
                    f"(e.g. {full} = [{_show(value)}])"
                )
            elif not value:
                raise SweepError(
                    f"{file}: axes.{full} = []: empty axis; expected a list of at least one value"
                )
            else:
                axes[full] = value

    walk(table, "")
    return axes


def _set_key(data: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Set the dotted ``key`` of the configuration dict ``data`` to ``value``.

    ``wind = "kind"`` selects a wind kind with its defaults; a table for a section sets each of
    its keys. Setting ``wind.kind`` to another kind than the base's starts from that kind's
    defaults (the keys of the base's wind belong to another model).
    """
    parts = key.split(".")
    if any(not p for p in parts):
        raise SweepError(f"{where}: {key} = {_show(value)}: not a key; expected a dotted key")
    if parts == ["wind"] and isinstance(value, str):
        parts, key = ["wind", "kind"], "wind.kind"
    if isinstance(value, dict):
        items = sorted(value.items(), key=lambda kv: kv[0] != "kind")  # kind first
        for k, v in items:
            _set_key(data, f"{key}.{k}", v, where)
        return
    if parts == ["wind", "kind"]:
        old = data.get("wind")
        if not isinstance(old, dict) or old.get("kind", "constant") != value:
            data["wind"] = {"kind": value}
            return
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif not isinstance(nxt, dict):
            sect = ".".join(parts[: i + 1])
            raise SweepError(
                f"{where}: {key} = {_show(value)}: {sect} is a value, not a section; expected a "
                "key of docs/config.md"
            )
        node = nxt
    node[parts[-1]] = copy.deepcopy(value)


def _resolve_paths(data: dict[str, Any], base: Path) -> dict[str, Any]:
    """Relative file names (:data:`kitetow.config.PATH_KEYS`) made absolute against ``base``."""
    for section, key in PATH_KEYS:
        sec = data.get(section)
        if isinstance(sec, dict) and isinstance(sec.get(key), str) and sec[key]:
            value = Path(sec[key]).expanduser()
            sec[key] = str(value if value.is_absolute() else base / value)
    return data


def _label(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return str(value.get("kind", "table"))
    if isinstance(value, list):
        return "+".join(_label(v) for v in value)
    return str(value)


def _short_keys(keys: Sequence[str]) -> dict[str, str]:
    """The last part of each dotted key, or the whole key where two axes share the last part."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


def _axis_labels(values: Sequence[Any]) -> list[str]:
    """A label per value of one axis; the values' positions where two labels would collide
    (tables of the same kind, numbers equal to 6 digits)."""
    labels = [_label(v) for v in values]
    distinct = {json.dumps(v, sort_keys=True, default=str) for v in values}
    if len(set(labels)) < len(distinct):
        return [str(i) for i in range(len(values))]
    return labels


def _grid_names(axes: Mapping[str, list[Any]]) -> list[str]:
    short = _short_keys(list(axes))
    labels = [_axis_labels(v) for v in axes.values()]
    names = []
    for combo in itertools.product(*labels):
        parts = [f"{short[k]}={lab}" for k, lab in zip(axes, combo, strict=True)]
        names.append(UNSAFE_NAME_CHARS.sub("-", "_".join(parts)))
    return names


# ----------------------------------------------------------------------------- loading
def _read_toml(path: Path, what: str) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise SweepError(
            f"{path}: not a UTF-8 text file (byte {err.start}); expected {what}"
        ) from None
    except OSError as err:
        raise SweepError(f"{path}: cannot read {what} ({err.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: not valid TOML: {err}; expected {what}") from None


def _base_of(raw: dict[str, Any], file: Path) -> dict[str, Any]:
    base = raw.get("base", {})
    if isinstance(base, str):
        path = Path(base).expanduser()
        path = path if path.is_absolute() else file.parent / path
        if not path.is_file():
            raise SweepError(
                f"{file}: base = {base!r}: no such file ({path}); expected a configuration file "
                "(relative to the sweep file) or a table of configuration keys"
            )
        data = _read_toml(path, "a TOML configuration")
        try:
            parse_config(data, source=path)  # the base alone must be valid
        except ConfigError as err:
            raise SweepError(f"{file}: base = {base!r}: {err}") from None
        return _resolve_paths(data, path.resolve().parent)
    if isinstance(base, dict):
        return _resolve_paths(copy.deepcopy(base), file.resolve().parent)
    raise SweepError(f"{file}: base = {_show(base)}: expected a configuration file name or a table")


def load_sweep(path: str | Path) -> SweepSpec:
    """Parse the sweep file ``path`` and build and validate the configuration of every trial.

    Raises :class:`SweepError` (an unknown key, an empty axis, duplicate trial names, a trial
    whose configuration is invalid) before anything runs.
    """
    file = Path(path)
    raw = _read_toml(file, "a sweep file (docs/sweep.md)")
    unknown = [k for k in raw if k not in TOP_KEYS]
    if unknown:
        k = unknown[0]
        raise SweepError(
            f"{file}: {k} = {_show(raw[k])}: unknown key; expected one of {', '.join(TOP_KEYS)} "
            "(configuration keys go under [axes], [[trial]] or base)"
        )
    listed = raw.get("trial")
    mode = raw.get("mode", "list" if listed is not None and "axes" not in raw else "grid")
    if mode not in MODES:
        raise SweepError(f"{file}: mode = {_show(mode)}: expected one of {', '.join(MODES)}")
    evaluate = raw.get("evaluate", False)
    if not isinstance(evaluate, bool):
        raise SweepError(f"{file}: evaluate = {_show(evaluate)}: expected true or false")
    cpus = raw.get("cpus_per_trial", 1)
    if isinstance(cpus, bool) or not isinstance(cpus, int) or cpus < 1:
        raise SweepError(f"{file}: cpus_per_trial = {_show(cpus)}: expected an integer >= 1")
    axes = _axes_of(raw["axes"], file) if "axes" in raw else {}
    base = _base_of(raw, file)

    if mode == "grid":
        if listed is not None:
            raise SweepError(
                f'{file}: trial: [[trial]] tables with mode = "grid"; expected mode = "list" '
                "(listed trials, crossed with [axes] if given) or no [[trial]] tables"
            )
        if not axes:
            raise SweepError(f'{file}: axes: missing; mode = "grid" expects an [axes] table')
        rows: list[tuple[str, dict[str, Any], str | None]] = [
            (n, v, None) for n, v in _grid_rows(axes)
        ]
    else:
        rows = list(_list_rows(listed, axes, file))

    seen: dict[str, int] = {}
    for i, (name, _, _) in enumerate(rows):
        if name in seen:
            raise SweepError(
                f"{file}: trial {name!r}: duplicate trial name (trials {seen[name]} and {i}); "
                "expected unique names (give each [[trial]] a distinct name, or distinct axis "
                "values)"
            )
        seen[name] = i

    root = file.resolve().parent
    trials: list[Trial] = []
    for name, values, table_name in rows:
        where = f"{file}: trial {name}"
        data = copy.deepcopy(base)
        for key, value in values.items():
            _set_key(data, key, value, where)
        _resolve_paths(data, root)
        try:
            config = parse_config(data, source=f"{file} (trial {name})")
        except ConfigError as err:
            raise SweepError(str(err)) from None
        trials.append(Trial(name, values, config, table_name))
    return SweepSpec(file, mode, axes, trials, evaluate, cpus, base)


def _grid_rows(axes: Mapping[str, list[Any]]) -> list[tuple[str, dict[str, Any]]]:
    combos = list(itertools.product(*axes.values()))
    names = _grid_names(axes)
    return [(n, dict(zip(axes, c, strict=True))) for n, c in zip(names, combos, strict=True)]


def _list_rows(
    listed: Any, axes: Mapping[str, list[Any]], file: Path
) -> list[tuple[str, dict[str, Any], str]]:
    """(trial name, keys it sets, name of its [[trial]] table) of a list-mode sweep."""
    if not isinstance(listed, list) or not listed:
        raise SweepError(f'{file}: trial: missing or empty; mode = "list" expects [[trial]] tables')
    width = len(str(len(listed) - 1))
    rows: list[tuple[str, dict[str, Any], str]] = []
    for i, table in enumerate(listed):
        if not isinstance(table, dict):
            raise SweepError(f"{file}: trial[{i}] = {_show(table)}: expected a table")
        table = dict(table)
        name = table.pop("name", f"trial-{i:0{width}d}")
        if not isinstance(name, str) or not _NAME_RE.match(name) or name in (".", ".."):
            raise SweepError(
                f"{file}: trial[{i}].name = {_show(name)}: expected a name of letters, digits "
                "and . _ = + - (it names the trial's directory)"
            )
        rows.append((name, _flatten(table), name))  # no keys: the base itself
    if not axes:
        return rows
    crossed = []
    for (name, values, _), (suffix, axis_values) in itertools.product(rows, _grid_rows(axes)):
        clash = set(values) & set(axis_values)
        if clash:
            key = sorted(clash)[0]
            raise SweepError(
                f"{file}: trial {name}: {key} is set by the trial and by axes.{key}; expected "
                "each key in one place"
            )
        crossed.append((f"{name}_{suffix}", {**values, **axis_values}, name))
    return crossed


def values_json(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` as JSON-safe data (TOML dates become strings)."""
    return json.loads(json.dumps(dict(values), default=str))
