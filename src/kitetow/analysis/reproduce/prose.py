"""The text of a reproduction's report: :func:`report_blocks` turns the numbers of
``results.json`` (:mod:`kitetow.analysis.reproduce.numbers`) and the figures into the blocks of
:mod:`kitetow.analysis.report` (rendered there as ``report.md`` and ``report.html``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from kitetow.analysis.reproduce.scale import PAPER_BUDGET, POLICY_ORDER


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
