"""``kitetow evaluate``, ``kitetow generalize``, ``kitetow distill`` and ``kitetow analyze``:
test episodes of a trained run (in its own wind or another), the generalization matrix, the
distilled table, and figures + report (logic in :mod:`kitetow.analysis`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, cast

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from kitetow.cli._errors import check_number, fail, printer

console = Console(stderr=True)

#: What ``analyze`` writes into its output folder (replaced only with ``--overwrite``).
REPORT_OUTPUTS = ("figures", "results.json", "report.md", "report.html")

_PROTOCOL_HELP = (
    "'random': random vehicle start, alpha0, psi0 and flow-time offset; "
    "'paper': the same but the flow always starts at time 0 (spec 4.1)"
)


def evaluate_cmd(
    run: Annotated[
        Path, typer.Argument(help="run directory (made by kitetow train or kitetow deeprl train)")
    ],
    policy: Annotated[
        list[str] | None,
        typer.Option(
            "--policy",
            "-p",
            help="learned | distilled | mixed | random | fixed | FILE (distilled table "
            ".toml/.csv or Q table .npy/.npz/.csv); repeat for several (default: learned)",
        ),
    ] = None,
    episodes: Annotated[
        int | None,
        typer.Option(
            help="test episodes (default evaluate.episodes, 166; a pumping run: 1, more are "
            "seeds --seed, --seed + 1, ...) [-]"
        ),
    ] = None,
    length: Annotated[
        float | None, typer.Option(help="test episode length (default evaluate.duration) [s]")
    ] = None,
    protocol: Annotated[str, typer.Option(help=_PROTOCOL_HELP)] = "random",
    seed: Annotated[
        int | None, typer.Option(help="seed of the test episodes (default run seed + 1)")
    ] = None,
    switch_time: Annotated[
        float | None, typer.Option(help="mixed policy: learned before this time [s]")
    ] = None,
    every: Annotated[int, typer.Option(help="trajectory sampling interval [decisions]")] = 2,
    method: Annotated[
        str, typer.Option(help="fit of the distilled table if none exists: linear | mean | mode")
    ] = "linear",
    wind: Annotated[
        str | None,
        typer.Option(
            help="fly in another wind: a kind with its defaults (constant, linear, log, "
            "lognoise, ...) or a TOML file with a [wind] table (e.g. another run's config.toml); "
            "needs --out"
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            help="folder of the evaluation in --wind (never RUN/eval; needed with --wind)"
        ),
    ] = None,
    model: Annotated[
        str | None,
        typer.Option(
            help="deep-RL run: the model 'learned' flies, final | best (the best validated "
            "one; default the run's deeprl.select)"
        ),
    ] = None,
    stochastic: Annotated[
        bool | None,
        typer.Option(
            "--stochastic/--deterministic",
            help="deep-RL run (PPO): draw the model's actions from its distribution, or take "
            "the most likely (default the run's deeprl.stochastic)",
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="show progress bars")] = True,
) -> None:
    """Greedy rollouts of a trained run on test episodes; writes RUN/eval/POLICY.nc.

    Every policy sees the same test episodes (same seed). In a deep-RL run, 'learned' is its
    model on those episodes (its most likely actions, or with --stochastic draws from a stream
    per episode); 'mixed' needs a Q table. Per episode: distance along x, path
    length, crash flag and time, mean traction power; per decision the observation and action;
    a decimated trajectory. With --wind W --out DIR the same test episodes are flown in the
    wind W and written to DIR (with DIR/wind.json, the run and the wind). Ctrl-C stops (files
    already written are kept).
    """
    from kitetow.analysis.evaluation import EvalSettings, evaluate_run
    from kitetow.analysis.reproduce import Reporter
    from kitetow.rl.evaluate import summary
    from kitetow.runs import load_run_config

    cfg = load_run_config(run)
    if model is not None:
        from kitetow.config.deeprl import MODEL_CHOICES

        if cfg.deeprl is None:
            fail(f"--model {model}: only for deep-RL runs ({run} is a SARSA run)")
        if model not in MODEL_CHOICES:
            fail(f"--model {model!r}: valid: {', '.join(MODEL_CHOICES)}")
    if stochastic is not None:
        from kitetow.config.deeprl import stochastic_refusal

        flag = "--stochastic" if stochastic else "--deterministic"
        if cfg.deeprl is None:
            fail(f"{flag}: only for deep-RL runs ({run} is a SARSA run, its policy is greedy)")
        why = stochastic_refusal(cfg.deeprl.algo) if stochastic else None
        if why is not None:
            fail(f"{flag}: {why}")
    if cfg.deeprl is not None and cfg.deeprl.task == "pump":
        test_wind = _test_wind(run, cfg, wind, out)
        _evaluate_pump_deep(run, policy, episodes, length, seed, model, test_wind, out, stochastic)
        return
    if protocol not in ("random", "paper"):
        fail(f"--protocol {protocol!r}: valid: random, paper")
    if method not in ("linear", "mean", "mode"):
        fail(f"--method {method!r}: valid: linear, mean, mode")
    names = policy or ["learned"]
    rep = Reporter(progress, printer(console))
    settings = EvalSettings.from_config(
        cfg,
        episodes,
        length,
        seed,
        cast(Any, protocol),
        every,
        switch_time,
    )
    test_wind = _test_wind(run, cfg, wind, out)
    console.print(
        "loading the evaluation kernels (compiled on the first run after an install, ~15 s) ..."
    )
    try:
        with rep.bars() as factory:
            evals = evaluate_run(
                run, names, settings, fit_method=cast(Any, method), progress_factory=factory,
                log=printer(console), source="--policy", test_wind=test_wind, eval_dir=out,
                deep_model=model, deep_stochastic=stochastic,
            )  # fmt: skip
    except KeyboardInterrupt:
        console.print("interrupted", style="yellow")
        raise typer.Exit(130) from None
    where = "" if test_wind is None else f" in wind {test_wind.name}"
    tab = Table(title=f"{settings.episodes} test episodes of {settings.duration:g} s{where}")
    for col in ("policy", "median [m]", "mean [m]", "Q1-Q3 [m]", "crashes", "power [W]"):
        tab.add_column(escape(col))
    for name, ds in evals.items():
        s = summary(ds)
        tab.add_row(
            name, f"{s['distance_median_m']:.0f}", f"{s['distance_mean_m']:.0f}",
            f"{s['distance_q1_m']:.0f}-{s['distance_q3_m']:.0f}",
            f"{s['crashes']}/{s['episodes']}", f"{s['mean_power_W']:.0f}",
        )  # fmt: skip
    Console().print(tab)
    folder = run / "eval" if out is None else out
    console.print(f"files: {folder}", markup=False, highlight=False, soft_wrap=True)


def _test_wind(run: Path, cfg: Any, wind: str | None, out: Path | None) -> Any:
    """The ``--wind`` of an evaluation in another wind (checked with its ``--out`` folder
    before any work), or None."""
    from kitetow.analysis.evaluation import check_eval_dir
    from kitetow.config.wind_spec import WindSpec

    if wind is None:
        if out is not None:
            fail(f"--out {out}: only with --wind (the run's own evaluation is written to RUN)")
        return None
    test_wind = WindSpec.parse(wind, "--wind")
    test_wind.config_for(cfg)  # the table is checked before the --out folder
    if out is None:
        fail(
            f"--wind {wind}: give --out DIR for the evaluation in another wind "
            f"({run} holds the run's own)"
        )
    check_eval_dir(run, out, test_wind, "--out")
    return test_wind


def _evaluate_pump_deep(
    run: Path, policy: list[str] | None, episodes: int | None, length: float | None,
    seed: int | None, model: str | None, test_wind: Any, out: Path | None,
    stochastic: bool | None = None,
) -> None:  # fmt: skip
    """A deep-RL run of the pumping task: the evaluation episode of ``kitetow pump evaluate``
    (with --episodes N, the N episodes of seeds --seed .. --seed + N - 1)."""
    from kitetow.analysis.pump import DEEP_RESULTS_FILE, evaluate_pump_deep

    if policy not in (None, ["learned"]):
        fail(f"--policy {' '.join(policy or [])}: a pumping deep-RL run evaluates 'learned' only")
    if episodes is not None:
        check_number("--episodes", episodes, ge=1)
    if length is not None:
        check_number("--length", length, gt=0)
    what = "the evaluation episode" if episodes in (None, 1) else f"{episodes} evaluation episodes"
    console.print(f"flying {what} (kernels load, ~15 s) ...")
    dest = run if out is None else out
    evaluate_pump_deep(run, seed=0 if seed is None else seed, duration=length,
                       log=printer(console), model=model, test_wind=test_wind,
                       out_dir=out, stochastic=stochastic,
                       episodes=1 if episodes is None else episodes)  # fmt: skip
    console.print(f"results: {dest / DEEP_RESULTS_FILE}", markup=False, highlight=False)


def distill_cmd(
    run: Annotated[Path, typer.Argument(help="run directory with eval/learned.nc")],
    method: Annotated[str, typer.Option(help="linear | mean | mode")] = "linear",
    alpha: Annotated[
        str, typer.Option(help="'max': steer alpha to its highest value; 'hold': keep it")
    ] = "max",
    t_min: Annotated[float, typer.Option(help="fit on decisions at t >= this [s]")] = 100.0,
) -> None:
    """Fit the distilled table to the learned policy's visits and print it as instructions.

    Writes RUN/distilled.toml and RUN/distilled.csv (run `kitetow evaluate RUN` first).
    """
    from kitetow.analysis.evaluation import eval_path, fit_from_evaluation, save_distilled
    from kitetow.rl.evaluate import load_evaluation

    if method not in ("linear", "mean", "mode"):
        fail(f"--method {method!r}: valid: linear, mean, mode")
    if alpha not in ("max", "hold"):
        fail(f"--alpha {alpha!r}: valid: max, hold")
    check_number("--t-min", t_min, ge=0, unit="s")
    ds = load_evaluation(eval_path(run, "learned"))
    table = fit_from_evaluation(
        ds, method=cast(Any, method), t_min=t_min, alpha_rule=cast(Any, alpha)
    )
    paths = save_distilled(run, table)
    Console().print("\n".join(table.instructions()))
    console.print(f"wrote {paths[0]} and {paths[1]}", markup=False, highlight=False, soft_wrap=True)


def analyze_cmd(
    run: Annotated[Path, typer.Argument(help="run directory (made by kitetow train)")],
    out: Annotated[Path | None, typer.Option(help="output folder (default RUN/report)")] = None,
    episodes: Annotated[int | None, typer.Option(help="test episodes per policy [-]")] = None,
    length: Annotated[float | None, typer.Option(help="test episode length [s]")] = None,
    protocol: Annotated[str, typer.Option(help=_PROTOCOL_HELP)] = "random",
    progress: Annotated[bool, typer.Option(help="show progress bars")] = True,
    animation: Annotated[
        bool, typer.Option(help="write figures/flight.gif, an animation of one test flight")
    ] = True,
    overwrite: Annotated[
        bool, typer.Option(help="replace the figures and report of an earlier analysis in OUT")
    ] = False,
) -> None:
    """Evaluate learned, distilled, mixed, fixed and random policies; figures and report."""
    from kitetow.analysis.evaluation import EvalSettings
    from kitetow.analysis.reproduce import analyze
    from kitetow.runs import check_output_dir, created_dir, load_run_config

    cfg = load_run_config(run)
    if cfg.deeprl is not None and cfg.deeprl.task == "pump":
        fail(f"{run}: a deep-RL run of the pumping task; evaluate it with kitetow deeprl evaluate")
    if protocol not in ("random", "paper"):
        fail(f"--protocol {protocol!r}: valid: random, paper")
    dest = out if out is not None else run / "report"
    EvalSettings.from_config(load_run_config(run), episodes, length, None, cast(Any, protocol))
    check_output_dir(dest, "--out", own=REPORT_OUTPUTS, overwrite=overwrite)
    try:
        with created_dir(dest):
            analyze(run, dest, episodes=episodes, duration=length, protocol=cast(Any, protocol),
                    progress=progress, log=printer(console), animation=animation)  # fmt: skip
    except KeyboardInterrupt:
        console.print("interrupted", style="yellow")
        raise typer.Exit(130) from None


def generalize_cmd(
    runs: Annotated[
        list[Path], typer.Argument(help="run directories (kitetow train or kitetow deeprl train)")
    ],
    wind: Annotated[
        list[str],
        typer.Option(
            "--wind",
            "-w",
            help="a test wind: a kind with its defaults (constant, linear, log, lognoise, ...) "
            "or a TOML file with a [wind] table (e.g. a run's config.toml); repeat for several",
        ),
    ],
    out: Annotated[Path, typer.Option(help="output folder (new, or an earlier matrix)")],
    policy: Annotated[
        str, typer.Option("--policy", "-p", help="learned | distilled | mixed | random | fixed")
    ] = "learned",
    episodes: Annotated[
        int | None, typer.Option(help="test episodes (default each run's evaluate.episodes) [-]")
    ] = None,
    length: Annotated[
        float | None, typer.Option(help="test episode length (default evaluate.duration) [s]")
    ] = None,
    protocol: Annotated[str, typer.Option(help=_PROTOCOL_HELP)] = "random",
    seed: Annotated[
        int | None,
        typer.Option(help="seed of the test episodes (default each run's seed + 1)"),
    ] = None,
    progress: Annotated[bool, typer.Option(help="show progress bars")] = True,
) -> None:
    """Every run's policy in every wind: OUT/generalization.csv/.md and a heat map.

    Each (run, wind) cell flies the run's test episodes (same seed in every wind) and is
    stored in OUT/cells/RUN/WIND; the same command continues an interrupted matrix (cells
    already evaluated are reused). Ctrl-C stops; a cell whose wind cannot be built has no
    result and names the wind and the reason (exit code 2 after the table is written).
    """
    from kitetow.analysis.generalize import generalization_matrix, plan_matrix
    from kitetow.config.wind_spec import WindSpec

    if protocol not in ("random", "paper"):
        fail(f"--protocol {protocol!r}: valid: random, paper")
    if episodes is not None:
        check_number("--episodes", episodes, ge=1)
    if length is not None:
        check_number("--length", length, gt=0, unit="s")
    if seed is not None:
        check_number("--seed", seed, ge=0)
    specs = [WindSpec.parse(w, "--wind") for w in wind]
    kw: dict[str, Any] = {
        "policy": policy, "episodes": episodes, "duration": length, "seed": seed,
        "protocol": cast(Any, protocol),
    }  # fmt: skip
    cells = plan_matrix(runs, specs, out, **kw)  # every check before the first kernel
    console.print(
        f"{len(cells)} cells ({len(runs)} runs x {len(specs)} winds); loading the evaluation "
        "kernels (compiled on the first run after an install, ~15 s) ..."
    )
    try:
        res = generalization_matrix(runs, specs, out, progress=progress, log=printer(console),
                                    **kw)  # fmt: skip
    except KeyboardInterrupt:
        console.print(
            "interrupted: the cells evaluated so far are kept; the same command continues",
            style="yellow",
        )
        raise typer.Exit(130) from None
    tab = Table(title=f"policy {policy} in other winds")
    for col in ("run", "test wind", "median [m]", "Q1-Q3 [m]", "crashes", "height [m]"):
        tab.add_column(escape(col))
    for r in res.rows:
        if r["error"]:
            tab.add_row(r["train_run"], r["test_wind"], "-", "-", "-", "-")
            continue
        tab.add_row(
            r["train_run"], r["test_wind"], f"{r['distance_median_m']:.0f}",
            f"{r['distance_q1_m']:.0f}-{r['distance_q3_m']:.0f}",
            f"{r['crashes']}/{r['episodes']}", f"{r['mean_height_m']:.1f}",
        )  # fmt: skip
    Console().print(tab)
    console.print(
        f"table: {res.files['csv']}, {res.files['markdown']}; figure: {res.files['figure']}",
        markup=False, highlight=False, soft_wrap=True,
    )  # fmt: skip
    if res.failed:
        first = res.failed[0]
        fail(
            f"{len(res.failed)} of {len(res.rows)} cells have no result; "
            f"{first['train_run']} in {first['error']}"
        )


def register(app: typer.Typer, wind_app: typer.Typer) -> None:
    """Add ``evaluate``, ``generalize``, ``distill`` and ``analyze`` to the CLI."""
    app.command("evaluate")(evaluate_cmd)
    app.command("generalize")(generalize_cmd)
    app.command("distill")(distill_cmd)
    app.command("analyze")(analyze_cmd)
