"""High-level simulation: one flight with fixed controls, returned as an ``xarray.Dataset``.

This is the convenience layer for scripts, plots and the ``kitetow simulate`` command; it calls
the same compiled kernels as the trainer and the Gymnasium environment.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from kitetow import __version__
from kitetow._rng import seed_states
from kitetow.config import Config
from kitetow.constants import DEG
from kitetow.physics import integrate_interval, reset_state
from kitetow.physics import layout as L
from kitetow.rl.bundles import build
from kitetow.wind import WindSource, make_wind

_RECORDED = {
    "kite_x": L.S_KX, "kite_y": L.S_KY, "kite_z": L.S_KZ,
    "kite_vx": L.S_KVX, "kite_vy": L.S_KVY, "kite_vz": L.S_KVZ,
    "vehicle_x": L.S_VX, "vehicle_y": L.S_VY, "vehicle_vx": L.S_VVX, "vehicle_vy": L.S_VVY,
    "tension": L.S_TENSION,
}  # fmt: skip
_UNITS = {
    "kite_x": "m", "kite_y": "m", "kite_z": "m", "kite_vx": "m s-1", "kite_vy": "m s-1",
    "kite_vz": "m s-1", "vehicle_x": "m", "vehicle_y": "m", "vehicle_vx": "m s-1",
    "vehicle_vy": "m s-1", "tension": "N", "beta": "rad", "power": "W",
}  # fmt: skip


def simulate(
    config: Config,
    *,
    duration: float = 60.0,
    alpha_deg: float = 20.0,
    psi_deg: float = 0.0,
    wind: WindSource | None = None,
    x0: float = 0.0,
    y0: float = 0.0,
    seed: int | None = None,
) -> xr.Dataset:
    """Fly the kite with fixed attack and bank angles and record it every decision interval.

    Parameters
    ----------
    config:
        The parameter tree; ``config.initial`` sets the tether angles at t = 0.
    duration:
        Flight time [s]; the flight stops earlier on a crash.
    alpha_deg, psi_deg:
        Attack angle (interpolated in the aerodynamic table) and bank angle [deg].
    wind:
        Wind source; default ``make_wind(config.wind)``.
    x0, y0:
        Vehicle start [m].
    seed:
        Seed of the wind's random stream (default ``config.seed``).

    Returns
    -------
    xarray.Dataset
        Variables over ``time`` [s] (kite and vehicle positions/velocities, tension, beta,
        traction power), attributes ``status`` ("crashed", "time_limit", ...) and the config.
    """
    bundles = build(config, wind or make_wind(config.wind), duration=duration)
    pa, wind = bundles.phys, bundles.wind
    alpha = alpha_deg * DEG
    if not pa.alpha[0] - 1e-12 <= alpha <= pa.alpha[-1] + 1e-12:
        raise ValueError(
            f"alpha_deg = {alpha_deg} is outside the aerodynamic table "
            f"[{pa.alpha[0] / DEG:g}, {pa.alpha[-1] / DEG:g}] deg"
        )
    cl = float(np.interp(alpha, pa.alpha, pa.cl))
    cd = float(np.interp(alpha, pa.alpha, pa.cd))
    psi = psi_deg * DEG
    step = bundles.step
    rng = seed_states(config.seed if seed is None else seed, 1)[0]
    s = np.zeros(L.N_STATE)
    reset_state(s, pa.p, x0, y0, config.initial.theta0_rad, config.initial.phi0_rad, 0, 0, 0.0)
    out = np.zeros(L.N_OUT)
    n_sub = int(pa.p[L.P_N_SUB])
    rows = [s.copy()]
    extra = [(math.nan, math.nan)]
    status = L.RUNNING
    while status == L.RUNNING:
        status = integrate_interval(
            s, pa.p, cl, cd, psi, n_sub, step, wind.kernel, wind.data, rng, out
        )
        rows.append(s.copy())
        extra.append((out[L.O_BETA], out[L.O_MEAN_POWER]))
    return _to_dataset(np.array(rows), np.array(extra), status, config, wind, alpha_deg, psi_deg)


def _to_dataset(
    rows: np.ndarray,
    extra: np.ndarray,
    status: int,
    config: Config,
    wind: WindSource,
    alpha_deg: float,
    psi_deg: float,
) -> xr.Dataset:
    data: dict[str, Any] = {
        name: ("time", rows[:, idx], {"units": _UNITS[name]}) for name, idx in _RECORDED.items()
    }
    data["beta"] = ("time", extra[:, 0], {"units": "rad", "long_name": "relative-wind angle"})
    data["power"] = ("time", extra[:, 1], {"units": "W", "long_name": "mean traction power"})
    return xr.Dataset(
        data,
        coords={"time": ("time", rows[:, L.S_T], {"units": "s"})},
        attrs={
            "status": L.STATUS_NAMES[status],
            "alpha_deg": alpha_deg,
            "psi_deg": psi_deg,
            "wind": str(wind.describe()),
            "kitetow_version": __version__,
            "n_tension_fallback": int(rows[-1, L.S_N_FALLBACK]),
        },
    )
