"""The flight animation renders headless to a small GIF with many frames."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from PIL import Image

from kitetow.analysis.animation import default_window, flight_animation


def _frames(path: Path) -> int:
    with Image.open(path) as im:
        assert im.format == "GIF"
        return int(getattr(im, "n_frames", 1))


def test_animation_of_a_fine_flight(tiny_flight: xr.Dataset, tmp_path: Path) -> None:
    t0 = time.perf_counter()
    info = flight_animation(
        tiny_flight.isel(episode=0), tmp_path / "a" / "flight.gif", window=(0.5, 4.0),
        max_frames=40, title="test",
    )  # fmt: skip
    elapsed = time.perf_counter() - t0
    path = tmp_path / "a" / "flight.gif"
    assert info["path"] == str(path)
    assert path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert _frames(path) == info["frames"] > 1
    assert info["frames"] == 40  # 3.5 s at 12 fps = 42 frames, capped
    assert info["speed"] == pytest.approx(3.5 / (40 / 12))
    assert info["bytes"] == path.stat().st_size < 3_000_000
    assert info["window_s"] == [0.5, 4.0]
    assert elapsed < 30.0
    assert not list(path.parent.glob(".*tmp*"))  # written atomically


def test_animation_fixed_view_of_a_coarse_episode(tiny_eval: xr.Dataset, tmp_path: Path) -> None:
    ep = tiny_eval.isel(episode=0)
    info = flight_animation(ep, tmp_path / "b.gif", follow=False, fps=5)
    assert _frames(tmp_path / "b.gif") == info["frames"] > 1
    t_end = float(np.nanmax(ep["time"].values))
    assert info["window_s"] == pytest.approx(list(default_window(t_end)))


def test_animation_errors(tmp_path: Path) -> None:
    ds = xr.Dataset(
        {k: ("sample", np.array([0.0, np.nan])) for k in
         ("time", "kite_x", "kite_y", "kite_z", "vehicle_x", "vehicle_y")}
    )  # fmt: skip
    with pytest.raises(ValueError, match="fewer than 2 samples"):
        flight_animation(ds, tmp_path / "c.gif")
    ok = ds.fillna(1.0).assign(time=("sample", np.array([0.0, 1.0])))
    with pytest.raises(ValueError, match="fps = 0"):
        flight_animation(ok, tmp_path / "c.gif", fps=0)
