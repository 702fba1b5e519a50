"""The one-command reproduction: wind -> train -> evaluate -> distil -> mixed -> figures -> report.

:func:`reproduce` runs the whole paper pipeline at a named scale (:data:`SCALES`) into one
output folder::

    <out>/config.toml        the configuration used (also in run/config.toml)
    <out>/run/               the training run directory (kitetow.runs), with eval/ and distilled.*
    <out>/figures/*.png|pdf  the figures (kitetow.analysis.figures)
    <out>/figures/flight.gif an animation of one test flight (kitetow.analysis.animation)
    <out>/results.json       every number of the report, the timings and the settings
    <out>/report.md, report.html

Re-running the same command continues an interrupted run: training resumes from its last
checkpoint and finished evaluations are reused (each step checks that its inputs are the same).

Scales (all with the paper's physics, observations, reward and SARSA schedules):

* ``quick`` (the README's main command; about 3-5 min on 2 idle cores after installation):
  about 4 min of training on 2 cores, 350 s episodes with random initial alpha and psi (the
  paper text: "random control angles are chosen"; the paper run itself started at alpha = 20
  deg, psi = 0), by default in the spec's linear shear (``linear``: u = 8 + 0.14 z m/s, 9.4 /
  11.5 / 15 m/s at 10 / 25 / 50 m, close to the mean of the default Couette flow above the
  near-ground layer; no generation needed). In a wind the batch kernel vectorises (linear,
  constant) that is 3e7 decisions with 32 environments sharing one Q table (16 per core); in
  any other wind (lognoise, synthetic, couette) 6e6 decisions with 2 environments. The
  learning-rate visit scale n0 and the epsilon schedule are scaled to the budget. The learned
  policy is the best greedy snapshot (every 5% of the budget from 50% on, and the final
  table) on 20 validation episodes, the best 3 flown again on 50 more (see
  :mod:`kitetow.analysis.evaluation`); 50 test episodes of 600 s for each policy.
  docs/results.md compares the winds: in a constant wind nothing rewards height and the
  paper's distilled rule fails; in the sheared winds it flies in most seeds.
* ``paper``: the paper's budget and settings (6e8 decisions, one environment, alpha0 = 20 deg,
  psi0 = 0, 350 s episodes; 166 x 600 s test episodes with the flow from its start), Couette wind
  by default. 6-17 h of computing (the Couette flow: about 25 min more); in the linear wind
  with ``--n-envs 32`` about 1 h.
* ``smoke``: a tiny test scale (2e4 decisions; 4e4 with 32 environments in the linear wind;
  20 s episodes, 4 x 60 s test episodes) that runs every step in about a minute; the kite does
  not learn to fly.
"""

from __future__ import annotations

import json
import math
import shlex
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr
from rich.markup import escape

from kitetow.config import Config, dump_config, load_config, parse_config
from kitetow.constants import DEG

#: Length of the animated flight [s] (from the start of the flight figure's window).
ANIMATION_S = 20.0

WindChoice = Literal["constant", "linear", "lognoise", "synthetic", "couette"]
WIND_CHOICES: tuple[str, ...] = ("constant", "linear", "lognoise", "synthetic", "couette")
#: The paper's training budget [decisions] and learning-rate visit scale n0 [-] (spec 3.5).
PAPER_BUDGET = 600_000_000
PAPER_LR_N0 = 1e4
POLICY_ORDER: tuple[str, ...] = ("learned", "distilled", "mixed", "fixed", "random")


@dataclass(frozen=True)
class Scale:
    """Budgets and settings of one reproduction scale; the defaults are the paper's.

    Attributes
    ----------
    name
        Scale name.
    budget
        Training decisions N [-].
    n_envs
        Environments in lockstep sharing one Q table (1 = the paper's algorithm) [-].
    train_duration
        Training episode length [s].
    random_init
        Random initial alpha and psi in training (else alpha0 = 20 deg, psi0 = 0).
    lr_n0_scaled
        Scale the visit scale n0 of the learning rate eta(n) = eta0 / (1 + (n / n0)^p) with the
        budget, n0 = 1e4 N / 6e8 (the paper's n0 and N), as the epsilon schedule's eps_c and t_b
        are: the visits of a pair grow in proportion to the budget, so eta then follows the
        paper's path over the fraction of training done. Else n0 = 1e4 whatever the budget.
    eval_episodes
        Test episodes per policy [-].
    eval_duration
        Test episode length [s].
    protocol
        ``"random"`` flow-time offsets or ``"paper"`` (flow from its start).
    wind
        Default wind.
    couette_preset, synthetic_preset
        Presets of the generated winds.
    every
        Trajectory sampling interval [decisions].
    checkpoint_every_episodes
        Episodes between training checkpoints [-].
    select_snapshots
        Save the Q table every ``snapshot_every`` of the budget from 50% on and use as the
        learned policy the snapshot (or final table) with the fewest crashes on validation
        episodes (:func:`kitetow.analysis.evaluation.select_snapshot`).
    snapshot_every
        Interval between snapshots, as a fraction of the budget [-].
    validation_episodes
        Validation episodes per snapshot [-].
    finalists
        The snapshots with the fewest validation crashes that are flown again on
        ``finalist_episodes`` further episodes (another seed) before one is chosen; 0 = choose
        on the first validation alone [-].
    finalist_episodes
        Episodes of the second validation round [-].
    vector_budget, vector_n_envs
        Budget [-] and environments [-] that replace ``budget`` and ``n_envs`` when the wind is
        one the batch kernel fuses into its vectorised step (:data:`kitetow.wind.
        VECTORISABLE_KINDS`: constant, linear), about 4x faster per core than the scalar
        kernel; ``None`` keeps
        ``budget`` and ``n_envs`` for every wind. A scale is then a time budget rather than a
        decision count: quick trains for about 3-5 minutes on 2 idle cores in any wind.
    """

    name: str
    budget: int = PAPER_BUDGET
    n_envs: int = 1
    train_duration: float = 350.0
    random_init: bool = False
    lr_n0_scaled: bool = False
    eval_episodes: int = 166
    eval_duration: float = 600.0
    protocol: Literal["random", "paper"] = "paper"
    wind: WindChoice = "couette"
    couette_preset: str = "default"
    synthetic_preset: str = "default"
    every: int = 2
    checkpoint_every_episodes: int = 10_000
    select_snapshots: bool = False
    snapshot_every: float = 0.05
    validation_episodes: int = 20
    finalists: int = 0
    finalist_episodes: int = 0
    vector_budget: int | None = None
    vector_n_envs: int | None = None

    def for_wind(self, kind: str, n_envs: int | None = None) -> Scale:
        """This scale for a wind of ``kind`` (the ``[wind] kind`` of the config), with the
        number of environments replaced by ``n_envs`` if given."""
        # imported here: importing this module should not load numba and the kernels
        from kitetow.wind import VECTORISABLE_KINDS

        sc = self
        if kind in VECTORISABLE_KINDS and self.vector_budget is not None:
            sc = replace(sc, budget=self.vector_budget, n_envs=self.vector_n_envs or self.n_envs)
        if n_envs is not None:
            if n_envs < 1:
                raise ReproduceError(f"--n-envs {n_envs}: expected an integer >= 1")
            sc = replace(sc, n_envs=int(n_envs))
        return sc


# The defaults of Scale are the paper's settings; quick changes the budgets, the wind and the
# test protocol; smoke is quick with tiny budgets.
_QUICK = Scale(
    name="quick",
    budget=6_000_000,
    n_envs=2,
    random_init=True,
    lr_n0_scaled=True,
    eval_episodes=50,
    protocol="random",
    wind="linear",
    couette_preset="quick",
    synthetic_preset="small",
    checkpoint_every_episodes=2000,
    select_snapshots=True,
    validation_episodes=20,
    finalists=3,
    finalist_episodes=50,
    vector_budget=30_000_000,
    vector_n_envs=32,
)
SCALES: dict[str, Scale] = {
    "smoke": replace(
        _QUICK,
        name="smoke",
        budget=20_000,
        train_duration=20.0,
        eval_episodes=4,
        eval_duration=60.0,
        checkpoint_every_episodes=500,
        validation_episodes=2,
        finalist_episodes=2,
        vector_budget=40_000,
    ),
    "quick": _QUICK,
    "paper": Scale(name="paper"),
}


class ReproduceError(RuntimeError):
    """A step of the pipeline cannot run (missing extra, inconsistent output folder)."""


# ----------------------------------------------------------------------------- configuration
def wind_section(choice: str, scale: Scale, progress: bool = True) -> dict[str, Any]:
    """The ``[wind]`` section for ``choice``; generated winds are made (or found in the cache)."""
    if choice == "constant":
        return {"kind": "constant", "velocity": [12.0, 0.0, 0.0]}
    if choice == "linear":
        return {"kind": "linear"}
    if choice == "lognoise":
        return {"kind": "lognoise"}
    if choice == "synthetic":
        from kitetow.config.wind import SyntheticParams

        params = SyntheticParams.preset(scale.synthetic_preset)
        return {"kind": "synthetic", "params": params.model_dump(mode="json"),
                "random_time_offset": scale.protocol == "random"}  # fmt: skip
    if choice == "couette":
        path = couette_file(scale.couette_preset, progress)
        return {"kind": "gridded", "path": str(path),
                "random_time_offset": scale.protocol == "random"}  # fmt: skip
    raise ReproduceError(f"--wind {choice!r}: valid: {', '.join(WIND_CHOICES)}")


def couette_file(preset: str, progress: bool = True) -> Path:
    """The Couette flow of ``preset``: from the cache, or generated on 2 MPI ranks (Dedalus)."""
    import importlib.util
    import shutil

    from kitetow.wind import couette
    from kitetow.wind.cache import cached_path

    params = couette.couette_params(preset)
    target = cached_path(couette.KIND, params.to_dict())
    if target.exists():
        return target
    if importlib.util.find_spec("dedalus") is None:
        raise ReproduceError(
            f"--wind couette: no cached flow ({target}) and {couette.INSTALL_HINT}"
        )
    if shutil.which("mpirun") or shutil.which("mpiexec"):
        return couette.launch_mpi(params, 2, progress=progress)
    return couette.generate_couette(params, progress=progress)


def scale_config(scale: Scale, wind: dict[str, Any], seed: int = 0) -> Config:
    """The configuration of a reproduction: the paper's defaults with the scale's budgets."""
    data = Config().model_dump(mode="json")
    data["seed"] = int(seed)
    data["wind"] = wind
    data["episode"]["duration"] = scale.train_duration
    if scale.random_init:
        data["initial"]["alpha0_deg"] = "random"
        data["initial"]["psi0_deg"] = "random"
    data["train"]["budget_decisions"] = scale.budget
    if scale.lr_n0_scaled:
        data["sarsa"]["lr_n0"] = PAPER_LR_N0 * scale.budget / PAPER_BUDGET
    data["train"]["n_envs"] = scale.n_envs
    data["train"]["checkpoint_every_episodes"] = scale.checkpoint_every_episodes
    data["train"]["chunk_episodes"] = 500
    # chunks end between snapshots (snapshot selection saves the Q table between chunks)
    data["train"]["chunk_decisions"] = min(
        50_000, max(int(scale.budget * scale.snapshot_every) // 2, 1000)
    )
    data["evaluate"]["episodes"] = scale.eval_episodes
    data["evaluate"]["duration"] = scale.eval_duration
    return parse_config(data, source=f"reproduce scale {scale.name!r}")


# ----------------------------------------------------------------------------- progress
class _Reporter:
    """Step messages and rich progress bars (or plain lines when ``progress`` is off)."""

    def __init__(self, progress: bool, log: Callable[[str], None] | None) -> None:
        self.progress = progress
        self._log = log
        self.timings: dict[str, float] = {}

    def say(self, msg: str) -> None:
        if self._log is not None:
            self._log(msg)

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        self.say(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = time.perf_counter() - t0

    @contextmanager
    def bars(self) -> Iterator[Callable[[str], Callable[[int, int], None]]]:
        """A factory of per-policy progress callbacks."""
        if not self.progress:
            yield lambda _name: lambda _d, _t: None
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        with Progress(
            TextColumn("[bold]evaluate {task.description}"), BarColumn(),
            MofNCompleteColumn(), TextColumn("episodes"), TimeElapsedColumn(),
        ) as bar:  # fmt: skip
            tasks: dict[str, Any] = {}

            def factory(name: str) -> Callable[[int, int], None]:
                def cb(done: int, total: int) -> None:
                    if name not in tasks:
                        tasks[name] = bar.add_task(escape(name), total=total)
                    bar.update(tasks[name], completed=done)

                return cb

            yield factory


# ----------------------------------------------------------------------------- pipeline
def reproduce(
    out: str | Path,
    scale: str = "quick",
    wind: str | None = None,
    *,
    seed: int = 0,
    n_envs: int | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    animation: bool = True,
    flight_dt: float | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run the whole pipeline into ``out`` and return the results (also ``results.json``).

    ``n_envs`` replaces the scale's number of environments sharing the Q table (for example
    32 to run the paper's budget in a wind the batch kernel vectorises, about 6x faster than
    the paper's single environment on 2 cores).
    ``animation`` writes ``figures/flight.gif``; ``flight_dt`` is the sampling interval [s] of
    the re-flown test episode behind the flight figures and the animation
    (:func:`kitetow.rl.evaluate.flight_episode`; default 0.025 s).

    Every argument is checked before anything is computed or written. ``out`` is new, empty,
    or an earlier reproduction with the same settings (which is continued); a folder holding
    other files is refused unless ``overwrite``.

    Raises
    ------
    ReproduceError
        Unknown scale or wind, a missing optional extra, or an output folder holding a
        reproduction with other settings.
    KeyboardInterrupt
        Ctrl-C during an evaluation (the files written so far are kept; re-run to continue).
    """
    from kitetow.runs import check_output_dir, create_run, train_run

    if scale not in SCALES:
        raise ReproduceError(f"--scale {scale!r}: valid: {', '.join(SCALES)}")
    sc = SCALES[scale]
    choice = wind or sc.wind
    if choice not in WIND_CHOICES:
        raise ReproduceError(f"--wind {choice!r}: valid: {', '.join(WIND_CHOICES)}")
    if seed < 0:
        raise ReproduceError(f"--seed {seed}: expected an integer >= 0")
    if n_envs is not None and n_envs < 1:
        raise ReproduceError(f"--n-envs {n_envs}: expected an integer >= 1")
    if flight_dt is not None and not (math.isfinite(flight_dt) and flight_dt > 0):
        raise ReproduceError(f"--flight-dt {flight_dt}: expected a finite number > 0 [s]")
    out = Path(out)
    if not (out / "config.toml").is_file():  # not an earlier reproduction: new or empty
        check_output_dir(out, "--out", overwrite=overwrite)
    rep = _Reporter(progress, log)
    t_start = time.perf_counter()
    with rep.step(f"wind: {choice}"):
        wind_sec = wind_section(choice, sc, progress)
        sc = sc.for_wind(wind_sec["kind"], n_envs)
        cfg = scale_config(sc, wind_sec, seed)
        from kitetow.wind import make_wind

        source = make_wind(cfg.wind)
    run_dir = out / "run"
    cfg_path = out / "config.toml"
    if cfg_path.exists() and dump_config(load_config(cfg_path)) != dump_config(cfg):
        raise ReproduceError(
            f"{out}: holds a reproduction with other settings ({cfg_path}); use another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    dump_config(cfg, cfg_path)
    with rep.step(f"train: {sc.budget:.3g} decisions, {sc.n_envs} environment(s)"):
        status_path = run_dir / "status.json"
        done = status_path.exists() and (
            json.loads(status_path.read_text()).get("status") == "complete"
        )
        if not done:
            resume = (run_dir / "checkpoint.npz").exists()
            command = reproduce_command(out, scale, wind, seed, n_envs)
            if not resume and not (run_dir / "config.toml").exists():
                create_run(cfg, run_dir, command=command)
            if progress:
                rep.say(
                    "loading the kernels (compiled on the first run after an install, ~30 s) ..."
                )
            trainer = None
            if sc.select_snapshots:
                from kitetow.analysis.evaluation import SNAPSHOT_DIR, SnapshotTrainer

                trainer = SnapshotTrainer(
                    cfg,
                    source,
                    run_dir / SNAPSHOT_DIR,
                    sc.budget // 2,
                    max(round(sc.budget * sc.snapshot_every), 1),
                )
            res = train_run(
                run_dir, resume=resume, progress=progress, trainer=trainer, wind=source,
                log=rep.say, resume_command=shlex.join(command),
            )  # fmt: skip
            if res.status != "complete":
                return {"status": res.status, "run_dir": str(run_dir)}
    if sc.select_snapshots:
        from kitetow.analysis.evaluation import (
            SELECTED_Q,
            SELECTION_JSON,
            EvalSettings,
            select_snapshot,
        )

        # seeds: test episodes seed + 1, validation seed + 2, second round seed + 3
        val = EvalSettings.from_config(
            cfg, sc.validation_episodes, sc.eval_duration, cfg.seed + 2, sc.protocol, 8
        )
        final_val = EvalSettings.from_config(
            cfg, sc.finalist_episodes, sc.eval_duration, cfg.seed + 3, sc.protocol, 8
        )
        sel_json = run_dir / SELECTION_JSON
        if (run_dir / SELECTED_Q).exists() and sel_json.exists():
            selection = json.loads(sel_json.read_text())
        else:
            with rep.step(
                f"select: greedy snapshots on {val.episodes} validation episodes"
            ), rep.bars() as factory:  # fmt: skip
                selection = select_snapshot(
                    run_dir,
                    val,
                    finalists=sc.finalists if sc.finalist_episodes else 0,
                    final_settings=final_val,
                    wind=source,
                    progress_factory=factory,
                    log=rep.say,
                )
    else:
        selection = None
    results = analyze(
        run_dir, out, protocol=sc.protocol, every=sc.every, wind=source, reporter=rep,
        extra={"scale": scale, "wind": choice, "scale_settings": asdict(sc),
               "selection": selection}, write=False, animation=animation, flight_dt=flight_dt,
    )  # fmt: skip
    results["timings_s"] = {k: round(v, 2) for k, v in rep.timings.items()}
    results["wall_time_s"] = round(time.perf_counter() - t_start, 1)
    write_outputs(results, out, rep)
    return results


def reproduce_command(
    out: str | Path, scale: str, wind: str | None, seed: int, n_envs: int | None = None
) -> list[str]:
    """The ``kitetow reproduce`` command line that makes (and continues) this reproduction."""
    cmd = ["kitetow", "reproduce", "--scale", scale, "--out", str(out)]
    if wind is not None:
        cmd += ["--wind", wind]
    if seed != 0:
        cmd += ["--seed", str(seed)]
    if n_envs is not None:
        cmd += ["--n-envs", str(n_envs)]
    return cmd


def _selection_spread(sel: dict[str, Any]) -> str:
    """One sentence on how much the snapshots differed on validation (the report's reading of
    whether the selection mattered)."""
    cands = sel.get("candidates", [])
    if not cands:
        return ""
    n = len(cands)
    clean = sum(1 for c in cands if c["crashes"] == 0)
    worst = max(c["crashes"] for c in cands)
    final = next((c for c in cands if c["snapshot"] == "final"), None)
    fin = f"; the final table crashed in {final['crashes']}" if final is not None else ""
    if clean == n:
        return f"Every candidate flew all {sel['validation_episodes']} validation episodes."
    return (
        f"{clean} of {n} candidates flew all {sel['validation_episodes']} validation episodes, "
        f"the worst crashed in {worst}{fin}."
    )


def _verdict(learned: dict[str, Any], base: float) -> str:
    """The report's verdict on the learned policy: it learned to fly when its mean distance is
    more than twice the best baseline's ``base`` [m], and flew every time with no crash."""
    if learned["distance_mean_m"] <= 2.0 * max(base, 1.0):
        return "**The kite did not learn to fly**: "
    if learned["crashes"] == 0:
        return "**The kite learned to fly**: "
    return (
        f"**The kite learned to fly, but not every time** ({learned['crashes']} of "
        f"{learned['episodes']} test episodes crashed): "
    )


def _wind_caveat(wind: str) -> str:
    """What the report says about comparing a run in ``wind`` with the paper's Couette flow."""
    if wind == "couette":
        return ""
    if wind == "constant":
        return (
            "This run's wind is constant: nothing rewards height, so the kite's height, attack "
            "angle and the occupancy are not expected to match, and the distances scale with "
            "the wind speed at kite height. "
        )
    return (
        f"This run's wind is '{wind}': sheared like the Couette flow near the ground but "
        "without its turbulent structures, so the height, attack angle and occupancy may "
        "differ, and the distances scale with the wind speed at kite height. "
    )


def write_outputs(results: dict[str, Any], out: Path, rep: Any = None) -> tuple[Path, Path]:
    """Write ``results.json``, ``report.md`` and ``report.html`` into ``out``."""
    from kitetow.analysis.report import write_report

    blocks = report_blocks(results, results.get("figures", {}), out)
    md, ht = write_report(blocks, out, "kitetow: reproduction of Orzan et al.")
    _write_json(out / "results.json", results)
    if rep is not None:
        rep.say(f"report: {md} and {ht}")
    return md, ht


def analyze(
    run_dir: str | Path,
    out: str | Path,
    *,
    episodes: int | None = None,
    duration: float | None = None,
    protocol: Literal["random", "paper"] = "random",
    every: int = 2,
    seed: int | None = None,
    wind: Any = None,
    reporter: Any = None,
    extra: dict[str, Any] | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    write: bool = True,
    animation: bool = True,
    flight_dt: float | None = None,
) -> dict[str, Any]:
    """Evaluate a trained run (learned, distilled, mixed, baselines), make the figures (and,
    with ``animation``, ``figures/flight.gif``; the flight is re-flown sampled every
    ``flight_dt`` seconds) and the report in ``out``; returns the results (also
    ``out/results.json``)."""
    from kitetow.analysis.evaluation import EvalSettings, evaluate_run
    from kitetow.runs import load_run_config

    rep = reporter if reporter is not None else _Reporter(progress, log)
    run_dir = Path(run_dir)
    out = Path(out)
    cfg = load_run_config(run_dir)
    settings = EvalSettings.from_config(cfg, episodes, duration, seed, protocol, every)
    if wind is None:
        from kitetow.wind import make_wind

        wind = make_wind(cfg.wind)
    with rep.step(
        f"evaluate: {settings.episodes} x {settings.duration:g} s test episodes per policy"
    ), rep.bars() as factory:  # fmt: skip
        evals = evaluate_run(
            run_dir, POLICY_ORDER, settings, wind=wind, progress_factory=factory, log=rep.say
        )
    with rep.step("analysis and figures"):
        results = _numbers(run_dir, cfg, evals, settings)
        results.update(extra or {})
        results["figures"] = make_figures(
            run_dir, out / "figures", cfg, evals, results, wind, animation=animation,
            flight_dt=flight_dt,
        )  # fmt: skip
    if write:
        write_outputs(results, out, rep)
    return results


# ----------------------------------------------------------------------------- numbers
def _numbers(
    run_dir: Path, cfg: Config, evals: dict[str, xr.Dataset], settings: Any
) -> dict[str, Any]:
    from kitetow.analysis.evaluation import TRANSIENT_S, load_run_distilled
    from kitetow.analysis.policy import policy_analysis
    from kitetow.rl.evaluate import summary
    from kitetow.runs import load_metrics

    metrics = load_metrics(run_dir)
    window = cfg.train.moving_average_episodes
    d = metrics["distance"]
    st_path = run_dir / "summary.json"
    train_summary = json.loads(st_path.read_text()) if st_path.exists() else {}
    tail = slice(-window, None)
    training = {
        "episodes": int(d.size),
        "decisions": int(metrics["length"].sum()) if d.size else 0,
        "budget": cfg.train.budget_decisions,
        "n_envs": cfg.train.n_envs,
        "episode_duration_s": cfg.episode.duration,
        "lr_n0": cfg.sarsa.lr_n0,
        "eps_c": cfg.sarsa.eps_c(cfg.train.budget_decisions),
        "eps_burn": cfg.sarsa.eps_burn(cfg.train.budget_decisions),
        "window": window,
        "final_mean_distance_m": float(np.mean(d[tail])) if d.size else math.nan,
        "final_crash_fraction": float(np.mean(metrics["crashed"][tail])) if d.size else math.nan,
        "wall_time_s": train_summary.get("wall_time_s"),
        "decisions_per_s": train_summary.get("decisions_per_s"),
    }
    learned = evals["learned"]
    table = load_run_distilled(run_dir)
    analysis = policy_analysis(learned, t_min=TRANSIENT_S)
    others = {
        name: {
            "correlation": policy_analysis(ds, t_min=TRANSIENT_S)["correlation"],
            "fraction_max_alpha": policy_analysis(ds, t_min=TRANSIENT_S)["fraction_max_alpha"],
        }
        for name, ds in evals.items()
        if name != "learned"
    }
    return {
        "run_dir": str(run_dir),
        "seed": cfg.seed,
        "settings": {
            "eval_episodes": settings.episodes,
            "eval_duration_s": settings.duration,
            "eval_seed": settings.seed,
            "protocol": settings.protocol,
            "switch_time_s": settings.switch_time,
            "transient_s": TRANSIENT_S,
        },
        "training": training,
        "evaluation": {name: summary(ds) for name, ds in evals.items()},
        "analysis": _str_keys(analysis),
        "analysis_other_policies": _str_keys(others),
        "flight": _flight_numbers(learned, TRANSIENT_S),
        "distilled": None
        if table is None
        else {
            "table": table.to_dict(),
            "instructions": table.instructions(),
        },
    }


def _flight_numbers(ds: xr.Dataset, t_min: float) -> dict[str, float]:
    t = ds["time"].values
    z = ds["kite_z"].values
    sel = np.isfinite(t) & (t >= t_min)
    drift = np.abs(ds["y_final"].values - ds["y0"].values)
    return {
        "height_periodic_mean_m": float(np.nanmean(np.where(sel, z, np.nan))) if sel.any() else math.nan,
        "height_periodic_p05_m": float(np.nanpercentile(z[sel], 5)) if sel.any() else math.nan,
        "height_periodic_p95_m": float(np.nanpercentile(z[sel], 95)) if sel.any() else math.nan,
        "y_drift_median_m": float(np.median(drift)),
    }  # fmt: skip


def _str_keys(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _str_keys(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_str_keys(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.floating | np.integer):
        return _str_keys(obj.item())
    return obj


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(_str_keys(data), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)


# ----------------------------------------------------------------------------- figures
def _best_episode(ds: xr.Dataset) -> int:
    """The median-distance episode among those that lasted longest (a typical flight)."""
    dur = ds["duration"].values
    d = ds["distance"].values
    cand = np.flatnonzero(dur >= dur.max() - 1e-6)
    order = cand[np.argsort(d[cand])]
    return int(order[len(order) // 2])


def make_figures(
    run_dir: Path,
    fig_dir: Path,
    cfg: Config,
    evals: dict[str, xr.Dataset],
    results: dict[str, Any],
    wind: Any,
    *,
    animation: bool = True,
    flight_dt: float | None = None,
) -> dict[str, str]:
    """Render and save every figure; returns name -> PNG path (``animation`` -> the GIF).

    The flight figures and the animation show one test episode of the learned policy flown
    again by the evaluation kernel with its trajectory sampled every ``flight_dt`` seconds
    (:func:`kitetow.rl.evaluate.flight_episode`): the same flight as in the evaluation."""
    from kitetow.analysis import figures as F
    from kitetow.analysis.evaluation import TRANSIENT_S, learned_q, load_run_distilled
    from kitetow.analysis.policy import Records, greedy_moves, lagged_visits
    from kitetow.analysis.report import PAPER
    from kitetow.analysis.wind import wind_profile_data
    from kitetow.runs import load_metrics

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, str] = {}

    def save(name: str, fig: Any) -> None:
        paths[name] = F.save_figure(fig, str(fig_dir / name))[0]

    metrics = load_metrics(run_dir)
    save("learning_curve", F.learning_curve_figure(
        metrics["distance"], cfg.train.moving_average_episodes,
        episode_duration=cfg.episode.duration,
        paper_plateau=PAPER["train_plateau_m"] * cfg.episode.duration / PAPER["train_episode_s"],
    ))  # fmt: skip
    learned = evals["learned"]
    ep = _best_episode(learned.isel(episode=slice(0, 10)))
    results["figure_episode"] = ep
    dur = float(learned["duration"].values[ep])
    win = (min(TRANSIENT_S * 2, dur / 3), min(TRANSIENT_S * 2, dur / 3) + 30.0)
    # the figure episode again, sampled inside the decisions (the stored samples are decimated)
    from kitetow.rl.evaluate import FLIGHT_SAMPLE_INTERVAL, Policy, flight_episode

    fine = flight_episode(
        cfg, Policy.learned(learned_q(run_dir)), ep,
        duration=float(learned.attrs["duration_s"]), seed=int(learned.attrs["seed"]),
        protocol=str(learned.attrs["protocol"]), wind=wind,  # type: ignore[arg-type]
        sample_interval=FLIGHT_SAMPLE_INTERVAL if flight_dt is None else flight_dt,
    )  # fmt: skip
    dt_fine = float(fine.attrs["sample_interval_s"])
    results["flight_sample_interval_s"] = dt_fine
    results["eval_sample_interval_s"] = float(
        learned.attrs.get("sample_every_decisions", 2) * cfg.control.decision_interval
    )
    head = f"learned policy, test episode {ep}"
    save("flight", F.flight_figure(
        fine.isel(episode=0), window=(win[0], min(win[0] + 12.0, dur)), title=head,
    ))  # fmt: skip
    save("timeseries", F.timeseries_figure(
        fine, 0, transient=(0.0, min(40.0, dur)), periodic=(win[0], min(win[0] + 30.0, dur)),
        title=f"{head} (sampled every {dt_fine:g} s)",
    ))  # fmt: skip
    if animation:
        from kitetow.analysis.animation import flight_animation

        info = flight_animation(
            fine.isel(episode=0), fig_dir / "flight.gif",
            window=(win[0], min(win[0] + ANIMATION_S, dur)), title=head,
        )  # fmt: skip
        paths["animation"] = info["path"]
        results["animation"] = {k: v for k, v in info.items() if k != "path"}
    rec = Records.from_dataset(learned)
    counts = lagged_visits(rec, t_min=TRANSIENT_S, lag=1)
    if counts.sum() == 0:
        counts = lagged_visits(rec, t_min=0.0, lag=1)
    table = load_run_distilled(run_dir)
    r1 = results.get("analysis", {}).get("correlation", {}).get("1")
    save("visit_map", F.visit_map_figure(
        counts, rec.beta_centres / DEG, rec.psi_grid / DEG, r1,
        target_deg=None if table is None else table.psi_target_deg,
    ))  # fmt: skip
    if table is not None:
        q = learned_q(run_dir)
        occ = results.get("analysis", {}).get("occupancy", {}).get("alpha", [])
        ia = int(np.argmax(occ)) if len(occ) else rec.alpha_grid.size - 1
        mv = greedy_moves(q, rec.alpha_grid.size, rec.psi_grid.size, rec.beta_centres.size, ia)
        save("distilled_rule", F.distilled_rule_figure(
            table.psi_target_deg, rec.beta_centres / DEG, rec.psi_grid / DEG,
            learned_moves=mv["A_psi"], counts=counts,
            title=f"bank-angle moves (learned: greedy at α = {rec.alpha_grid[ia] / DEG:g}°)",
        ))  # fmt: skip
    save("distances", F.distance_boxplot_figure(
        {n: evals[n]["distance"].values for n in POLICY_ORDER if n in evals},
        duration=float(learned.attrs["duration_s"]),
        paper_range=PAPER["learned_range_m"] if abs(float(learned.attrs["duration_s"]) - 600.0) < 1e-6 else None,
    ))  # fmt: skip
    occ_all = results.get("analysis", {}).get("occupancy", {})
    if occ_all:
        save("occupancy", F.occupancy_figure(occ_all, paper={
            "alpha": PAPER["alpha_occupancy"], "psi": PAPER["psi_occupancy"],
            "beta": PAPER["beta_occupancy"],
        }, title="occupancy under the learned policy (all test decisions)"))  # fmt: skip
    wd = wind_profile_data(wind, z_max=cfg.tether.length + 10.0)
    results["wind_profile"] = {"z_m": wd["z"].tolist(), "mean_u_m_s": wd["mean"].tolist(),
                               "stats": wd.get("stats")}  # fmt: skip
    save("wind", F.wind_figure(
        wd["z"], wd["mean"], wd["rms"], slice_x=wd.get("slice_x"), slice_z=wd.get("slice_z"),
        slice_u=wd.get("slice_u"), label=wd["label"], kite_range=(0.0, cfg.tether.length),
    ))  # fmt: skip
    return paths


# ----------------------------------------------------------------------------- report text
def report_blocks(results: dict[str, Any], figs: dict[str, str], out: Path) -> list[Any]:
    """The report's content (see :mod:`kitetow.analysis.report`)."""
    from kitetow.analysis import report as R

    def rel(name: str) -> str:
        return str(Path(figs[name]).relative_to(out)) if name in figs else ""

    tr = results["training"]
    ev = results["evaluation"]
    st = results["settings"]
    learned = ev["learned"]
    base = max(ev.get("fixed", {}).get("distance_mean_m", 0.0),
               ev.get("random", {}).get("distance_mean_m", 0.0))  # fmt: skip
    verdict = _verdict(learned, base)
    scale = results.get("scale", "-")
    wind = results.get("wind", "-")
    blocks: list[Any] = [
        R.h1("kitetow: reproduction of Orzan et al., Optimizing Airborne Wind Energy with RL"),
        R.para(
            f"Scale **{scale}**, wind **{wind}**, seed {results.get('seed')}; made {R.now_utc()}. "
            f"Training: {tr['decisions']:.3g} decisions in {tr['episodes']} episodes of "
            f"{tr['episode_duration_s']:g} s ({tr['n_envs']} environment(s) sharing one Q table); "
            + (
                f"SARSA schedules ε_c = {tr['eps_c']:.3g} and t_b = {tr['eps_burn']:.3g} "
                "decisions (the paper's ratios to the budget, N/150 and N/3), learning-rate visit "
                f"scale n0 = {tr['lr_n0']:.3g} (paper: 1e4 for 6e8 decisions). "
                if "lr_n0" in tr
                else ". "
            )
            + f"Evaluation: {st['eval_episodes']} test episodes of {st['eval_duration_s']:g} s per "
            f"policy, the same initial conditions for every policy (random vehicle start, random "
            f"α0 and ψ0, protocol '{st['protocol']}'), seed {st['eval_seed']}."
        ),
        R.para(
            verdict + f"the learned policy covers a mean {learned['distance_mean_m']:.0f} m in "
            f"{st['eval_duration_s']:g} s with {learned['crashes']} crashes in "
            f"{learned['episodes']} test episodes, against {base:.0f} m for the best baseline "
            "(random actions, or fixed controls α max and ψ = 0)."
        ),
        R.h2("This run next to the paper"),
        R.para(
            "The paper's numbers come from the turbulent Couette flow and 6e8 decisions. "
            + _wind_caveat(wind)
            + "See docs/results.md for a discussion of the differences."
        ),
        R.comparison_table(results),
        R.h2("Policies on the same test episodes"),
        R.table(
            (
                "policy",
                "median [m]",
                "mean [m]",
                "quartiles [m]",
                "min-max [m]",
                "crashes",
                "mean traction power [W]",
                "mean kite height [m]",
            ),
            [
                (
                    n,
                    f"{s['distance_median_m']:.0f}",
                    f"{s['distance_mean_m']:.0f}",
                    f"{s['distance_q1_m']:.0f}-{s['distance_q3_m']:.0f}",
                    f"{s['distance_min_m']:.0f}-{s['distance_max_m']:.0f}",
                    f"{s['crashes']}/{s['episodes']}",
                    f"{s['mean_power_W']:.0f}",
                    f"{s['mean_height_m']:.1f}",
                )
                for n, s in ((n, ev[n]) for n in POLICY_ORDER if n in ev)
            ],
        ),
    ]
    if "distances" in figs:
        blocks.append(R.figure(rel("distances"), "Distance per test episode (Fig. 4c): boxes "
                               "are quartiles, medians red, means dotted blue."))  # fmt: skip
    if "learning_curve" in figs:
        blocks += [R.h2("Learning"), R.figure(rel("learning_curve"), "Distance per training "
                   "episode (dots) and its moving average (Fig. 2a).")]  # fmt: skip
    sel = results.get("selection")
    if sel:
        every = results.get("scale_settings", {}).get("snapshot_every", 0.05)
        budget = results.get("training", {}).get("budget")
        longer = f"{PAPER_BUDGET / budget:.0f} times longer" if budget else "longer"
        n_fin = int(sel.get("finalists", 0))
        second = (
            f" The {n_fin} with the fewest crashes were flown again on "
            f"{sel['final_round_episodes']} further episodes (seed {sel['final_round_seed']}) "
            "and the one with the fewest crashes over both rounds, then the largest median "
            "distance in the second, was kept."
            if n_fin
            else " The one with the fewest crashes, then the largest median distance, was kept."
        )
        blocks += [
            R.para(
                "**Learned policy = a selected snapshot.** Short of the paper's budget the "
                "greedy policy of the Q table can swing between flying and crashing from one "
                f"checkpoint to the next, so the Q table was saved every {100 * every:g}% of the "
                "budget from 50% on and "
                f"each snapshot (and the final table) flown greedily on "
                f"{sel['validation_episodes']} validation episodes of "
                f"{sel['validation_duration_s']:g} s (seed {sel['validation_seed']}, not the "
                f"test episodes).{second} The learned policy is `{sel['selected']}` "
                f"({sel['selected_decisions']:.3g} decisions). The paper used the final table of "
                f"a run of {PAPER_BUDGET:.0e} decisions, {longer}, whose learning curve had "
                f"converged. {_selection_spread(sel)}"
            ),
            R.table(
                (
                    "snapshot",
                    "decisions",
                    "validation crashes",
                    "median distance [m]",
                    "second round crashes",
                    "second round median [m]",
                ),
                [
                    (
                        c["snapshot"],
                        f"{c['decisions']:.3g}",
                        str(c["crashes"]),
                        f"{c['distance_median_m']:.0f}",
                        str(c["final_round"]["crashes"]) if "final_round" in c else "",
                        f"{c['final_round']['distance_median_m']:.0f}"
                        if "final_round" in c
                        else "",
                    )
                    for c in sel["candidates"]
                ],
            ),
        ]
    dt_fine = results.get("flight_sample_interval_s")
    fine = f"every {dt_fine:g} s" if dt_fine else "finely"
    dt_eval = results.get("eval_sample_interval_s", 0.5)
    blocks += [
        R.h2("Flight"),
        R.para(
            f"Test episode {results.get('figure_episode', '-')} of the learned policy, flown "
            "again by the evaluation kernel (same initial conditions, wind and decisions) with "
            f"its trajectory sampled {fine} of physics instead of the evaluation's "
            f"{dt_eval:g} s."
        ),
        R.figure(rel("flight"), "3-D paths of kite and vehicle in a 12 s window (the helix), "
                 "top view of the whole episode, kite height and tether tension (Fig. 2b)."),
        R.figure(rel("timeseries"), "α and ψ (constant over each 0.25 s decision) and β "
                 "(continuous; dots: the values the policy observed at its decisions) under the "
                 "learned policy, transient and periodic regime (Fig. 3)."),
    ]  # fmt: skip
    if "animation" in figs:
        an_info = results.get("animation", {})
        w = an_info.get("window_s", [0.0, 0.0])
        blocks.append(R.figure(rel("animation"), f"Animation of the same flight, {w[0]:.0f}-"
                               f"{w[1]:.0f} s at {an_info.get('speed', 1.0):.2g}x real time "
                               "(`figures/flight.gif`): kite, tether and vehicle, trailing "
                               "tails, the view moving with the vehicle."))  # fmt: skip
    an = results["analysis"]
    corr = an.get("correlation", {})
    side = an.get("bank_side", 1)
    rows = [("r", *(R._f(v, "{:+.2f}") for v in corr.values()))]
    if side < 0:
        mirrored = an.get("correlation_mirrored", {})
        rows.append(("r mirrored (ψ > 0)", *(R._f(mirrored.get(k), "{:+.2f}") for k in corr)))
    blocks += [
        R.h2("Policy analysis"),
        R.para(
            "Pearson correlation of β_{t-lag} with ψ_t under the learned policy (bin centres, "
            f"decisions at t ≥ {st['transient_s']:g} s; the paper's −0.82 is at lag 1, the "
            "notebook's −0.42 at lag 0)."
            + (
                " This policy banks to ψ < 0, the mirror image (y → −y: ψ → −ψ, β unchanged) "
                "of the paper's, which banks to ψ > 0; its correlation has the opposite sign, "
                "and the mirrored row compares with the paper."
                if side < 0
                else ""
            )
        ),
        R.table(("lag [decisions]", *corr.keys()), rows),
        R.figure(
            rel("visit_map"),
            "Visits in the (β_{t-1}, ψ_t) plane with the conditional "
            "mean ψ and the distilled target (Fig. 4a).",
        ),
    ]
    if "occupancy" in figs:
        blocks.append(R.figure(rel("occupancy"), "Occupancy of α, ψ and β (bars) and the "
                               "paper's values (black ticks, spec 4.2)."))  # fmt: skip
    dist = results.get("distilled")
    if dist:
        blocks += [R.h2("Distilled policy"), R.para("Fitted to the learned policy's visits "
                   f"(method '{dist['table']['fit'].get('method')}'); stored as "
                   "`run/distilled.toml` and `run/distilled.csv`. As instructions:"),
                   R.pre("\n".join(dist["instructions"]))]  # fmt: skip
        if "distilled_rule" in figs:
            blocks.append(R.figure(rel("distilled_rule"), "The distilled rule and the learned "
                                   "policy's greedy bank-angle moves (Fig. 4b)."))  # fmt: skip
    blocks += [R.h2("Wind"), R.figure(rel("wind"), "Mean and rms profiles of the wind the kite "
               "flew in (and a vertical slice of u for a gridded flow).")]  # fmt: skip
    tm = results.get("timings_s", {})
    if tm:
        blocks += [R.h2("Timings"), R.table(("step", "wall time [s]"),
                   [(k, f"{v:.1f}") for k, v in tm.items()])]  # fmt: skip
    blocks.append(
        R.para(
            "Files: `run/` (training run: config, metrics, Q table; `run/eval/*.nc` per-policy test "
            "episodes), `figures/` (PNG and PDF, `flight.gif`), `results.json` (every number "
            "above)."
        )
    )
    return blocks
