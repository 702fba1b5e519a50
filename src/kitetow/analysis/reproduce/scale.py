"""The settings of a reproduction: :class:`Scale`, the named presets :data:`SCALES` and the
configuration a scale makes (:func:`scale_config`).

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
  by default. 2.7-4.6 h of training on one core (the Couette flow's generation: about 20 min
  more); with ``--n-envs 32`` (the batch kernel on 2 cores) about 30 min in the linear wind and
  41 min in the Couette flow (2 idle cores; docs/results.md, section 6).
* ``smoke``: a tiny test scale (2e4 decisions; 4e4 with 32 environments in the linear wind;
  20 s episodes, 4 x 60 s test episodes) that runs every step in about a minute; the kite does
  not learn to fly.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

from kitetow.config import Config, parse_config

WindChoice = Literal["constant", "linear", "lognoise", "synthetic", "couette"]
WIND_CHOICES: tuple[str, ...] = ("constant", "linear", "lognoise", "synthetic", "couette")
#: The paper's training budget [decisions] and learning-rate visit scale n0 [-] (spec 3.5).
PAPER_BUDGET = 600_000_000
PAPER_LR_N0 = 1e4
#: The policies a reproduction evaluates, in the order of its report.
POLICY_ORDER: tuple[str, ...] = ("learned", "distilled", "mixed", "fixed", "random")


class ReproduceError(RuntimeError):
    """A step of the pipeline cannot run (missing extra, inconsistent output folder)."""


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
