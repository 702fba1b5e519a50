"""The records of an evaluation: their layouts (per episode, per decision, the trajectory),
the raw arrays of :func:`~kitetow.rl.evaluate.run_episodes`, the evaluation dataset built
from them, its netCDF file and its summary.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from typing import Protocol as TypingProtocol

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from kitetow import __version__
from kitetow.config import Config
from kitetow.physics.params import pack
from kitetow.rl.bundles import Bundles
from kitetow.rl.spaces import ObservationSpace

# ----------------------------------------------------------------------------- record layouts
#: Per-episode float results: name, unit, description.
EPISODE_FLOAT: tuple[tuple[str, str, str], ...] = (
    ("distance", "m", "final x_v - x0, distance along the mean wind"),
    ("path_length", "m", "length of the vehicle's path on the ground"),
    ("return", "m", "sum of rewards + terminal penalty"),
    ("duration", "s", "episode time at the end"),
    ("crash_time", "s", "time of the crash, NaN if none"),
    ("mean_power", "W", "mean traction power T e_r,h . v_v over the episode"),
    ("mean_height", "m", "mean kite height at the ends of the decisions"),
    ("x0", "m", "initial vehicle x"),
    ("y0", "m", "initial vehicle y"),
    ("x_final", "m", "final vehicle x"),
    ("y_final", "m", "final vehicle y"),
    ("wind_time_offset", "s", "flow time at the episode start"),
)
#: Per-episode integer results: name, unit, description.
EPISODE_INT: tuple[tuple[str, str, str], ...] = (
    ("length", "1", "decisions in the episode"),
    ("crashed", "1", "1 if the kite crashed"),
    ("nonfinite", "1", "1 if the state became non-finite"),
    ("n_fallback", "1", "physics steps with the tension fallback"),
    ("i_alpha0", "1", "initial attack-angle index"),
    ("i_psi0", "1", "initial bank-angle index"),
)
#: Per-decision int8 records (observation before the action, and the action); -1 after the end.
DECISION_INT: tuple[tuple[str, str], ...] = (
    ("dec_i_alpha", "attack-angle index observed at decision k (before its action)"),
    ("dec_i_psi", "bank-angle index observed at decision k (before its action)"),
    ("dec_i_beta", "beta bin observed at decision k"),
    ("dec_action", "action taken at decision k, 3 (A_alpha + 1) + (A_psi + 1)"),
)
#: Trajectory samples (float32): name, unit, description. Sample 0 is t = 0, then every
#: ``every`` decisions, and the final state; NaN after the end.
TRAJ_FLOAT: tuple[tuple[str, str, str], ...] = (
    ("time", "s", "episode time"),
    ("kite_x", "m", "kite x"),
    ("kite_y", "m", "kite y"),
    ("kite_z", "m", "kite height"),
    ("vehicle_x", "m", "vehicle x"),
    ("vehicle_y", "m", "vehicle y"),
    ("alpha", "rad", "attack angle during the last decision interval"),
    ("psi", "rad", "bank angle during the last decision interval"),
    ("beta", "rad", "relative-wind angle of the last physics step"),
    ("tension", "N", "tether tension of the last physics step"),
    ("power", "W", "mean traction power over the last decision interval"),
)
N_EF = len(EPISODE_FLOAT)
N_EI = len(EPISODE_INT)
N_TR = len(TRAJ_FLOAT)
(EF_DIST, EF_PATH, EF_RET, EF_DUR, EF_CRASH_T, EF_POWER, EF_HEIGHT, EF_X0, EF_Y0, EF_X, EF_Y,
 EF_T0) = range(N_EF)  # fmt: skip
EI_LEN, EI_CRASHED, EI_NONFINITE, EI_FALLBACK, EI_ALPHA0, EI_PSI0 = range(N_EI)
(TR_T, TR_KX, TR_KY, TR_KZ, TR_VX, TR_VY, TR_ALPHA, TR_PSI, TR_BETA, TR_TENSION,
 TR_POWER) = range(N_TR)  # fmt: skip

#: Per-decision float record of the kernel: observed beta [rad] and the decision's reward [m].
DF_BETA, DF_REWARD = range(2)
N_DF = 2


@dataclass
class EpisodeRecords:
    """Raw records of :func:`run_episodes` (float64/int arrays, one row per episode).

    ``ef`` (n, :data:`N_EF`) and ``ei`` (n, :data:`N_EI`) per episode (:data:`EPISODE_FLOAT`,
    :data:`EPISODE_INT`); ``dec_i`` (n_rec, n_dec, 4) int8 (:data:`DECISION_INT`, -1 after the
    end) and ``dec_f`` (n_rec, n_dec, :data:`N_DF`) (observed beta [rad], reward [m], NaN after
    the end) per decision; ``traj`` (n_rec, n_samples, :data:`N_TR`) (:data:`TRAJ_FLOAT`, NaN
    after the end), for the first ``n_rec`` episodes.
    """

    ef: NDArray[np.float64]
    ei: NDArray[np.int64]
    dec_i: NDArray[np.int8]
    dec_f: NDArray[np.float64]
    traj: NDArray[np.float64]


class PolicyInfo(TypingProtocol):
    """What an evaluation dataset records of its policy (:class:`Policy` has it)."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    def describe(self) -> dict[str, Any]: ...


def records_dataset(
    config: Config,
    policy: PolicyInfo,
    wind: Any,
    recs: EpisodeRecords,
    *,
    seed: int,
    protocol: str,
    duration: float,
    every: int,
    offset_range: float,
    first_episode: int = 0,
    sample_interval: float | None = None,
    bundles: Bundles | None = None,
) -> xr.Dataset:
    """The evaluation dataset of :func:`evaluate` from the raw records of the episodes
    (``bundles``: those of :func:`kitetow.rl.bundles.build` for ``config`` and ``duration``,
    if already built)."""
    from kitetow.rl.trainer import config_hash

    if bundles is None:
        space = ObservationSpace.from_config(config)
        phys = pack(config, duration=duration)
    else:
        space, phys = bundles.space, bundles.phys
    ef, ei, dec_i, traj = recs.ef, recs.ei, recs.dec_i, recs.traj
    dec_beta = recs.dec_f[:, :, DF_BETA].astype(np.float32)
    dt_dec = config.control.decision_interval
    data: dict[str, Any] = {}
    for j, (name, unit, doc) in enumerate(EPISODE_FLOAT):
        data[name] = ("episode", ef[:, j], {"units": unit, "long_name": doc})
    for j, (name, unit, doc) in enumerate(EPISODE_INT):
        data[name] = ("episode", ei[:, j].astype(np.int32), {"units": unit, "long_name": doc})
    for j, (name, doc) in enumerate(DECISION_INT):
        data[name] = (
            ("episode", "decision"),
            dec_i[:, :, j],
            {"units": "1", "long_name": doc, "fill": -1},
        )
    data["dec_beta"] = (
        ("episode", "decision"),
        dec_beta,
        {"units": "rad", "long_name": "relative-wind angle observed at decision k"},
    )
    for j, (name, unit, doc) in enumerate(TRAJ_FLOAT):
        data[name] = (
            ("episode", "sample"),
            traj[:, :, j].astype(np.float32),
            {"units": unit, "long_name": doc},
        )
    n_ep = ef.shape[0]
    coords = {
        "episode": ("episode", np.arange(first_episode, first_episode + n_ep, dtype=np.int32)),
        "decision": (
            "decision",
            np.arange(dec_i.shape[1], dtype=np.int32),
            {"long_name": f"decision index; decision k starts at k x {dt_dec} s"},
        ),
        "alpha_grid": ("alpha_grid", phys.alpha, {"units": "rad"}),
        "psi_grid": ("psi_grid", phys.psi, {"units": "rad"}),
        "beta_edge": ("beta_edge", space.beta_edges, {"units": "rad"}),
    }
    attrs = {
        "title": f"kitetow evaluation: policy {policy.name}",
        "policy": policy.name,
        "policy_kind": policy.kind,
        "policy_json": json.dumps(policy.describe()),
        "seed": int(seed),
        "protocol": protocol,
        "duration_s": float(duration),
        "decision_interval_s": float(dt_dec),
        "sample_every_decisions": int(every),
        "sample_interval_s": float(every * dt_dec if sample_interval is None else sample_interval),
        "flow_time_offset_range_s": float(offset_range),
        "wind_json": json.dumps(wind.describe(), default=str),
        "config_sha256": config_hash(config),
        "kitetow_version": __version__,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def save_evaluation(ds: xr.Dataset, path: str | Path) -> Path:
    """Write an evaluation dataset to netCDF (h5netcdf, compressed), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars}
    ds.to_netcdf(tmp, engine="h5netcdf", encoding=enc)
    tmp.replace(path)
    return path


def load_evaluation(path: str | Path) -> xr.Dataset:
    """Read an evaluation file written by :func:`save_evaluation` (loaded into memory)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such evaluation file")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        out = ds.load()
    if "distance" not in out or "dec_i_psi" not in out:
        raise ValueError(f"{path}: not a kitetow evaluation file (no 'distance'/'dec_i_psi')")
    return out


def summary(ds: xr.Dataset) -> dict[str, Any]:
    """Distance statistics of an evaluation (median, mean, quartiles [m]), crashes, power."""
    d = np.asarray(ds["distance"].values, dtype=np.float64)
    crashed = np.asarray(ds["crashed"].values)
    q1, med, q3 = (float(v) for v in np.percentile(d, [25, 50, 75]))
    dur = float(ds.attrs.get("duration_s", np.nan))
    return {
        "policy": str(ds.attrs.get("policy", "")),
        "episodes": int(d.size),
        "duration_s": dur,
        "distance_mean_m": float(d.mean()),
        "distance_median_m": med,
        "distance_q1_m": q1,
        "distance_q3_m": q3,
        "distance_min_m": float(d.min()),
        "distance_max_m": float(d.max()),
        "mean_speed_m_s": float(d.mean() / dur) if dur > 0 else math.nan,
        "path_length_mean_m": float(np.mean(ds["path_length"].values)),
        "crashes": int(crashed.sum()),
        "crash_fraction": float(crashed.mean()),
        "mean_power_W": float(np.mean(ds["mean_power"].values)),
        "mean_height_m": float(np.mean(ds["mean_height"].values)),
    }
