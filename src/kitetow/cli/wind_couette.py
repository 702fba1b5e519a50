"""``kitetow wind couette``: generate (or fetch from the cache) a turbulent Couette wind field.

All the work is in :mod:`kitetow.wind.couette`; this module only parses options.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add the ``couette`` command to ``kitetow wind``."""
    del app  # only a wind subcommand

    @wind_app.command("couette")
    def couette(
        preset: Annotated[
            str, typer.Option("--preset", help="starting parameter set: quick | default")
        ] = "quick",
        re: Annotated[
            float | None, typer.Option("--re", help="Reynolds number U_W delta/(2 nu)")
        ] = None,
        nx: Annotated[int | None, typer.Option("--nx", help="Fourier modes in x")] = None,
        ny: Annotated[int | None, typer.Option("--ny", help="Fourier modes in y")] = None,
        nz: Annotated[int | None, typer.Option("--nz", help="Chebyshev modes in z")] = None,
        sgs: Annotated[
            float | None, typer.Option("--sgs", help="Smagorinsky constant (0 = DNS)")
        ] = None,
        duration: Annotated[
            float | None, typer.Option("--duration", help="record length [s]")
        ] = None,
        seed: Annotated[
            int | None, typer.Option("--seed", help="seed of the initial disturbance")
        ] = None,
        set_: Annotated[
            list[str] | None,
            typer.Option(
                "--set", help="any CouetteParams field, KEY=VALUE (repeatable), e.g. out_nz=21"
            ),
        ] = None,
        out: Annotated[
            Path | None, typer.Option("--out", help="output file (default: the cache)")
        ] = None,
        nprocs: Annotated[
            int, typer.Option("--np", min=1, help="MPI ranks (runs mpirun when > 1)")
        ] = 1,
        resume: Annotated[
            bool, typer.Option("--resume/--no-resume", help="continue a killed run")
        ] = True,
        progress: Annotated[
            bool, typer.Option("--progress/--no-progress", help="progress bar")
        ] = True,
        show: Annotated[
            bool, typer.Option("--show-params", help="print the parameters and stop")
        ] = False,
        benchmark: Annotated[
            float | None,
            typer.Option(
                "--benchmark", help="only time SECONDS of stepping; print wall s per sim s"
            ),
        ] = None,
        stepper: Annotated[
            str,
            typer.Option(
                "--stepper",
                help="with --benchmark: batched (the generator's SBDF2 step) | dedalus "
                "(Dedalus's own per-subproblem loop)",
            ),
        ] = "batched",
    ) -> None:
        """Turbulent plane Couette flow (Dedalus 3): spin up, then record frames every 0.2 s."""
        from kitetow.cli._errors import check_number, fail
        from kitetow.wind import couette as cw

        overrides: dict[str, object] = {
            k: v
            for k, v in {
                "Re": re,
                "nx": nx,
                "ny": ny,
                "nz": nz,
                "sgs_coefficient": sgs,
                "record_duration": duration,
                "seed": seed,
            }.items()
            if v is not None
        }
        overrides.update(cw.parse_assignments(set_ or []))
        params = cw.couette_params(preset, **overrides)
        if show:
            typer.echo(params.model_dump_json(indent=2))
            return
        if benchmark is not None:
            if overrides:
                fail("--benchmark times a preset; drop the other options")
            check_number("--benchmark", benchmark, gt=0, unit="s")
            if stepper not in cw.STEPPERS:
                fail(f"--stepper {stepper!r}: expected {' or '.join(cw.STEPPERS)}")
            batched = stepper == cw.STEPPERS[0]
            if nprocs > 1:
                cost = cw.launch_benchmark(preset, benchmark, nprocs, batched=batched)
            else:
                cost = cw.benchmark_generation(preset, benchmark, batched=batched)
            typer.echo(cw.benchmark_line(preset, stepper, cost, nprocs))
            return
        if stepper != cw.STEPPERS[0]:
            fail("--stepper only applies to --benchmark (a generation uses the batched step)")
        if nprocs > 1:
            path = cw.launch_mpi(params, nprocs, out, progress=progress, resume=resume)
        else:
            path = cw.generate_couette(params, out, progress=progress, resume=resume)
        typer.echo(str(path))
