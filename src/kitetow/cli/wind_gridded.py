"""``kitetow wind stats | synthetic | info``: gridded wind files from the command line.

Each command parses its options, calls one library function (:mod:`kitetow.wind.stats`,
:mod:`kitetow.wind.synthetic`, :mod:`kitetow.wind.gridded`) and reports where the results are.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from kitetow.cli._errors import check_number, fail

console = Console()


def _mb(n: float) -> str:
    return f"{n / 1e6:.1f} MB"


def stats(
    file: Annotated[Path, typer.Argument(help="gridded wind file (netCDF)")],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="directory of the figure and statistics [default: next to FILE]"
        ),
    ] = None,
    max_frames: Annotated[
        int | None,
        typer.Option("--max-frames", min=1, help="use at most this many frames, evenly spaced"),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="replace the outputs of an earlier call")
    ] = False,
) -> None:
    """Flow statistics: a table of the profile at kite heights, the figure (PNG, PDF) and the
    statistics (netCDF)."""
    from kitetow.runs import check_output_file, created_dir
    from kitetow.wind.gridded import open_gridded, validate_dataset
    from kitetow.wind.stats import flow_statistics, plot_summary

    out_dir = file.parent if out is None else out
    stem = out_dir / f"{file.stem}-stats"
    targets = [stem.with_suffix(suffix) for suffix in (".png", ".pdf", ".nc")]
    for target in targets:
        check_output_file(target, "--out", overwrite=overwrite)
    with open_gridded(file) as ds:
        validate_dataset(ds, str(file))
        st = flow_statistics(ds, max_frames=max_frames)
        fig = plot_summary(ds, st, title=f"{file.name} ({ds.attrs.get('kind', '?')})")
    table = Table(
        title=escape(f"{file.name}: profile at kite heights ({st.attrs['n_frames_used']} frames)")
    )
    for col in (
        "z [m]",
        "U [m/s]",
        "rms u' [m/s]",
        "rms v' [m/s]",
        "rms w' [m/s]",
        "TI [%]",
        "<u'w'> [m²/s²]",
    ):
        table.add_column(escape(col), justify="right")
    for i, z in enumerate(st["z_kite"].values):
        table.add_row(
            f"{z:.1f}",
            f"{st['kite_mean_u'].values[i]:.2f}",
            f"{st['kite_rms_u'].values[i]:.3f}",
            f"{st['kite_rms_v'].values[i]:.3f}",
            f"{st['kite_rms_w'].values[i]:.3f}",
            f"{100 * st['kite_ti'].values[i]:.1f}",
            f"{st['kite_uw'].values[i]:.4f}",
        )
    console.print(table)
    wall = (
        f"u_tau (wall) = {float(st['u_tau_wall']):.4g} m/s, z1+ = {float(st['z1_plus']):.3g}, "
        f"Re_tau = {float(st['re_tau']):.4g}"
        if bool(st["wall_resolved"])
        else f"wall not resolved or nu unknown ({st.attrs['nu_source']}); "
        f"u_tau from the total stress = {float(st['u_tau_stress']):.4g} m/s, Re_tau = {float(st['re_tau']):.4g}"
    )
    console.print(wall)
    with created_dir(out_dir):
        for target in targets[:2]:
            fig.savefig(target, dpi=150)
        st.to_netcdf(targets[2], engine="h5netcdf")
    console.print(f"wrote {stem}.png, {stem}.pdf, {stem}.nc", markup=False, highlight=False)


def synthetic(
    preset: Annotated[
        str, typer.Option("--preset", help="parameter preset (default, small, paper-cube, fine)")
    ] = "default",
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="random seed")] = None,
    nx: Annotated[int | None, typer.Option("--nx", min=4, help="points along x")] = None,
    ny: Annotated[int | None, typer.Option("--ny", min=4, help="points along y")] = None,
    nz: Annotated[
        int | None, typer.Option("--nz", min=3, help="levels from 0 to the height")
    ] = None,
    length_x: Annotated[
        float | None, typer.Option("--length-x", help="streamwise period [m]")
    ] = None,
    length_y: Annotated[
        float | None, typer.Option("--length-y", help="spanwise period [m]")
    ] = None,
    height: Annotated[float | None, typer.Option("--height", help="top of the box [m]")] = None,
    intensity: Annotated[
        float | None, typer.Option("--intensity", help="rms(u')/U at z_ref [-]")
    ] = None,
    mann_length: Annotated[
        float | None, typer.Option("--mann-length", help="Mann length scale L [m]")
    ] = None,
    mann_gamma: Annotated[
        float | None, typer.Option("--mann-gamma", help="Mann anisotropy Gamma [-]")
    ] = None,
    shift_cells: Annotated[
        int | None, typer.Option("--shift-cells", min=1, help="cells advected per frame")
    ] = None,
    match: Annotated[
        Path | None,
        typer.Option("--match", help="match the mean and rms profiles of this gridded flow"),
    ] = None,
    params_json: Annotated[
        str | None, typer.Option("--params", help="further SyntheticParams fields as JSON")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="output file [default: the cache]")
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="replace --out if it holds another field")
    ] = False,
) -> None:
    """Generate synthetic Mann-model turbulence in the gridded format (cached by parameters)."""
    from pydantic import ValidationError

    from kitetow.config.base import format_validation_error
    from kitetow.config.wind import SyntheticParams
    from kitetow.wind.synthetic import generate_synthetic, params_from_flow

    overrides: dict[str, Any] = {
        k: v
        for k, v in {
            "seed": seed, "nx": nx, "ny": ny, "nz": nz, "length_x": length_x, "length_y": length_y,
            "height": height, "intensity": intensity, "mann_length": mann_length,
            "mann_gamma": mann_gamma, "shift_cells": shift_cells,
        }.items()
        if v is not None
    }  # fmt: skip
    if params_json:
        try:
            extra = json.loads(params_json)
        except json.JSONDecodeError as err:
            fail(f"--params {params_json!r}: not valid JSON ({err}); expected an object")
        if not isinstance(extra, dict):
            fail(f"--params {params_json!r}: expected a JSON object of SyntheticParams fields")
        overrides.update(extra)
    try:
        params = (
            params_from_flow(match, **overrides)
            if match is not None
            else SyntheticParams.preset(preset, **overrides)
        )
    except ValidationError as err:
        fail(format_validation_error(err, "synthetic parameters"))
    if out is not None:
        from kitetow.runs import check_output_file
        from kitetow.wind.synthetic import holds_field

        if not (out.is_file() and holds_field(out, params)):  # the same field is reused
            check_output_file(out, "--out", overwrite=overwrite)
    t0 = time.perf_counter()
    path = generate_synthetic(params, out=out)
    console.print(
        f"{path}  ({time.perf_counter() - t0:.1f} s, {_mb(path.stat().st_size)})",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip


def info(
    file: Annotated[Path, typer.Argument(help="gridded wind file (netCDF)")],
    z_max: Annotated[
        float,
        typer.Option("--z-max", help="highest kite height for the resident-memory estimate [m]"),
    ] = 50.0,
) -> None:
    """Dims, coordinates, attributes and memory of a gridded wind file."""
    from kitetow.wind.gridded import info as file_info

    check_number("--z-max", z_max, gt=0, unit="m")
    d = file_info(file, z_max=z_max)
    table = Table(title=escape(str(file)), show_header=False)
    table.add_column("key")
    table.add_column("value")
    dims = d["dims"]
    table.add_row(
        "dims (time, z, y, x)", f"{dims['time']} x {dims['z']} x {dims['y']} x {dims['x']}"
    )
    table.add_row("time", f"0 .. {d['time'][1]:g} s, dt_frame = {d['dt_frame']:g} s")
    table.add_row(
        "z", f"{d['z'][0]:g} .. {d['z'][1]:g} m ({'uniform' if d['z_uniform'] else 'non-uniform'})"
    )
    table.add_row("periods", f"x {d['x_period']:g} m, y {d['y_period']:g} m")
    table.add_row("file size", _mb(d["file_bytes"]))
    table.add_row(f"resident (z <= {z_max:g} m)", _mb(d["resident_bytes"]))
    table.add_row("resident (all levels)", _mb(d["full_bytes"]))
    for k, v in d["attrs"].items():
        text = str(v)
        text = text if len(text) <= 120 else text[:117] + "..."
        table.add_row(escape(f"attr {k}"), escape(text))
    console.print(table)


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add ``wind stats``, ``wind synthetic`` and ``wind info`` to the ``wind`` group."""
    wind_app.command("stats")(stats)
    wind_app.command("synthetic")(synthetic)
    wind_app.command("info")(info)
