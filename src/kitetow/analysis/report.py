"""The reproduction report: ``report.md`` (figures linked) and a self-contained ``report.html``
(figures embedded as base64 PNG, the animation as base64 GIF), with a table of this run's numbers next to the paper's
(spec 4.2).

The report is built from a list of blocks (heading, paragraph, table, figure, preformatted),
rendered once to Markdown and once to HTML, so both always say the same thing.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The paper's reported values (spec 4.2; [P] = paper text, NB = the authors' notebooks).
PAPER: dict[str, Any] = {
    "train_plateau_m": 4650.0,  # per 350 s episode (NB analyze_training, about 13.3 m/s)
    "train_episode_s": 350.0,
    "train_episodes": 5.5e5,
    "train_decisions": 6e8,
    "eval_episodes": 166,
    "eval_duration_s": 600.0,
    "learned_range_m": (6800.0, 7200.0),  # all 166 episodes (NB evaluate, histogram image)
    "learned_first_m": 7116.7,
    "learned_crashes": 0,
    "corr_lag1": -0.82,  # [P]
    "corr_lag0": -0.417,  # NB evaluate cell 29 (same time, bin centres)
    "alpha_occupancy": {18.0: 0.43, 20.0: 0.55},
    "psi_occupancy": {3.0: 0.13, 6.0: 0.47, 9.0: 0.30, 12.0: 0.08},
    "beta_occupancy": {-60.0: 0.025, -40.0: 0.12, -20.0: 0.20, 0.0: 0.31, 20.0: 0.28, 40.0: 0.055},
    "kite_height_plateau_m": (45.0, 48.0),
    "y_drift_m": (300.0, 500.0),
}


@dataclass(frozen=True)
class Block:
    """One element of the report: ``kind`` in {h1, h2, p, table, figure, pre, list}."""

    kind: str
    text: str = ""
    rows: tuple[tuple[str, ...], ...] = ()
    path: str = ""


def h1(text: str) -> Block:
    """A title."""
    return Block("h1", text)


def h2(text: str) -> Block:
    """A section heading."""
    return Block("h2", text)


def para(text: str) -> Block:
    """A paragraph (inline Markdown: ``code`` and **bold** are translated for HTML)."""
    return Block("p", text)


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> Block:
    """A table; the first row is the header."""
    return Block("table", rows=(tuple(header), *(tuple(r) for r in rows)))


def figure(path: str | Path, caption: str) -> Block:
    """A figure (PNG or GIF path relative to the report) with its caption."""
    return Block("figure", caption, path=str(path))


def pre(text: str) -> Block:
    """Preformatted text."""
    return Block("pre", text)


def bullets(items: Sequence[str]) -> Block:
    """A bulleted list."""
    return Block("list", rows=tuple((i,) for i in items))


# ----------------------------------------------------------------------------- rendering
def to_markdown(blocks: Sequence[Block]) -> str:
    """Render the blocks as Markdown (figures as relative image links)."""
    out: list[str] = []
    for b in blocks:
        if b.kind == "h1":
            out.append(f"# {b.text}\n")
        elif b.kind == "h2":
            out.append(f"## {b.text}\n")
        elif b.kind == "p":
            out.append(f"{b.text}\n")
        elif b.kind == "pre":
            out.append(f"```\n{b.text}\n```\n")
        elif b.kind == "list":
            out.append("\n".join(f"* {r[0]}" for r in b.rows) + "\n")
        elif b.kind == "table":
            head, *rows = b.rows
            lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            lines += ["| " + " | ".join(r) + " |" for r in rows]
            out.append("\n".join(lines) + "\n")
        elif b.kind == "figure":
            out.append(f"![{b.text}]({b.path})\n\n*{b.text}*\n")
        else:  # pragma: no cover - blocks are built by this module
            raise ValueError(f"unknown block kind {b.kind!r}")
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape, then translate ``code`` and **bold**."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)


#: Image types of figure files, by suffix (embedded as data URLs).
_MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}


def to_html(blocks: Sequence[Block], base: str | Path, title: str = "kitetow report") -> str:
    """Render the blocks as one self-contained HTML page; figures (relative to ``base``) are
    embedded as base64 data URLs (PNG, or GIF for animations)."""
    base = Path(base)
    body: list[str] = []
    for b in blocks:
        if b.kind in ("h1", "h2"):
            body.append(f"<{b.kind}>{_inline(b.text)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline(b.text)}</p>")
        elif b.kind == "pre":
            body.append(f"<pre>{html.escape(b.text)}</pre>")
        elif b.kind == "list":
            body.append("<ul>" + "".join(f"<li>{_inline(r[0])}</li>" for r in b.rows) + "</ul>")
        elif b.kind == "table":
            head, *rows = b.rows
            th = "".join(f"<th>{_inline(c)}</th>" for c in head)
            trs = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rows
            )
            body.append(f"<table><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table>")
        elif b.kind == "figure":
            p = base / b.path
            if p.exists():
                data = base64.b64encode(p.read_bytes()).decode("ascii")
                mime = _MIME.get(p.suffix.lower(), "image/png")
                img = f'<img alt="{html.escape(b.text)}" src="data:{mime};base64,{data}">'
            else:
                img = f"<p><i>missing figure {html.escape(b.path)}</i></p>"
            body.append(f"<figure>{img}<figcaption>{_inline(b.text)}</figcaption></figure>")
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "line-height:1.45}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid "
        "#bbb;padding:4px 8px;text-align:left}th{background:#eee}img{max-width:100%}"
        "figcaption{font-size:90%;color:#444}pre{background:#f5f5f5;padding:8px;overflow-x:auto}"
        "code{background:#f3f3f3}"
    )
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{style}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )


def write_report(blocks: Sequence[Block], out_dir: str | Path, title: str) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` into ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "report.md"
    ht = out_dir / "report.html"
    md.write_text(to_markdown(blocks), encoding="utf-8")
    ht.write_text(to_html(blocks, out_dir, title), encoding="utf-8")
    return md, ht


# ----------------------------------------------------------------------------- content
def _f(v: Any, fmt: str = "{:.0f}") -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "-"
    return fmt.format(x) if math.isfinite(x) else "-"


def _occ_text(occ: Mapping[str, Any], key: str, threshold: float = 0.02) -> str:
    vals = occ.get(key, [])
    grid = occ.get(f"{key}_deg", [])
    parts = [f"{g:+g}°: {100 * v:.0f}%" for g, v in zip(grid, vals, strict=False) if v >= threshold]
    return ", ".join(parts) if parts else "-"


def _paper_occ(d: Mapping[float, float]) -> str:
    return ", ".join(f"{k:+g}°: {100 * v:.1f}%".replace(".0%", "%") for k, v in d.items())


def comparison_table(results: Mapping[str, Any]) -> Block:
    """This run's numbers next to the paper's (spec 4.2)."""
    ev = results.get("evaluation", {})
    tr = results.get("training", {})
    an = results.get("analysis", {})
    dur = float(results.get("settings", {}).get("eval_duration_s", 600.0))
    n_ep = results.get("settings", {}).get("eval_episodes", "-")
    t_ep = float(tr.get("episode_duration_s", 350.0))
    rows: list[tuple[str, str, str]] = []
    rows.append((
        "training budget",
        f"{_f(tr.get('decisions'), '{:.3g}')} decisions, {_f(tr.get('episodes'))} episodes",
        "6e8 decisions, about 5.5e5 episodes",
    ))  # fmt: skip
    ma = tr.get("final_mean_distance_m")
    rows.append((
        f"training plateau (mean distance of the last {tr.get('window', 500)} episodes)",
        f"{_f(ma)} m per {t_ep:g} s ({_f(float(ma) / t_ep if ma else None, '{:.1f}')} m/s)",
        "4.6-4.7 km per 350 s (13.3 m/s)",
    ))  # fmt: skip
    pl = PAPER["learned_range_m"]
    for name in ("learned", "distilled", "mixed", "fixed", "random"):
        s = ev.get(name)
        if not s:
            continue
        ours = (
            f"median {_f(s['distance_median_m'])} m, mean {_f(s['distance_mean_m'])} m, "
            f"quartiles {_f(s['distance_q1_m'])}-{_f(s['distance_q3_m'])} m; "
            f"crashes {s['crashes']}/{s['episodes']}"
        )
        paper = {
            "learned": f"all 166 in {pl[0] / 1000:.1f}-{pl[1] / 1000:.1f} km, no crashes",
            "distilled": "slightly below learned (Fig. 4c)",
            "mixed": "indistinguishable from learned (Fig. 4c)",
        }.get(name, "not reported")
        rows.append((f"{name}: distance in {dur:g} s ({n_ep} test episodes)", ours, paper))
    corr = an.get("correlation", {})
    rows.append((
        "Pearson r(β_{t-1}, ψ_t) (t ≥ 100 s)", _f(corr.get("1", corr.get(1)), "{:+.2f}"), "-0.82",
    ))  # fmt: skip
    if an.get("bank_side", 1) < 0:
        mir = an.get("correlation_mirrored", {})
        rows.append((
            "the same, mirrored to ψ > 0 (this policy banks to ψ < 0)",
            _f(mir.get("1", mir.get(1)), "{:+.2f}"), "-0.82 (banks to ψ > 0)",
        ))  # fmt: skip
    rows.append((
        "same-time r(β_t, ψ_t)", _f(corr.get("0", corr.get(0)), "{:+.2f}"), "-0.417 (notebook)",
    ))  # fmt: skip
    rows.append((
        "time at the maximum attack angle",
        f"{_f(100 * float(an.get('fraction_max_alpha', math.nan)), '{:.0f}')}%",
        "55% (20°), 43% at 18°",
    ))  # fmt: skip
    occ = an.get("occupancy", {})
    rows.append(("occupancy α", _occ_text(occ, "alpha"), _paper_occ(PAPER["alpha_occupancy"])))
    rows.append(("occupancy ψ", _occ_text(occ, "psi"), _paper_occ(PAPER["psi_occupancy"])))
    rows.append(("occupancy β", _occ_text(occ, "beta"), _paper_occ(PAPER["beta_occupancy"])))
    fl = results.get("flight", {})
    if fl:
        rows.append((
            "kite height, periodic regime (learned)",
            f"{_f(fl.get('height_periodic_mean_m'), '{:.1f}')} m",
            "plateau 45-48 m",
        ))  # fmt: skip
        rows.append((
            "sideways drift, median of abs(y_final - y0) (learned)",
            f"{_f(fl.get('y_drift_median_m'))} m",
            "300-500 m per 600 s",
        ))  # fmt: skip
    return table(("quantity", "this run", "paper"), rows)


def now_utc() -> str:
    """ISO time stamp (UTC, seconds)."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
