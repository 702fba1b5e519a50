"""The sweep manifest ``DIR/sweep.json``: what a sweep directory holds and how far it got.

Written atomically (a temporary file, fsync, rename) by the one process that drives the sweep.
It records the sweep file, the mode, the axes, every trial's name, the keys it sets and the
SHA-256 of its configuration, and the last state of each trial (``queued``, ``running``,
``done``, ``failed`` with its error, ``interrupted``). Running the sweep again into the same
directory compares the trials with the manifest (:func:`check_against`).
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any

from kitetow._io import write_json
from kitetow._run_files import CONFIG_FILE
from kitetow.config import Config, load_config
from kitetow.sweep.spec import SweepError, SweepSpec, Trial, values_json

MANIFEST_FILE = "sweep.json"
TRIALS_DIR = "trials"
FORMAT = "kitetow-sweep-1"


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def write_manifest(sweep_dir: Path, data: dict[str, Any]) -> None:
    """Write ``sweep_dir/sweep.json`` atomically."""
    write_json(Path(sweep_dir) / MANIFEST_FILE, {**data, "updated": _now()}, sort_keys=False)


def read_manifest(sweep_dir: str | Path) -> dict[str, Any]:
    """The manifest of ``sweep_dir``; :class:`SweepError` if it is missing or damaged."""
    path = Path(sweep_dir) / MANIFEST_FILE
    if not path.is_file():
        raise SweepError(
            f"{sweep_dir}: not a sweep directory (no {MANIFEST_FILE}); expected the --out "
            "directory of kitetow sweep run"
        )
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise SweepError(f"{path}: damaged or not a sweep manifest ({err})") from None
    if data.get("format") != FORMAT or not isinstance(data.get("trials"), list):
        raise SweepError(f"{path}: not a sweep manifest (format {data.get('format')!r})")
    return data


def manifest_entry(t: Trial) -> dict[str, Any]:
    """A trial's entry in the manifest: name, keys, configuration digest and, in list mode,
    the name of its ``[[trial]]`` table (``listed``)."""
    entry = {"name": t.name, "values": values_json(t.values), "config_sha256": t.config_sha256}
    if t.listed is not None:
        entry["listed"] = t.listed
    return entry


def new_manifest(spec: SweepSpec) -> dict[str, Any]:
    """The manifest of a sweep that has not started."""
    return {
        "format": FORMAT,
        "sweep_file": str(spec.path.resolve()),
        "created": _now(),
        "mode": spec.mode,
        "evaluate": spec.evaluate,
        "axes": values_json(spec.axes),
        "trials": [manifest_entry(t) for t in spec.trials],
        "states": {t.name: {"state": "queued"} for t in spec.trials},
    }


def _changed_keys(old: Config, new: Config, n: int = 3) -> str:
    def flat(d: Any, prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    a, b = flat(old.model_dump(mode="json")), flat(new.model_dump(mode="json"))
    diff = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    shown = ", ".join(f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in diff[:n])
    return shown + (f" and {len(diff) - n} more" if len(diff) > n else "")


def check_against(spec: SweepSpec, manifest: dict[str, Any], sweep_dir: Path) -> dict[str, Any]:
    """The manifest for running ``spec`` again in ``sweep_dir``: every trial of the manifest
    must still be in ``spec`` with the same configuration (trials may be added, at the end).

    Raises :class:`SweepError` naming the first trial that changed or disappeared.
    """
    path = sweep_dir / MANIFEST_FILE
    new = {t.name: t for t in spec.trials}
    for entry in manifest["trials"]:
        name = entry["name"]
        if name not in new:
            raise SweepError(
                f"{spec.path}: trial {name}: in the sweep of {path} but not in this sweep file; "
                "expected every earlier trial (trials can be added, not removed; another --out "
                "starts a new sweep)"
            )
        if new[name].config_sha256 != entry["config_sha256"]:
            stored = sweep_dir / TRIALS_DIR / name / CONFIG_FILE
            detail = ""
            if stored.is_file():
                try:
                    detail = f" ({_changed_keys(load_config(stored), new[name].config)})"
                except ValueError:
                    detail = ""
            raise SweepError(
                f"{spec.path}: trial {name}: configuration changed since the sweep in "
                f"{sweep_dir} started{detail}; expected the same configuration (restore the "
                "sweep file and its base, or give another --out)"
            )
    known = {e["name"] for e in manifest["trials"]}
    out = dict(manifest)
    # entries of an earlier kitetow may lack "listed": take it from the spec
    out["trials"] = [{**e, **manifest_entry(new[e["name"]])} for e in manifest["trials"]]
    out["states"] = dict(manifest.get("states", {}))
    for t in spec.trials:
        if t.name not in known:
            out["trials"].append(manifest_entry(t))
            out["states"][t.name] = {"state": "queued"}
    out["sweep_file"] = str(spec.path.resolve())
    out["axes"] = values_json(spec.axes)
    out["evaluate"] = spec.evaluate
    return out
