"""``kitetow simulate`` and ``kitetow demo``: one flight with fixed controls, and its figure."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from kitetow.cli._errors import check_number
from kitetow.config import Config, load_config

console = Console()

#: What ``simulate`` writes into its output folder (replaced only with ``--overwrite``).
OUTPUTS = ("trajectory.nc", "trajectory.png", "trajectory.pdf")

_OVERWRITE_HELP = "replace the outputs of an earlier flight in the output folder"


def simulate_cmd(
    config: Annotated[
        Path | None, typer.Option(help="TOML configuration (default: the paper's)")
    ] = None,
    duration: Annotated[float, typer.Option(help="flight time [s]")] = 120.0,
    alpha_deg: Annotated[float, typer.Option(help="attack angle [deg]")] = 20.0,
    psi_deg: Annotated[float, typer.Option(help="bank angle [deg]")] = 0.0,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/simulate"),
    overwrite: Annotated[bool, typer.Option(help=_OVERWRITE_HELP)] = False,
) -> None:
    """Fly with fixed controls; write the trajectory (netCDF) and its figure (PNG, PDF)."""
    from kitetow.analysis.trajectory import save_figure, trajectory_figure
    from kitetow.runs import check_output_dir, created_dir
    from kitetow.sim import simulate
    from kitetow.wind import make_wind

    check_number("--duration", duration, gt=0, unit="s")
    check_number("--alpha-deg", alpha_deg, unit="deg")
    check_number("--psi-deg", psi_deg, unit="deg")
    cfg = load_config(config, resolve_paths=True) if config else Config()
    check_output_dir(out, "--out", own=OUTPUTS, overwrite=overwrite)
    wind = make_wind(cfg.wind)
    with console.status("flying (the first run after an install compiles the kernels, ~10 s)"):
        traj = simulate(cfg, duration=duration, alpha_deg=alpha_deg, psi_deg=psi_deg, wind=wind)
    with created_dir(out):
        traj.to_netcdf(out / "trajectory.nc", engine="h5netcdf")
        paths = save_figure(trajectory_figure(traj), str(out / "trajectory"))
    console.print(
        f"status [bold]{traj.attrs['status']}[/bold] after {float(traj.time[-1]):.1f} s; "
        f"vehicle moved {float(traj.vehicle_x[-1] - traj.vehicle_x[0]):.1f} m along x"
    )
    for p in [str(out / "trajectory.nc"), *paths]:
        console.print(f"  wrote {escape(p)}", highlight=False, soft_wrap=True)


def demo_cmd(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("out/demo"),
    overwrite: Annotated[bool, typer.Option(help=_OVERWRITE_HELP)] = False,
) -> None:
    """The current main job: a two-minute flight in 12 m/s wind, with its figure."""
    simulate_cmd(
        config=None, duration=120.0, alpha_deg=20.0, psi_deg=0.0, out=out, overwrite=overwrite
    )


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the commands of this module to the CLI."""
    app.command("simulate")(simulate_cmd)
    app.command("demo")(demo_cmd)
