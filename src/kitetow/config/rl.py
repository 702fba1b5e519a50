"""Configuration of the learning problem: observations, reward, SARSA, training, evaluation.

The names accepted by ``reward.name`` and ``sarsa.algorithm`` are listed here
(:data:`REWARD_NAMES`, :data:`ALGORITHM_NAMES`) because the configuration layer may not import
:mod:`kitetow.rl`; the tests check that the compiled registries hold exactly these names.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import Field, field_validator, model_validator

from kitetow.config.base import StrictModel
from kitetow.constants import DEG

#: Rewards registered in :mod:`kitetow.rl.rewards` (same order as their codes).
REWARD_NAMES: tuple[str, ...] = ("x_velocity", "horizontal_speed", "displacement")
#: Learners registered in :mod:`kitetow.rl.sarsa` (same order as their codes).
ALGORITHM_NAMES: tuple[str, ...] = ("sarsa", "expected_sarsa", "sarsa_lambda", "q_learning")
#: Named presets of the learner (``sarsa.preset``); :func:`sarsa_preset` says what each sets.
SarsaPreset = Literal["paper", "fast"]
SARSA_PRESETS: tuple[str, ...] = get_args(SarsaPreset)
#: The paper's budget and learning-rate visit scale, the reference of the scaled schedules.
PAPER_BUDGET, PAPER_LR_N0 = 600_000_000, 1e4


class ObservationConfig(StrictModel):
    """Discretisation of the relative-wind angle beta = arcsin(v_rel,z / |v_rel|) (spec 3.1).

    Bin k holds edge_k <= beta < edge_{k+1}; beta = beta_max (exactly +90 deg by default)
    falls in the last bin, and values outside [beta_min, beta_max] are clamped to the end bins.
    """

    beta_min_deg: float = Field(-90.0, ge=-90, description="lowest beta bin edge [deg]")
    beta_max_deg: float = Field(90.0, le=90, description="highest beta bin edge [deg]")
    n_beta_bins: int = Field(9, ge=1, description="number of equal beta bins [-]")

    @model_validator(mode="after")
    def _order(self) -> ObservationConfig:
        if self.beta_max_deg <= self.beta_min_deg:
            raise ValueError(
                f"beta_max_deg must exceed beta_min_deg, got {self.beta_min_deg}, {self.beta_max_deg}"
            )
        return self

    @property
    def beta_edges_rad(self) -> tuple[float, ...]:
        """Bin edges [rad], n_beta_bins + 1 values (as numpy.linspace, exact at both ends)."""
        lo, hi, n = self.beta_min_deg * DEG, self.beta_max_deg * DEG, self.n_beta_bins
        return (*tuple(lo + (hi - lo) * i / n for i in range(n)), hi)


class RewardConfig(StrictModel):
    """Reward per decision and crash penalty (spec 3.3; see :mod:`kitetow.rl.rewards`)."""

    name: str = Field(
        "x_velocity",
        description=(
            "registered reward: 'x_velocity' (paper code: velocity along the reward direction at "
            "the end of the interval x h (n+1)), 'horizontal_speed' (|v_v,h| x h (n+1)), "
            "'displacement' (interval displacement along the reward direction) [m]"
        ),
    )
    direction_deg: float = Field(
        0.0,
        ge=-360,
        le=360,
        description="direction of the rewarded motion, angle from +x towards +y [deg]",
    )
    low_height: float = Field(
        10.0, description="at or below this kite height the reward is scaled by low_factor [m]"
    )
    low_factor: float = Field(0.5, ge=0, description="reward factor at low kite height [-]")
    crash_penalty: float = Field(
        1000.0, ge=0, description="magnitude of the crash penalty [reward units = m]"
    )
    penalty_schedule: Literal["step", "linear"] = Field(
        "step",
        description=(
            "'step': full penalty for a crash at t <= penalty_time, 0 after (paper); "
            "'linear': penalty (1 - t/penalty_time) for t < penalty_time, 0 after"
        ),
    )
    penalty_time: float = Field(200.0, ge=0, description="time scale T_p of the penalty [s]")

    @field_validator("name")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in REWARD_NAMES:
            raise ValueError(f"unknown reward {v!r}; valid: {', '.join(REWARD_NAMES)}")
        return v

    @property
    def direction_rad(self) -> float:
        """Reward direction [rad] from +x."""
        return self.direction_deg * DEG


def sarsa_preset(name: str, budget: int) -> dict[str, dict[str, Any]]:
    """The keys a preset sets, by section, for a budget of ``budget`` decisions; a key the
    configuration sets itself wins (the preset fills only what it leaves out; when that leaves
    the preset nothing to change, :func:`apply_sarsa_preset` warns).

    ``"paper"``: nothing (the defaults are the paper's algorithm). ``"fast"``: the learner
    that learned fastest and crashed least at a sixtieth of the paper's budget
    (docs/results.md, "Learning faster than the paper"): SARSA(lambda) (lambda 0.9) with
    K = 32 environments sharing the table and the learning-rate visit scale scaled with the
    budget (n0 = 1e4 N / 6e8, at least 1), the schedules and the rest the paper's.
    """
    if name == "fast":
        return {
            "sarsa": {
                "algorithm": "sarsa_lambda",
                "lr_n0": max(PAPER_LR_N0 * budget / PAPER_BUDGET, 1.0),
            },
            "train": {"n_envs": 32},
        }
    return {}


def apply_sarsa_preset(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (the raw configuration tree; sections as dicts or as models) with the keys of
    its ``sarsa.preset`` filled in where it leaves them out (:func:`sarsa_preset`)."""

    def explicit(section: Any) -> dict[str, Any]:
        if isinstance(section, StrictModel):
            return {k: getattr(section, k) for k in section.model_fields_set}
        return dict(section) if isinstance(section, dict) else {}

    sarsa = data.get("sarsa")
    name = sarsa.get("preset") if isinstance(sarsa, dict) else getattr(sarsa, "preset", None)
    if name not in SARSA_PRESETS:
        return data  # None, or an unknown name that the field's check names
    train = explicit(data.get("train"))
    budget = train.get("budget_decisions", TrainConfig.model_fields["budget_decisions"].default)
    try:
        budget = int(budget)
    except (TypeError, ValueError):
        return data  # the field's check names it
    out = dict(data)
    kept: list[str] = []  # keys the preset would set that the configuration sets otherwise
    n_keys = 0
    for section, values in sarsa_preset(name, budget).items():
        given = explicit(out.get(section))
        out[section] = {**values, **given}
        n_keys += len(values)
        kept += [
            f"{section}.{k} = {given[k]!r} (preset: {v!r})"
            for k, v in values.items()
            if k in given and given[k] != v
        ]
    if n_keys and len(kept) == n_keys:  # e.g. a full dump of the defaults with a preset added
        warnings.warn(
            f"sarsa.preset = {name!r} changes nothing: the configuration sets every key it "
            f"fills, to other values ({'; '.join(kept)}); remove those keys to use the preset",
            UserWarning,
            stacklevel=2,
        )
    return out


class SarsaConfig(StrictModel):
    """Tabular SARSA and its schedules (spec 3.5).

    eta(n) = lr0 / (1 + (n / lr_n0)^lr_power) with n the visit count of the updated pair;
    eps(t) = eps0 for t < t_b, else eps0 eps_c / (eps_c + (t - t_b)^eps_kappa) with t the global
    decision counter, eps_c = eps_c_fraction N and t_b = eps_burn_fraction N for a budget N.
    """

    preset: SarsaPreset | None = Field(
        None,
        description=(
            "named learner preset: keys it sets where the file does not ('fast': "
            "sarsa_lambda, 32 environments sharing the table, lr_n0 = 1e4 budget / 6e8; "
            "'paper': none; docs/results.md) [-]"
        ),
    )
    algorithm: str = Field(
        "sarsa",
        description="learner: 'sarsa' (paper), 'expected_sarsa', 'sarsa_lambda' or 'q_learning' [-]",
    )
    q0: float = Field(3000.0, description="optimistic initial Q value [reward units = m]")
    q0_noise: float = Field(
        0.01, ge=0, description="relative std of the Gaussian noise on Q0: Q0 (1 + q0_noise xi) [-]"
    )
    q_init_path: Path | None = Field(
        None,
        description="start from this Q table instead (.npy, .npz with 'q', or CSV n_states x 9) [-]",
    )
    lr0: float = Field(0.1, gt=0, le=1, description="learning rate eta_0 [-]")
    lr_n0: float = Field(1e4, gt=0, description="visit scale n0 of eta(n) = eta0/(1+(n/n0)^p) [-]")
    lr_power: float = Field(0.6, ge=0, description="exponent p of the learning-rate schedule [-]")
    eps0: float = Field(0.01, ge=0, le=1, description="exploration probability before t_b [-]")
    eps_c_fraction: float = Field(
        1 / 150, gt=0, description="eps_c = eps_c_fraction x budget [decisions per decision]"
    )
    eps_burn_fraction: float = Field(
        1 / 3, ge=0, le=1, description="t_b = eps_burn_fraction x budget [decisions per decision]"
    )
    eps_kappa: float = Field(1.0, gt=0, description="exponent kappa of the epsilon decay [-]")
    gamma: float = Field(1.0, ge=0, le=1, description="discount factor per decision [-]")
    lam: float = Field(0.9, ge=0, le=1, description="trace decay lambda (sarsa_lambda) [-]")
    trace_cutoff: float = Field(
        1e-3, ge=0, description="traces below this are dropped (sarsa_lambda) [-]"
    )

    @field_validator("algorithm")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in ALGORITHM_NAMES:
            raise ValueError(f"unknown algorithm {v!r}; valid: {', '.join(ALGORITHM_NAMES)}")
        return v

    def eps_c(self, budget: int) -> float:
        """eps_c for a budget of ``budget`` decisions [decisions]."""
        return self.eps_c_fraction * budget

    def eps_burn(self, budget: int) -> float:
        """Burn-in t_b for a budget of ``budget`` decisions [decisions]."""
        return self.eps_burn_fraction * budget


class TrainConfig(StrictModel):
    """Training budget, batching and bookkeeping."""

    budget_decisions: int = Field(
        10_000_000, gt=0, description="total number of decisions N (paper: 6e8) [-]"
    )
    n_envs: int = Field(
        1,
        ge=1,
        description=(
            "environments advanced in lockstep sharing one Q table; 1 is the paper's algorithm [-]"
        ),
    )
    chunk_episodes: int = Field(
        200, ge=1, description="at most this many episodes per compiled chunk [-]"
    )
    chunk_decisions: int = Field(
        50_000,
        ge=1,
        description="a chunk also ends after this many decisions (progress/Ctrl-C latency) [-]",
    )
    checkpoint_every_episodes: int = Field(
        10_000, ge=1, description="episodes between atomic checkpoints [-]"
    )
    checkpoint_every_seconds: float = Field(
        600.0, gt=0, description="wall-clock time between atomic checkpoints [s]"
    )
    moving_average_episodes: int = Field(
        500, ge=1, description="window of the moving-average distance in the progress bar [-]"
    )


class EvaluateConfig(StrictModel):
    """Greedy evaluation on unseen, longer episodes (spec 4.1)."""

    episodes: int = Field(166, ge=1, description="number of test episodes [-]")
    duration: float = Field(600.0, gt=0, description="test episode length [s]")
    switch_time: float = Field(
        100.0, ge=0, description="mixed policy: learned before, distilled after [s]"
    )

    @property
    def total_time(self) -> float:
        """Simulated evaluation time [s]."""
        return self.episodes * self.duration

    def n_decisions(self, decision_interval: float) -> int:
        """Decisions in a full test episode: T/dt_dec + 1."""
        return math.floor(self.duration / decision_interval + 1e-9) + 1
