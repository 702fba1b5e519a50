"""Wind data for the report: mean and rms profiles of the flow the kite flew in, and a slice.

Gridded winds (Couette, synthetic, any file) use :func:`kitetow.wind.stats.flow_statistics` on
the file the source was read from; analytic winds are sampled through their compiled kernel
(many draws per height for the noisy ``lognoise`` wind, so its rms is the white-noise sigma).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow._rng import seed_states


def wind_profile_data(
    wind: Any,
    z_max: float = 60.0,
    n_z: int = 61,
    n_draws: int = 400,
    max_frames: int = 200,
) -> dict[str, Any]:
    """Profiles (and a slice for gridded winds) of a wind source, for :func:`wind_figure`.

    Parameters
    ----------
    wind
        A :class:`kitetow.wind.base.WindSource`.
    z_max, n_z
        Heights 0 .. ``z_max`` [m] at which analytic winds are sampled.
    n_draws
        Samples per height of analytic winds (noise statistics) [-].
    max_frames
        Frames used for the statistics of gridded winds [-].

    Returns
    -------
    dict
        ``z`` [m], ``mean`` [m/s], ``rms`` ((n_z, 3) [m/s] or None), ``label``, and for gridded
        winds ``slice_x``, ``slice_z`` [m], ``slice_u`` [m/s] and ``stats`` (kite-height table).
    """
    desc = wind.describe()
    label = str(desc.get("kind", type(wind).__name__))
    source = desc.get("source")
    if source and Path(str(source)).is_file():
        return _gridded(Path(str(source)), label, max_frames, z_max)
    z = np.linspace(0.0, z_max, n_z)
    z[0] = min(0.5, z_max / 100.0)  # log profiles are undefined at the ground
    rng = seed_states(12345, 1)[0]
    vals = np.empty((n_z, n_draws, 3))
    for i, zi in enumerate(z):
        for j in range(n_draws):
            vals[i, j] = wind.kernel(wind.data, rng, 0.0, 0.0, 0.0, float(zi))
    mean = vals[:, :, 0].mean(axis=1)
    rms = vals.std(axis=1)
    return {
        "z": z,
        "mean": mean,
        "rms": rms if float(rms.max()) > 1e-12 else None,
        "label": f"{label} {_short(desc)}",
    }


def _short(desc: dict[str, Any]) -> str:
    keep = {
        k: v for k, v in desc.items() if k not in ("kind", "source") and not isinstance(v, dict)
    }
    return ", ".join(f"{k}={v}" for k, v in list(keep.items())[:4])


def _gridded(path: Path, label: str, max_frames: int, z_max: float) -> dict[str, Any]:
    from kitetow.wind.gridded import open_gridded
    from kitetow.wind.stats import flow_statistics

    with open_gridded(path) as ds:
        st = flow_statistics(ds, max_frames=max_frames)
        z = np.asarray(st["z"].values, dtype=np.float64)
        yv = ds["y"].values
        iy = int(np.argmin(np.abs(yv - 0.5 * (yv[0] + yv[-1]))))
        sl: NDArray[np.float64] = np.asarray(ds["u"].isel(time=0, y=iy).values, dtype=np.float64)
        xs = np.asarray(ds["x"].values, dtype=np.float64)
        zs = np.asarray(ds["z"].values, dtype=np.float64)
        table = {
            "z_kite": st["z_kite"].values.tolist(),
            "mean_u": st["kite_mean_u"].values.tolist(),
            "rms_u": st["kite_rms_u"].values.tolist(),
            "rms_w": st["kite_rms_w"].values.tolist(),
        }
    keep = zs <= max(z_max, 1.0) + 1e-9
    return {
        "z": z,
        "mean": np.asarray(st["mean_u"].values, dtype=np.float64),
        "rms": np.stack([st[f"rms_{c}"].values for c in ("u", "v", "w")], axis=1),
        "slice_x": xs,
        "slice_z": zs[keep],
        "slice_u": sl[keep],
        "label": f"{label} ({path.name})",
        "stats": table,
    }
