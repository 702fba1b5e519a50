"""The report: Markdown and self-contained HTML from the same blocks; the paper table."""

from __future__ import annotations

import base64
from pathlib import Path

from kitetow.analysis import report as R
from kitetow.analysis.figures import learning_curve_figure, save_figure


def _results() -> dict:
    s = {
        "distance_median_m": 6400.0, "distance_mean_m": 6390.0, "distance_q1_m": 6380.0,
        "distance_q3_m": 6410.0, "crashes": 0, "episodes": 10,
    }  # fmt: skip
    return {
        "training": {
            "decisions": 3e6,
            "episodes": 4000,
            "episode_duration_s": 350.0,
            "final_mean_distance_m": 3500.0,
            "window": 500,
        },
        "settings": {"eval_duration_s": 600.0, "eval_episodes": 10},
        "evaluation": {"learned": s, "random": {**s, "crashes": 10, "distance_mean_m": 100.0}},
        "analysis": {
            "correlation": {"0": -0.4, "1": -0.8},
            "fraction_max_alpha": 0.5,
            "occupancy": {"alpha": [0.5, 0.5], "alpha_deg": [18.0, 20.0]},
        },
        "flight": {"height_periodic_mean_m": 40.0, "y_drift_median_m": 350.0},
    }


def test_comparison_table_has_our_and_the_paper_numbers() -> None:
    md = R.to_markdown([R.comparison_table(_results())])
    assert "| Pearson r(β_{t-1}, ψ_t) (t ≥ 100 s) | -0.80 | -0.82 |" in md
    assert "-0.417 (notebook)" in md
    assert "median 6400 m" in md
    assert "all 166 in 6.8-7.2 km" in md
    assert "+18°: 50%, +20°: 50%" in md
    # every row has 3 cells (no stray '|' in a cell)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert all(line.count("|") == 4 for line in rows)


def test_markdown_and_html_with_an_embedded_figure(tmp_path: Path) -> None:
    (tmp_path / "figures").mkdir()
    png = save_figure(
        learning_curve_figure([1.0, 2.0, 3.0], 2), str(tmp_path / "figures" / "lc"), 40
    )[0]
    blocks = [
        R.h1("Title"), R.para("Some **bold** and `code` <b>."), R.bullets(["one", "two"]),
        R.table(("a", "b"), [("1", "2")]), R.figure("figures/lc.png", "the caption"),
        R.pre("x < y"), R.figure("figures/missing.png", "gone"),
    ]  # fmt: skip
    md, ht = R.write_report(blocks, tmp_path, "t")
    text = md.read_text()
    assert "![the caption](figures/lc.png)" in text
    assert "| a | b |" in text
    page = ht.read_text()
    assert base64.b64encode(Path(png).read_bytes()).decode()[:200] in page
    assert "<b>bold</b>" in page
    assert "<code>code</code>" in page
    assert "&lt;b&gt;" in page
    assert "x &lt; y" in page
    assert "missing figure" in page
    assert 'src="figures/' not in page  # self-contained


def test_an_animation_is_linked_and_embedded_as_gif(tmp_path: Path) -> None:
    from PIL import Image

    (tmp_path / "figures").mkdir()
    gif = tmp_path / "figures" / "flight.gif"
    frames = [Image.new("RGB", (8, 8), c) for c in ("red", "blue")]
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=100, loop=0)
    md, ht = R.write_report([R.figure("figures/flight.gif", "the flight")], tmp_path, "t")
    assert "![the flight](figures/flight.gif)" in md.read_text()
    page = ht.read_text()
    data = base64.b64encode(gif.read_bytes()).decode()
    assert f'src="data:image/gif;base64,{data}"' in page
