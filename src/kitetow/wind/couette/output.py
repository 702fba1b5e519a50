"""The Couette output file: written through the one gridded writer, checked, summarised.

:func:`write_output` turns the recorded frames (a raw float32 file on disk) and the run's
history into a file in the gridded format (:func:`kitetow.wind.gridded.save_gridded`, with the
solver's attributes); :func:`existing_ok` recognises a finished file by its ``param_hash``;
:func:`couette_statistics` tabulates a file's flow statistics (computed by
:func:`kitetow.wind.stats.flow_statistics`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from kitetow.wind.couette.params import KIND, CouetteParams
from kitetow.wind.couette.resample import Resampler
from kitetow.wind.couette.solver import dedalus_version
from kitetow.wind.gridded import make_dataset, open_gridded, save_gridded
from kitetow.wind.stats import flow_statistics

#: long_name attributes of the Couette file's variables and coordinates.
_LONG_NAMES = {
    "u": "streamwise velocity",
    "v": "spanwise velocity",
    "w": "vertical velocity",
    "z": "height above ground",
    "y": "spanwise (periodic)",
    "x": "streamwise (periodic)",
}


def existing_ok(path: Path, digest: str) -> bool:
    """``path`` is a finished field for these parameters (checked by its ``param_hash``)."""
    if not path.exists():
        return False
    try:
        import h5netcdf

        with h5netcdf.File(path, "r") as f:
            h = f.attrs.get("param_hash")
        h = h.decode() if isinstance(h, bytes) else h
        return str(h) == digest
    except (OSError, KeyError):
        return False


def write_output(
    p: CouetteParams,
    out: Path,
    frames_path: Path,
    rs: Resampler,
    spinup_s: float,
    hist: np.ndarray,
    stats: np.ndarray,
    tau_rec: np.ndarray,
    wall_total: float,
    nprocs: int,
) -> None:
    """Write the field of ``frames_path`` (``(n_frames, 3, nz, ny, nx)`` float32 [m/s]) to ``out``.

    ``spinup_s`` is the spin-up length [s]; ``hist`` the (t, tau_w, ke) history, ``stats`` the
    native-grid sums of the record and ``tau_rec`` the record's wall-shear sum and count (code
    units); ``wall_total`` the generation's wall time [s] on ``nprocs`` ranks.
    """
    n = p.n_frames
    nzo, nyo, nxo = p.output_shape
    data = np.memmap(frames_path, dtype=np.float32, mode="r", shape=(n, 3, nzo, nyo, nxo))
    if tau_rec[1] > 0:
        tau_w = float(tau_rec[0] / tau_rec[1])
    else:  # record shorter than one monitor interval: the last spin-up value
        tau_w = float(hist[-1, 1]) if hist.shape[0] else math.nan
    re_tau = math.sqrt(max(p.Re * tau_w, 0.0))
    cnt = max(float(stats[5][0]), 1.0)
    um = stats[0] / cnt
    vu = p.velocity_unit
    statistics = {
        "z_m": (p.delta * (rs.z_native + 1.0)).tolist(),
        "U_mps": ((um + 1.0) * vu).tolist(),
        "urms_mps": (np.sqrt(np.maximum(stats[1] / cnt - um**2, 0.0)) * vu).tolist(),
        "vrms_mps": (np.sqrt(np.maximum(stats[2] / cnt, 0.0)) * vu).tolist(),
        "wrms_mps": (np.sqrt(np.maximum(stats[3] / cnt, 0.0)) * vu).tolist(),
        "uw_m2ps2": ((stats[4] / cnt) * vu**2).tolist(),
        "frames": int(cnt),
    }
    attrs: dict[str, Any] = {
        "solver": f"dedalus {dedalus_version()}",
        "Re": float(p.Re),
        "resolution": f"{p.nx}x{p.ny}x{p.nz}",
        "frame": "lab (ground at rest, top wall at U_W along +x)",
        "time_unit_s": float(p.time_unit),
        "spinup_s": float(spinup_s),
        "re_tau": float(re_tau),
        "u_tau": float(math.sqrt(max(tau_w * vu / p.delta * p.nu, 0.0))),
        "generation_wall_s": float(wall_total),
        "nprocs": int(nprocs),
        "statistics": json.dumps(statistics),
        "history": json.dumps(
            {
                "t_s": (hist[:, 0] * p.time_unit).round(3).tolist(),
                "tau_w": hist[:, 1].round(5).tolist(),
                "ke": hist[:, 2].round(6).tolist(),
            }
        ),
    }
    ds = make_dataset(
        data[:, 0], data[:, 1], data[:, 2],
        time=np.arange(n) * p.frame_interval, z=rs.z_out, y=rs.y_out, x=rs.x_out,
        x_period=float(p.Lx), y_period=float(p.Ly), kind=KIND, params=p.to_dict(), attrs=attrs,
        long_names=_LONG_NAMES,
    )  # fmt: skip
    save_gridded(ds, out)
    ds.close()
    del data


def couette_statistics(
    path: Path, heights: tuple[float, ...] = (10.0, 25.0, 50.0)
) -> dict[str, Any]:
    """Flow statistics of a generated file, for docs and checks.

    Returns the mean streamwise velocity, rms of u, v, w, Reynolds shear stress -<u'w'> and
    streamwise turbulence intensity at ``heights`` [m] (nearest output height; averages over x,
    y and time, from :func:`kitetow.wind.stats.flow_statistics`), plus ``Re_tau`` and the
    native-grid profiles stored by the generator.
    """
    with open_gridded(path) as ds:
        fs = flow_statistics(ds)
        attrs = dict(ds.attrs)
        n_frames = int(ds.sizes["time"])
    z = fs["z"].values
    prof = {
        "z_m": z.tolist(),
        "U": fs["mean_u"].values.tolist(),
        "urms": fs["rms_u"].values.tolist(),
        "vrms": fs["rms_v"].values.tolist(),
        "wrms": fs["rms_w"].values.tolist(),
        "uw": fs["uw"].values.tolist(),
    }
    at: dict[str, dict[str, float]] = {}
    for h in heights:
        i = int(np.argmin(np.abs(z - h)))
        at[f"{z[i]:g}"] = {
            "U": float(prof["U"][i]),
            "urms": float(prof["urms"][i]),
            "vrms": float(prof["vrms"][i]),
            "wrms": float(prof["wrms"][i]),
            "minus_uw": float(-prof["uw"][i]),
            "intensity_u": float(prof["urms"][i] / prof["U"][i]) if prof["U"][i] else math.nan,
        }
    return {
        "Re": attrs.get("Re"),
        "Re_tau": attrs.get("re_tau"),
        "frames": n_frames,
        "at": at,
        "profile": prof,
        "native": json.loads(attrs["statistics"]) if "statistics" in attrs else None,
    }
