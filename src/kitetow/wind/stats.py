"""Statistics and figures of a gridded flow (any file in the :mod:`kitetow.wind.gridded` format).

:func:`flow_statistics` reduces a dataset ``(time, z, y, x)`` to profiles (mean, rms,
Reynolds shear stress, turbulence intensity), the same at kite heights, one-sided wavenumber
spectra along x and y at a few heights, and wall quantities (friction velocity, Re_tau) where
the viscosity is known. It reads the data in pieces of frames, so memory stays bounded for
long records. Averages are over time, x and y (the flow is homogeneous in x and y).

The figure functions take data and return a :class:`matplotlib.figure.Figure` (no pyplot, no
global state, nothing is shown): :func:`plot_profiles`, :func:`plot_spectra`,
:func:`plot_slice` (a vertical x-z slice of u, like Fig. 1b of the paper) and
:func:`plot_summary` (all three).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

#: Default heights of the kite table [m] (the kite flies between the crash height and 50 m).
KITE_HEIGHTS: tuple[float, ...] = (2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0)
#: Default heights of the spectra [m].
SPECTRA_HEIGHTS: tuple[float, ...] = (5.0, 20.0, 50.0)
_CHUNK_BYTES = 64 * 2**20
_COMPONENTS = ("u", "v", "w")


def _params(ds: xr.Dataset) -> dict[str, Any]:
    try:
        out = json.loads(str(ds.attrs.get("params", "{}")))
    except json.JSONDecodeError:
        return {}
    if isinstance(out, dict) and isinstance(out.get("params"), dict):
        out = {**out, **out["params"]}
    return out if isinstance(out, dict) else {}


def _lookup(ds: xr.Dataset, keys: Sequence[str]) -> float | None:
    params = _params(ds)
    for k in keys:
        for src in (ds.attrs, params):
            if k in src:
                try:
                    val = float(src[k])
                except (TypeError, ValueError):
                    continue
                if math.isfinite(val) and val > 0:
                    return val
    return None


def _half_height(ds: xr.Dataset) -> float:
    """Half-height delta [m]: attribute or parameter ``half_height``/``delta``, or H / 2, or 50 m."""
    delta = _lookup(ds, ("half_height", "delta"))
    if delta is None:
        h = _lookup(ds, ("H", "channel_height"))
        delta = 0.5 * h if h is not None else 50.0
    return delta


def viscosity(ds: xr.Dataset) -> tuple[float | None, str]:
    """Kinematic viscosity [m^2/s] from the attributes, and where it came from.

    Looks for ``nu`` (or ``viscosity``); else ``Re`` = U_W delta / (2 nu) with the wall speed
    U_W and the half-height delta from the attributes or ``params`` (default 30 m/s and 50 m,
    the paper's channel; the half-height is also read as H / 2). Returns ``(None, reason)``
    when there is nothing to go on.
    """
    nu = _lookup(ds, ("nu", "viscosity", "kinematic_viscosity"))
    if nu is not None:
        return nu, "attribute nu"
    re = _lookup(ds, ("Re", "re", "reynolds"))
    if re is None:
        return None, "no nu or Re attribute"
    uw = _lookup(ds, ("wall_speed", "U_W", "u_wall")) or 30.0
    delta = _half_height(ds)
    return uw * delta / (2.0 * re), f"Re = {re:g} with U_W = {uw:g} m/s, delta = {delta:g} m"


def _nearest(z: NDArray[np.float64], heights: Sequence[float]) -> NDArray[np.int64]:
    idx = [int(np.argmin(np.abs(z - h))) for h in heights]
    return np.asarray(sorted(set(idx)), dtype=np.int64)


def _one_sided(
    power: NDArray[np.float64], n: int, length: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Wavenumbers k > 0 [rad/m] and densities E(k) [m^3/s^2] with sum E dk = variance."""
    dk = 2.0 * math.pi / length
    m = np.arange(1, n // 2 + 1)
    weight = np.full(m.size, 2.0)
    if n % 2 == 0:
        weight[-1] = 1.0
    k = (m * dk).astype(np.float64)
    density = np.asarray(power[..., 1 : n // 2 + 1] * weight / (n * n * dk), dtype=np.float64)
    return k, density


def flow_statistics(
    ds: xr.Dataset,
    *,
    kite_heights: Sequence[float] = KITE_HEIGHTS,
    spectra_heights: Sequence[float] = SPECTRA_HEIGHTS,
    nu: float | None = None,
    max_frames: int | None = None,
) -> xr.Dataset:
    """Profiles, kite-height table, spectra and wall quantities of a gridded flow.

    Parameters
    ----------
    ds
        Dataset in the gridded format (u, v, w [m/s] on time, z, y, x; ``x_period`` and
        ``y_period`` attributes [m]).
    kite_heights
        Heights of the kite table [m] (linear interpolation of the profiles).
    spectra_heights
        Heights of the spectra [m] (the nearest levels are used).
    nu
        Kinematic viscosity [m^2/s]; default from the attributes (:func:`viscosity`).
    max_frames
        Use at most this many frames, evenly spaced (for quick looks at long records).

    Returns
    -------
    xarray.Dataset
        ``mean_u, mean_v, mean_w, rms_u, rms_v, rms_w`` [m/s], ``uw`` (the Reynolds shear stress
        <u'w'> [m^2/s^2]), ``ti`` (rms_u / mean_u [-]) on ``z``; ``kite_*`` the same on
        ``z_kite``; ``spectrum_x`` (component, z_spectra, kx) and ``spectrum_y`` (component,
        z_spectra, ky), one-sided densities [m^3/s^2] over wavenumbers [rad/m] whose integral
        is the variance; scalars ``u_tau_wall`` (from the wall gradient, NaN unless nu is known),
        ``z1_plus`` (first level above the wall in wall units), ``wall_resolved``
        (z1_plus <= 2), ``u_tau_stress`` (from the total stress nu dU/dz - <u'w'>, constant
        in Couette flow, median over the middle 60 % of the levels), ``re_tau`` =
        u_tau delta / nu, ``nu`` [m^2/s].
    """
    import xarray as xr

    nt = ds.sizes["time"]
    frames = np.arange(nt)
    if max_frames is not None and nt > max_frames:
        frames = np.unique(np.linspace(0, nt - 1, max_frames).round().astype(np.int64))
    z = np.asarray(ds["z"].values, dtype=np.float64)
    nz, ny, nx = z.size, ds.sizes["y"], ds.sizes["x"]
    lx = float(
        ds.attrs.get("x_period", nx * float(np.diff(ds["x"].values[:2])[0]) if nx > 1 else 1.0)
    )
    ly = float(
        ds.attrs.get("y_period", ny * float(np.diff(ds["y"].values[:2])[0]) if ny > 1 else 1.0)
    )
    isp = _nearest(z, spectra_heights)
    s1 = np.zeros((3, nz))
    s2 = np.zeros((3, nz))
    suw = np.zeros(nz)
    px = np.zeros((3, isp.size, nx // 2 + 1))
    py = np.zeros((3, isp.size, ny // 2 + 1))
    step = max(1, _CHUNK_BYTES // max(1, nz * ny * nx * 8))
    for a in range(0, frames.size, step):
        sel = frames[a : a + step]
        block = [np.asarray(ds[c].isel(time=sel).values, dtype=np.float64) for c in _COMPONENTS]
        for c in range(3):
            s1[c] += block[c].sum(axis=(0, 2, 3))
            s2[c] += np.einsum("tzyx,tzyx->z", block[c], block[c])
            sub = block[c][:, isp]
            sub = sub - sub.mean(axis=(0, 2, 3), keepdims=True)
            px[c] += (np.abs(np.fft.rfft(sub, axis=3)) ** 2).sum(axis=(0, 2))
            py[c] += (np.abs(np.fft.rfft(sub, axis=2)) ** 2).sum(axis=(0, 3))
        suw += np.einsum("tzyx,tzyx->z", block[0], block[2])
    n = frames.size * ny * nx
    mean = s1 / n
    var = np.maximum(s2 / n - mean**2, 0.0)
    rms = np.sqrt(var)
    uw = suw / n - mean[0] * mean[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        ti = np.where(np.abs(mean[0]) > 1e-6, rms[0] / np.abs(mean[0]), np.nan)
    kx, ex = _one_sided(px / (frames.size * ny), nx, lx)
    ky, ey = _one_sided(py / (frames.size * nx), ny, ly)

    nu_val, nu_source = (nu, "argument") if nu is not None else viscosity(ds)
    dudz = np.gradient(mean[0], z) if nz > 1 else np.zeros(nz)
    interior = slice(int(0.2 * nz), max(int(0.8 * nz), int(0.2 * nz) + 1))
    total = (nu_val or 0.0) * dudz - uw
    u_tau_stress = float(np.sqrt(max(float(np.median(total[interior])), 0.0)))
    u_tau_wall = z1_plus = math.nan
    wall_resolved = False
    above = np.nonzero(z > 1e-9)[0]
    if nu_val is not None and above.size:
        i1 = int(above[0])
        z1 = float(z[i1])
        u0 = float(mean[0, i1 - 1]) if i1 > 0 else 0.0  # no slip at z = 0 if the wall is not stored
        z0 = float(z[i1 - 1]) if i1 > 0 else 0.0
        grad = (float(mean[0, i1]) - u0) / (z1 - z0)
        u_tau_wall = math.sqrt(max(nu_val * abs(grad), 0.0))
        z1_plus = z1 * u_tau_wall / nu_val
        wall_resolved = z1_plus <= 2.0
    delta = _half_height(ds)
    re_tau = math.nan
    if nu_val is not None:
        ut = u_tau_wall if wall_resolved else u_tau_stress
        re_tau = ut * delta / nu_val
    zk = np.asarray(kite_heights, dtype=np.float64)

    def at_kite(profile: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.interp(zk, z, profile)

    out = xr.Dataset(
        {
            "mean_u": ("z", mean[0], {"units": "m s-1", "long_name": "mean streamwise wind"}),
            "mean_v": ("z", mean[1], {"units": "m s-1", "long_name": "mean spanwise wind"}),
            "mean_w": ("z", mean[2], {"units": "m s-1", "long_name": "mean vertical wind"}),
            "rms_u": ("z", rms[0], {"units": "m s-1", "long_name": "rms of u'"}),
            "rms_v": ("z", rms[1], {"units": "m s-1", "long_name": "rms of v'"}),
            "rms_w": ("z", rms[2], {"units": "m s-1", "long_name": "rms of w'"}),
            "uw": ("z", uw, {"units": "m2 s-2", "long_name": "Reynolds shear stress <u'w'>"}),
            "ti": ("z", ti, {"units": "1", "long_name": "turbulence intensity rms(u')/U"}),
            "kite_mean_u": ("z_kite", at_kite(mean[0]), {"units": "m s-1"}),
            "kite_rms_u": ("z_kite", at_kite(rms[0]), {"units": "m s-1"}),
            "kite_rms_v": ("z_kite", at_kite(rms[1]), {"units": "m s-1"}),
            "kite_rms_w": ("z_kite", at_kite(rms[2]), {"units": "m s-1"}),
            "kite_uw": ("z_kite", at_kite(uw), {"units": "m2 s-2"}),
            "kite_ti": ("z_kite", at_kite(np.nan_to_num(ti)), {"units": "1"}),
            "spectrum_x": (
                ("component", "z_spectra", "kx"),
                ex,
                {"units": "m3 s-2", "long_name": "one-sided spectrum along x"},
            ),
            "spectrum_y": (
                ("component", "z_spectra", "ky"),
                ey,
                {"units": "m3 s-2", "long_name": "one-sided spectrum along y"},
            ),
            "u_tau_wall": (
                (),
                u_tau_wall,
                {"units": "m s-1", "long_name": "friction velocity from the wall gradient"},
            ),
            "u_tau_stress": (
                (),
                u_tau_stress,
                {"units": "m s-1", "long_name": "friction velocity from the total shear stress"},
            ),
            "z1_plus": (
                (),
                z1_plus,
                {"units": "1", "long_name": "first level above the wall in wall units"},
            ),
            "wall_resolved": ((), wall_resolved),
            "re_tau": (
                (),
                re_tau,
                {"units": "1", "long_name": "friction Reynolds number u_tau delta / nu"},
            ),
            "nu": ((), math.nan if nu_val is None else nu_val, {"units": "m2 s-1"}),
        },
        coords={
            "z": ("z", z, {"units": "m"}),
            "z_kite": ("z_kite", zk, {"units": "m"}),
            "z_spectra": ("z_spectra", z[isp], {"units": "m"}),
            "kx": ("kx", kx, {"units": "rad m-1"}),
            "ky": ("ky", ky, {"units": "rad m-1"}),
            "component": ("component", list(_COMPONENTS)),
        },
        attrs={
            "n_frames_used": int(frames.size),
            "nu_source": nu_source,
            "half_height": delta,
            "source_kind": str(ds.attrs.get("kind", "")),
            "source_param_hash": str(ds.attrs.get("param_hash", "")),
        },
    )
    return out


# ============================================================================ figures
def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Figure, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _draw_profiles(axes: Sequence[Any], stats: xr.Dataset, z_kite_max: float | None) -> None:
    z = stats["z"].values
    ax0, ax1, ax2 = axes
    ax0.plot(stats["mean_u"].values, z, color="k")
    ax0.set_xlabel("mean u [m/s]")
    ax0.set_ylabel("height z [m]")
    for name, color in (("rms_u", "C0"), ("rms_v", "C1"), ("rms_w", "C2")):
        ax1.plot(stats[name].values, z, color=color, label=name.replace("rms_", "") + "'")
    ax1.set_xlabel("rms [m/s]")
    ax1.legend(frameon=False)
    ax2.plot(stats["uw"].values, z, color="C3")
    ax2.set_xlabel("<u'w'> [m²/s²]")
    for ax in axes:
        if z_kite_max is not None:
            ax.axhline(z_kite_max, color="0.6", lw=0.8, ls="--")
        ax.grid(alpha=0.3)


def plot_profiles(stats: xr.Dataset, *, z_kite_max: float | None = 50.0) -> Figure:
    """Mean u, rms of u', v', w' and <u'w'> against height (dashed: the kite's reach)."""
    fig, axes = _figure(1, 3, (10.0, 4.0))
    _draw_profiles(list(axes[0]), stats, z_kite_max)
    return fig


def _draw_spectra(ax_x: Any, ax_y: Any, stats: xr.Dataset, component: str) -> None:
    for ax, var, kname, label in (
        (ax_x, "spectrum_x", "kx", "k_x"),
        (ax_y, "spectrum_y", "ky", "k_y"),
    ):
        k = stats[kname].values
        for i, zs in enumerate(stats["z_spectra"].values):
            e = stats[var].sel(component=component).values[i]
            # round-off-level bins (a band-limited field has no Nyquist mode) are not drawn
            floor = 1e-9 * float(np.max(e)) if np.any(e > 0) else 0.0
            ax.loglog(k, np.where(e > floor, e, np.nan), label=f"z = {zs:.1f} m")
        e_all = stats[var].sel(component=component).values
        if np.any(e_all > 0) and k.size > 2:
            k_ref = k[k.size // 4]
            e_ref = float(np.nanmax(e_all[:, k.size // 4]))
            ax.loglog(k, e_ref * (k / k_ref) ** (-5.0 / 3.0), color="0.5", ls=":", label="k^-5/3")
        ax.set_xlabel(f"{label} [rad/m]")
        ax.set_ylabel(f"E_{component}{component}({label}) [m³/s²]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(frameon=False, fontsize="small")


def plot_spectra(stats: xr.Dataset, *, component: str = "u") -> Figure:
    """Streamwise and spanwise one-sided spectra of one component at the spectra heights."""
    fig, axes = _figure(1, 2, (9.0, 4.0))
    _draw_spectra(axes[0, 0], axes[0, 1], stats, component)
    return fig


def _draw_slice(
    fig: Figure, ax: Any, ds: xr.Dataset, time_index: int, y: float | None, component: str
) -> None:
    yv = ds["y"].values
    iy = int(np.argmin(np.abs(yv - (0.5 * (yv[0] + yv[-1]) if y is None else y))))
    sl = np.asarray(ds[component].isel(time=time_index, y=iy).values, dtype=np.float64)  # (z, x)
    x = ds["x"].values
    z = ds["z"].values
    mesh = ax.pcolormesh(x, z, sl, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=f"{component} [m/s]")
    t = float(ds["time"].values[time_index])
    ax.set_title(f"{component} at y = {yv[iy]:.1f} m, t = {t:.1f} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("height z [m]")


def plot_slice(
    ds: xr.Dataset, *, time_index: int = 0, y: float | None = None, component: str = "u"
) -> Figure:
    """A vertical x-z slice of one component at one frame (like the paper's Fig. 1b).

    ``y`` [m] picks the nearest spanwise position (default: mid-span).
    """
    fig, axes = _figure(1, 1, (9.0, 3.5))
    _draw_slice(fig, axes[0, 0], ds, time_index, y, component)
    return fig


def plot_summary(ds: xr.Dataset, stats: xr.Dataset, *, title: str | None = None) -> Figure:
    """Profiles, spectra of u and an x-z slice of u in one figure (what ``wind stats`` saves)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 9.0), layout="constrained")
    subs = np.asarray(fig.subfigures(3, 1, height_ratios=[1.0, 1.0, 0.9]), dtype=object).ravel()
    top, mid, bottom = subs[0], subs[1], subs[2]
    _draw_profiles(list(top.subplots(1, 3)), stats, 50.0)
    ax_x, ax_y = mid.subplots(1, 2)
    _draw_spectra(ax_x, ax_y, stats, "u")
    _draw_slice(bottom, bottom.subplots(1, 1), ds, 0, None, "u")
    if title:
        fig.suptitle(title)
    return fig
