"""Every figure function renders headless (Agg) from data and returns a Figure."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure

from kitetow.analysis import figures as F
from kitetow.analysis.policy import Records, greedy_moves, lagged_visits, occupancy
from kitetow.analysis.wind import wind_profile_data
from kitetow.constants import DEG
from kitetow.rl.distill import linear_distilled
from kitetow.wind import ConstantWind, LogNoiseWind

from .conftest import tiny_config

DATA = Path(__file__).resolve().parents[1] / "data" / "couette_tiny.nc"


def _render(fig: Figure) -> int:
    assert isinstance(fig, Figure)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    return buf.tell()


def test_backend_is_headless() -> None:
    assert matplotlib.get_backend().lower() == "agg"


def test_moving_average() -> None:
    np.testing.assert_allclose(F.moving_average([1, 2, 3, 4], 2), [1, 1.5, 2.5, 3.5])
    assert F.moving_average([], 3).size == 0


def test_learning_curve() -> None:
    d = np.random.default_rng(0).normal(3000, 300, 2000)
    assert _render(F.learning_curve_figure(d, 500, episode_duration=350, paper_plateau=4650)) > 0


def test_learning_curve_marks_the_crashes() -> None:
    """With ``crashed`` the crash episodes are their own dots; the moving average covers all."""
    d = np.array([10.0, 20.0, 5.0, 30.0, 40.0])
    crashed = np.array([0, 0, 1, 0, 1])
    ax = F.learning_curve_figure(d, 2, crashed=crashed).axes[0]
    ok, bad, mean = (line.get_ydata() for line in ax.get_lines()[:3])
    np.testing.assert_array_equal(ok, [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(bad, [5.0, 40.0])
    np.testing.assert_allclose(mean, F.moving_average(d, 2))
    assert [t.get_text() for t in ax.get_legend().get_texts()][:2] == ["episode", "episode (crash)"]


def test_flight_and_timeseries(tiny_eval: xr.Dataset) -> None:
    assert _render(F.flight_figure(tiny_eval.isel(episode=0), window=(2.0, 8.0))) > 0
    assert _render(F.flight_figure(tiny_eval.isel(episode=1))) > 0
    fig = F.timeseries_figure(tiny_eval, 0, transient=(0.0, 5.0), periodic=(5.0, 12.0))
    assert _render(fig) > 0


def test_flight_and_timeseries_from_the_fine_flight(tiny_flight: xr.Dataset) -> None:
    ep = tiny_flight.isel(episode=0)
    fig = F.flight_figure(ep, window=(2.0, 8.0))
    assert _render(fig) > 0
    kite = fig.axes[0].get_lines()[0]
    assert kite.get_marker() in (None, "None", "")  # no sample markers on a fine path
    fig = F.timeseries_figure(tiny_flight, 0, transient=(0.0, 5.0), periodic=(5.0, 12.0))
    assert _render(fig) > 0
    assert "0.025 s" in fig.get_suptitle()
    beta_ax = fig.axes[4]  # row 3 (beta), column 1
    n_fine = beta_ax.get_lines()[0].get_xdata().size
    n_dec = beta_ax.get_lines()[1].get_xdata().size
    assert n_fine > 8 * n_dec  # beta inside the decisions, and the observed values as dots


def test_visit_map_rule_boxplot_occupancy(tiny_eval: xr.Dataset, tiny_q: np.ndarray) -> None:
    rec = Records.from_dataset(tiny_eval)
    counts = lagged_visits(rec, t_min=0.0)
    bc, pg = rec.beta_centres / DEG, rec.psi_grid / DEG
    table = linear_distilled(tiny_config())
    assert _render(F.visit_map_figure(counts, bc, pg, -0.5, target_deg=table.psi_target_deg)) > 0
    assert _render(F.visit_map_figure(np.zeros((9, 11)), bc, pg, float("nan"))) > 0
    mv = greedy_moves(tiny_q, 8, 11, 9, 7)["A_psi"]
    fig = F.distilled_rule_figure(table.psi_target_deg, bc, pg, learned_moves=mv, counts=counts)
    assert _render(fig) > 0
    dist = {"learned": [7000, 7100, 6900], "distilled": [6800, 6850, 6700], "random": [100, 50]}
    assert _render(F.distance_boxplot_figure(dist, duration=600, paper_range=(6800, 7200))) > 0
    occ = occupancy(rec)
    assert _render(F.occupancy_figure(occ, paper={"alpha": {18.0: 0.43, 20.0: 0.55}})) > 0
    with pytest.raises(ValueError, match="counts shape"):
        F.visit_map_figure(np.zeros((3, 3)), bc, pg)


def test_wind_figures_for_analytic_and_gridded_winds() -> None:
    const = wind_profile_data(ConstantWind((12.0, 0.0, 0.0)), n_z=5, n_draws=2)
    assert const["rms"] is None
    np.testing.assert_allclose(const["mean"], 12.0)
    assert _render(F.wind_figure(const["z"], const["mean"], const["rms"], label="c")) > 0
    noisy = wind_profile_data(LogNoiseWind(2.4, 0.1, (1.5, 0.1, 0.1)), n_z=4, n_draws=2000)
    np.testing.assert_allclose(noisy["rms"][1:], [[1.5, 0.1, 0.1]] * 3, rtol=0.1)
    from kitetow.wind.gridded import load_gridded

    g = wind_profile_data(load_gridded(DATA))
    assert g["slice_u"].shape == (g["slice_z"].size, g["slice_x"].size)
    fig = F.wind_figure(
        g["z"], g["mean"], g["rms"], slice_x=g["slice_x"], slice_z=g["slice_z"],
        slice_u=g["slice_u"], label=g["label"],
    )  # fmt: skip
    assert _render(fig) > 0


def test_save_figure_writes_png_and_pdf(tmp_path: Path) -> None:
    paths = F.save_figure(F.learning_curve_figure([1.0, 2.0], 2), str(tmp_path / "lc"), dpi=40)
    assert [Path(p).suffix for p in paths] == [".png", ".pdf"]
    assert all(Path(p).stat().st_size > 1000 for p in paths)
