"""An animated GIF of one flight: kite, tether and vehicle in 3-D with trailing tails and a clock.

:func:`flight_animation` takes one episode with a finely sampled trajectory
(:func:`kitetow.rl.evaluate.flight_episode`; any evaluation episode works, coarsely) and writes a
GIF with matplotlib's :class:`~matplotlib.animation.FuncAnimation` and
:class:`~matplotlib.animation.PillowWriter` (Pillow comes with matplotlib). Nothing is shown and
no pyplot state is used, so it renders headless. By default the view moves with the vehicle over
a ground grid and the tails draw the helix in the ground frame; ``follow=False`` shows the whole
window from one fixed view.

Speed and size (240 frames of 432 x 259 pixels: about 1.3 MB and 6-7 s of CPU): the 3-D axes
(ticks and labels) would cost most of a frame's rendering, so they are replaced by one
ground-grid artist and one line of text, all text is monospace (faster to render here), each
frame is rendered once (the canvas skips the idle draw FuncAnimation asks for before the writer
renders the frame again), and the frames share one palette (Pillow would quantise each frame on
its own, which took half of the time).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

#: Font family of every text: monospace text renders about 7x faster than sans-serif here
#: (measured with matplotlib 3.11: 3 ms against 20 ms per text and frame).
_FONT = "monospace"
_KEYS = ("time", "kite_x", "kite_y", "kite_z", "vehicle_x", "vehicle_y")


class _PaletteWriter(PillowWriter):
    """:class:`~matplotlib.animation.PillowWriter` that maps every frame to one shared palette
    (quantised from the middle frame) before writing: Pillow otherwise computes an adaptive
    palette per frame, which took a third to half of the rendering time and made a larger
    file."""

    colors = 96

    def finish(self) -> None:
        """Quantise the frames to the shared palette, then write them as PillowWriter does."""
        from PIL import Image

        frames = getattr(self, "_frames", None)  # PillowWriter's list of RGBA frames
        if frames:
            pal = frames[len(frames) // 2].convert("RGB").quantize(self.colors)
            self._frames = [
                f.convert("RGB").quantize(palette=pal, dither=Image.Dither.NONE) for f in frames
            ]
        super().finish()


class _FrameCanvas(FigureCanvasAgg):
    """Agg canvas whose idle draws are no-ops: the writer's ``savefig`` renders each frame."""

    def draw_idle(self, *args: Any, **kwargs: Any) -> None:
        """Nothing: no window to refresh."""


def _arrays(ep: xr.Dataset) -> dict[str, NDArray[np.float64]]:
    if "episode" in ep.dims:
        ep = ep.isel(episode=0)
    t = np.asarray(ep["time"].values, dtype=np.float64)
    ok = np.isfinite(t)
    out = {k: np.asarray(ep[k].values, dtype=np.float64)[ok] for k in _KEYS}
    order = np.argsort(out["time"], kind="stable")
    return {k: v[order] for k, v in out.items()}


def default_window(t_end: float, length: float = 20.0) -> tuple[float, float]:
    """``length`` seconds starting at a third of the episode (clipped to the episode) [s]."""
    t0 = t_end / 3.0
    return (t0, min(t0 + length, t_end))


def flight_animation(
    ep: xr.Dataset,
    path: str | Path,
    *,
    window: tuple[float, float] | None = None,
    fps: int = 12,
    speed: float = 1.0,
    max_frames: int = 300,
    tail: float = 3.0,
    follow: bool = True,
    dpi: int = 72,
    size: tuple[float, float] = (6.0, 3.6),
    title: str | None = None,
) -> dict[str, Any]:
    """Write a GIF of the flight of ``ep`` in the time ``window`` and describe it.

    Parameters
    ----------
    ep
        One episode (``ds.isel(episode=i)``, or a dataset with one episode) with ``time``,
        ``kite_x/y/z`` and ``vehicle_x/y`` samples [s, m].
    path
        The GIF file to write.
    window
        Time window [s]; default :func:`default_window` (20 s from a third of the episode).
    fps
        Frames per second of the GIF [1/s].
    speed
        Flight seconds per GIF second [-] (1 = real time); the frame count is
        ``window length x fps / speed``, at most ``max_frames`` (then the speed goes up).
    tail
        Length of the trailing kite and vehicle paths [s].
    follow
        Move the view with the vehicle (the ground grid scrolls; the tails draw the helix in
        the ground frame); else one fixed view of the whole window, with its paths faint.
    dpi, size
        Resolution [dots per inch] and size [inch] of the frames.

    Returns
    -------
    dict
        ``path``, ``frames``, ``fps``, ``window_s``, ``speed`` (flight s per GIF s),
        ``bytes``, ``render_s`` (wall time) and ``render_cpu_s`` (CPU time of the process).
    """
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    a = _arrays(ep)
    t = a["time"]
    if t.size < 2:
        raise ValueError("flight_animation: the episode has fewer than 2 samples")
    if fps < 1 or max_frames < 2 or not speed > 0 or not tail >= 0:
        raise ValueError(
            f"fps = {fps}, speed = {speed}, max_frames = {max_frames}, tail = {tail}: invalid"
        )
    lo, hi = default_window(float(t[-1])) if window is None else window
    lo, hi = max(float(lo), float(t[0])), min(float(hi), float(t[-1]))
    if hi <= lo:
        lo, hi = float(t[0]), float(t[-1])
    n_frames = int(min(max_frames, max(2, round((hi - lo) * fps / speed))))
    tf = np.linspace(lo, hi, n_frames)
    f = {k: np.interp(tf, t, a[k]) for k in _KEYS[1:]}
    kx, ky, kz, vx, vy = (f[k] for k in _KEYS[1:])
    n_tail = max(1, round(tail / max(tf[1] - tf[0], 1e-9)))
    z_top = max(float(kz.max()), 1.0) * 1.1
    pad = 5.0
    if follow:
        # a box around vehicle and kite, moving with the vehicle: centre offset and half
        # sizes from the whole window, so the box has one size
        dx, dy = kx - vx, ky - vy
        cx_off, cy_off = 0.5 * float(dx.mean()), 0.5 * float(dy.mean())
        hx = float(np.abs(dx - 2 * cx_off).max()) / 2 + 0.5 * abs(2 * cx_off) + pad
        hy = float(np.abs(dy - 2 * cy_off).max()) / 2 + 0.5 * abs(2 * cy_off) + pad
        hx = hy = max(hx, hy, 0.6 * z_top)
        centres = np.stack([_smooth(vx, n_tail) + cx_off, _smooth(vy, n_tail) + cy_off], axis=1)
        x_lim = (float(centres[0, 0]) - hx, float(centres[0, 0]) + hx)
        y_lim = (float(centres[0, 1]) - hy, float(centres[0, 1]) + hy)
    else:
        x_lim = (float(min(kx.min(), vx.min())) - pad, float(max(kx.max(), vx.max())) + pad)
        y_lim = (float(min(ky.min(), vy.min())) - pad, float(max(ky.max(), vy.max())) + pad)

    fig = Figure(figsize=size, dpi=dpi)
    _FrameCanvas(fig)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.9)
    ax: Any = fig.add_subplot(projection="3d")
    ax.set_xlim(*x_lim)
    ax.set_ylim(*y_lim)
    ax.set_zlim(0.0, z_top)
    ax.set_box_aspect(_box_aspect(x_lim[1] - x_lim[0], y_lim[1] - y_lim[0], z_top), zoom=1.4)
    ax.set_axis_off()
    ax.view_init(elev=20, azim=-60)
    spacing = _grid_spacing(x_lim, y_lim)
    gx, gy = _ground_grid(x_lim, y_lim, spacing)
    grid = ax.plot(gx, gy, np.zeros_like(gx), color="0.82", lw=0.6)[0]
    if not follow:  # the whole window, faint (static)
        ax.plot(kx, ky, kz, color="C0", lw=0.5, alpha=0.18)
        ax.plot(vx, vy, np.zeros_like(vx), color="C3", lw=0.8, alpha=0.25)
    kite_tail = ax.plot([], [], [], color="C0", lw=1.6)[0]
    veh_tail = ax.plot([], [], [], color="C3", lw=2.4)[0]
    tether = ax.plot([], [], [], color="0.35", lw=0.9)[0]
    shadow = ax.plot([], [], [], color="0.6", lw=0.6, ls=":")[0]
    kite_pt = ax.plot([], [], [], "o", color="C0", ms=5)[0]
    veh_pt = ax.plot([], [], [], "s", color="C3", ms=5)[0]
    clock = ax.text2D(0.02, 0.97, "", transform=ax.transAxes, fontsize=9, family=_FONT)
    # static texts are rendered again in every frame: keep them short (glyphs cost most)
    ax.text2D(0.02, 0.02, f"blue kite, red vehicle: {tail:g} s tails; grid {spacing:g} m",
              transform=ax.transAxes, fontsize=7, color="0.3", family=_FONT)  # fmt: skip
    fig.suptitle(title or "flight", fontsize=10, family=_FONT)

    def update(i: int) -> tuple[Any, ...]:
        j0 = max(0, i - n_tail)
        if follow:
            cx, cy = centres[i]
            xl, yl = (cx - hx, cx + hx), (cy - hy, cy + hy)
            ax.set_xlim(*xl)
            ax.set_ylim(*yl)
            gx, gy = _ground_grid(xl, yl, spacing)
            grid.set_data_3d(gx, gy, np.zeros_like(gx))
        kite_tail.set_data_3d(kx[j0 : i + 1], ky[j0 : i + 1], kz[j0 : i + 1])
        veh_tail.set_data_3d(vx[j0 : i + 1], vy[j0 : i + 1], np.zeros(i + 1 - j0))
        tether.set_data_3d([vx[i], kx[i]], [vy[i], ky[i]], [0.0, kz[i]])
        shadow.set_data_3d([kx[i], kx[i]], [ky[i], ky[i]], [0.0, kz[i]])
        kite_pt.set_data_3d([kx[i]], [ky[i]], [kz[i]])
        veh_pt.set_data_3d([vx[i]], [vy[i]], [0.0])
        clock.set_text(f"t = {tf[i]:7.2f} s   kite z = {kz[i]:5.1f} m")
        return grid, kite_tail, veh_tail, tether, shadow, kite_pt, veh_pt, clock

    anim = FuncAnimation(fig, update, frames=n_frames, blit=False, repeat=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.gif")
    anim.save(str(tmp), writer=_PaletteWriter(fps=fps), dpi=dpi)
    tmp.replace(path)
    return {
        "path": str(path),
        "frames": n_frames,
        "fps": fps,
        "window_s": [lo, hi],
        "speed": (hi - lo) / (n_frames / fps),
        "bytes": path.stat().st_size,
        "render_s": time.perf_counter() - t_start,
        "render_cpu_s": time.process_time() - cpu_start,
    }


def _smooth(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Centred running mean over about ``n`` samples (the view's centre: no jitter)."""
    n = max(1, min(int(n), x.size))
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, np.ones(n) / n, mode="valid")


def _grid_spacing(x_lim: tuple[float, float], y_lim: tuple[float, float]) -> float:
    """A round spacing (1, 2 or 5 x 10^k m) giving about 8 lines along the longer side."""
    raw = max(x_lim[1] - x_lim[0], y_lim[1] - y_lim[0]) / 8.0
    mag = 10.0 ** np.floor(np.log10(raw))
    return float(min((m * mag for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(v - raw)))


def _ground_grid(
    x_lim: tuple[float, float], y_lim: tuple[float, float], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Grid lines on the ground at multiples of ``spacing`` inside the limits, as one
    NaN-separated polyline (one artist: cheap to draw)."""
    xs: list[float] = []
    ys: list[float] = []
    for x in np.arange(np.ceil(x_lim[0] / spacing) * spacing, x_lim[1], spacing):
        xs += [x, x, np.nan]
        ys += [y_lim[0], y_lim[1], np.nan]
    for y in np.arange(np.ceil(y_lim[0] / spacing) * spacing, y_lim[1], spacing):
        xs += [x_lim[0], x_lim[1], np.nan]
        ys += [y, y, np.nan]
    return np.array(xs, dtype=np.float64), np.array(ys, dtype=np.float64)


def _box_aspect(dx: float, dy: float, dz: float) -> tuple[float, float, float]:
    """True proportions, but no axis shorter than a quarter of the longest (readable)."""
    d = np.array([dx, dy, max(dz, 1.0)], dtype=np.float64)
    d = np.maximum(d, d.max() / 4.0)
    return (float(d[0]), float(d[1]), float(d[2]))
