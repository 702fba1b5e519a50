"""Figures of single flights. Each function takes data and returns a matplotlib Figure."""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from kitetow.analysis import figures as _figures


def trajectory_figure(traj: xr.Dataset, title: str | None = None) -> Figure:
    """3-D path of kite and vehicle, a top view, and height/speed/tension over time."""
    fig = Figure(figsize=(12, 7), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(1.3, 1))
    ax3 = fig.add_subplot(grid[:2, 0], projection="3d")
    kx, ky, kz = traj.kite_x.values, traj.kite_y.values, traj.kite_z.values
    vx, vy = traj.vehicle_x.values, traj.vehicle_y.values
    ax3.plot(kx, ky, kz, lw=0.8, color="C0", label="kite")
    ax3.plot(vx, vy, np.zeros_like(vx), lw=1.5, color="C3", label="vehicle")
    for i in np.linspace(0, len(kx) - 1, 8).astype(int):
        ax3.plot([vx[i], kx[i]], [vy[i], ky[i]], [0, kz[i]], color="0.6", lw=0.5)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax3.legend(loc="upper left")
    top = fig.add_subplot(grid[2, 0])
    top.plot(kx, ky, lw=0.6, color="C0", label="kite")
    top.plot(vx, vy, lw=1.5, color="C3", label="vehicle")
    top.set(xlabel="x [m]", ylabel="y [m]", title="top view")
    top.set_aspect("equal", adjustable="datalim")
    t = traj.time.values
    ax = fig.add_subplot(grid[0, 1])
    ax.plot(t, kz, color="C0")
    ax.set(ylabel="kite height [m]")
    ax = fig.add_subplot(grid[1, 1])
    ax.plot(t, np.hypot(traj.vehicle_vx.values, traj.vehicle_vy.values), color="C3")
    ax.set(ylabel="vehicle speed [m/s]")
    ax = fig.add_subplot(grid[2, 1])
    ax.plot(t, traj.tension.values, color="C2")
    ax.set(ylabel="tension [N]", xlabel="time [s]")
    fig.suptitle(title or f"flight: {traj.attrs.get('status', '')}, {traj.attrs.get('wind', '')}")
    return fig


def save_figure(fig: Figure, stem: str) -> list[str]:
    """Write ``stem.png`` (150 dpi) and ``stem.pdf``; returns the paths."""
    return _figures.save_figure(fig, stem, dpi=150)
