"""Flow statistics on analytic fields with known answers, and the figures."""

from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import xarray as xr

from kitetow.wind.gridded import make_dataset, save_gridded
from kitetow.wind.stats import (
    flow_statistics,
    plot_profiles,
    plot_slice,
    plot_spectra,
    viscosity,
)

matplotlib.use("Agg")

NT, NZ, NY, NX = 6, 11, 8, 16
LX, LY, H = 160.0, 80.0, 100.0
A, B, C = 1.5, 0.8, 0.6  # amplitudes of u', v', w'
M, N = 3, 2  # streamwise and spanwise wavenumber indices


def _analytic(**attrs: object) -> xr.Dataset:
    """u = U(z) + A sin(k x + phase(t)), v = B cos(q y), w = C sin(k x + phase(t)) (laminar Couette U)."""
    t = 0.5 * np.arange(NT)
    z = np.linspace(0.0, H, NZ)
    y = np.arange(NY) * LY / NY
    x = np.arange(NX) * LX / NX
    tt, zz, yy, xx = np.meshgrid(t, z, y, x, indexing="ij")
    phase = 2 * math.pi * M * xx / LX + 0.7 * tt
    mean = 30.0 * zz / H
    u = mean + A * np.sin(phase)
    v = B * np.cos(2 * math.pi * N * yy / LY) + 0.0 * tt
    w = C * np.sin(phase)
    return make_dataset(u, v, w, time=t, z=z, y=y, x=x, kind="analytic", attrs=dict(attrs))


def test_profiles_of_an_analytic_field() -> None:
    st = flow_statistics(_analytic())
    z = st["z"].values
    np.testing.assert_allclose(st["mean_u"].values, 30.0 * z / H, atol=1e-5)
    np.testing.assert_allclose(st["mean_v"].values, 0.0, atol=1e-6)
    np.testing.assert_allclose(st["rms_u"].values, A / math.sqrt(2), rtol=1e-5)
    np.testing.assert_allclose(st["rms_v"].values, B / math.sqrt(2), rtol=1e-5)
    np.testing.assert_allclose(st["rms_w"].values, C / math.sqrt(2), rtol=1e-5)
    np.testing.assert_allclose(st["uw"].values, A * C / 2, rtol=1e-5)
    i = int(np.argmin(np.abs(z - 50.0)))
    assert st["ti"].values[i] == pytest.approx((A / math.sqrt(2)) / 15.0, rel=1e-5)
    assert math.isnan(st["ti"].values[0])  # U = 0 at the wall
    np.testing.assert_allclose(st["kite_mean_u"].values, 30.0 * st["z_kite"].values / H, atol=1e-5)


def test_spectra_hold_the_variance_at_the_right_wavenumber() -> None:
    st = flow_statistics(_analytic(), spectra_heights=(20.0, 50.0))
    kx = st["kx"].values
    dk = kx[1] - kx[0]
    ex = st["spectrum_x"].sel(component="u").values
    assert kx[np.argmax(ex[0])] == pytest.approx(2 * math.pi * M / LX)
    np.testing.assert_allclose(ex.sum(axis=-1) * dk, A**2 / 2, rtol=1e-6)  # Parseval
    ey = st["spectrum_y"].sel(component="v").values
    dky = st["ky"].values[1] - st["ky"].values[0]
    np.testing.assert_allclose(ey.sum(axis=-1) * dky, B**2 / 2, rtol=1e-6)
    np.testing.assert_allclose(
        st["spectrum_y"].sel(component="u").values, 0.0, atol=1e-12
    )  # u is uniform in y


def test_white_noise_spectrum_integrates_to_the_variance() -> None:
    rng = np.random.default_rng(0)
    shape = (4, 3, 32, 64)
    u, v, w = (rng.normal(size=shape) for _ in range(3))
    ds = make_dataset(
        u, v, w, time=np.arange(4.0), z=[0.0, 10.0, 20.0], y=np.arange(32.0), x=np.arange(64.0)
    )
    st = flow_statistics(ds, spectra_heights=(10.0,))
    dk = float(st["kx"].values[0])
    total = float(st["spectrum_x"].sel(component="u").values.sum() * dk)
    assert total == pytest.approx(
        float(st["rms_u"].values[1] ** 2), rel=0.05
    )  # minus the k = 0 part


def test_wall_quantities_of_laminar_couette_flow() -> None:
    nu = 20.0  # viscous enough for the first level (10 m) to be in the viscous sublayer
    st = flow_statistics(_analytic(nu=nu, half_height=50.0))
    u_tau = math.sqrt(nu * 30.0 / H)
    assert float(st["u_tau_wall"]) == pytest.approx(u_tau, rel=1e-6)
    assert float(st["z1_plus"]) == pytest.approx((H / (NZ - 1)) * u_tau / nu)
    assert bool(st["wall_resolved"])
    # total stress nu dU/dz - <u'w'> is constant
    assert float(st["u_tau_stress"]) == pytest.approx(
        math.sqrt(nu * 30.0 / H - A * C / 2), rel=1e-6
    )
    assert float(st["re_tau"]) == pytest.approx(u_tau * 50.0 / nu, rel=1e-6)
    no_nu = flow_statistics(_analytic())
    assert math.isnan(float(no_nu["u_tau_wall"]))
    assert math.isnan(float(no_nu["re_tau"]))


def test_viscosity_from_reynolds_number() -> None:
    nu, source = viscosity(_analytic(Re=1000.0))
    assert nu == pytest.approx(30.0 * 50.0 / 2000.0)
    assert "Re = 1000" in source
    assert viscosity(_analytic())[0] is None


def test_max_frames_subsamples() -> None:
    st = flow_statistics(_analytic(), max_frames=2)
    assert st.attrs["n_frames_used"] == 2


def test_figures_render() -> None:
    ds = _analytic()
    st = flow_statistics(ds)
    from matplotlib.figure import Figure

    # (plot_summary is drawn by the CLI test below)
    for fig in (plot_profiles(st), plot_spectra(st, component="v"), plot_slice(ds, time_index=2)):
        assert isinstance(fig, Figure)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=40)
        assert buf.getvalue()[:4] == b"\x89PNG"


def test_cli_stats_writes_the_figure(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from kitetow.cli import app

    path = save_gridded(_analytic(nu=0.5), tmp_path / "flow.nc")
    result = CliRunner().invoke(app, ["wind", "stats", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    for suffix in (".png", ".pdf", ".nc"):
        assert (tmp_path / "out" / f"flow-stats{suffix}").is_file()
    assert "kite heights" in result.output
