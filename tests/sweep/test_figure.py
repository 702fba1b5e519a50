"""The grouped learning curves of a sweep: one median line and one min-max band per group."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection

from kitetow.analysis.figures import grouped_learning_curves_figure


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
