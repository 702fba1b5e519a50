"""The grouped learning curves of a sweep: one median line and one min-max band per group."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection

from kitetow.analysis.figures import grouped_learning_curves_figure
from kitetow.analysis.sweep import learning_speed


def test_band_spans_the_runs_of_each_group() -> None:
    x = np.arange(1, 101, dtype=np.float64) * 40.0  # 40 decisions per episode
    low, high = np.full(100, 10.0), np.full(100, 30.0)
    groups = {
        "wind = linear": [(x, low), (x, high), (x, np.full(100, 15.0))],
        "wind = log": [(x[:50], np.full(50, 5.0))],  # one run: no band
    }
    fig = grouped_learning_curves_figure(groups, window=5)
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert set(lines) == {"wind = linear (n=3)", "wind = log (n=1)"}
    np.testing.assert_allclose(lines["wind = linear (n=3)"].get_ydata(), 15.0)  # the median
    assert lines["wind = log (n=1)"].get_xdata()[-1] == x[49]  # up to the shortest run
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1
    ys = bands[0].get_paths()[0].vertices[:, 1]
    assert (ys.min(), ys.max()) == (10.0, 30.0)


def test_learning_speed_of_a_ramp() -> None:
    # distance rises linearly over 100 episodes to 1000 m, then stays: plateau 1000 m (the
    # last 10 % of 200 episodes); the 10-episode moving average first reaches 950 m at the
    # episode whose last ten episodes average 950 m: episodes 96..105 (1-based: 105)
    d = np.concatenate([np.linspace(10.0, 1000.0, 100), np.full(100, 1000.0)])
    dec = np.arange(1, 201) * 1000
    got = learning_speed(d, dec, window=10)
    assert got["plateau_m"] == 1000.0
    ma = np.convolve(d, np.ones(10) / 10, mode="valid")
    first = int(np.nonzero(ma >= 950.0)[0][0]) + 10  # 1-based episode
    assert got["episodes_to_95"] == first
    assert got["decisions_to_95"] == first * 1000
    assert 95 < first < 110
    assert learning_speed(np.full(5, np.nan), np.arange(5), 3)["plateau_m"] is None
    never = learning_speed(np.array([0.0, 0.0, 0.0, 10.0]), np.arange(4), 4)
    assert never["plateau_m"] == 10.0
    assert never["episodes_to_95"] is None
