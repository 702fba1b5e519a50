"""The fixed (non-learning) policies an evaluation flies (:class:`Policy`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kitetow.config import Config
from kitetow.physics.decision import N_ACTIONS
from kitetow.rl.evaluate.kernels import (
    POLICY_REGISTRY,
)


# ----------------------------------------------------------------------------- policies
@dataclass(frozen=True)
class Policy:
    """A fixed (non-learning) policy for :func:`evaluate`.

    Attributes
    ----------
    name
        Label used in files, tables and figures (``learned``, ``distilled``, ...).
    kind
        ``"greedy"``, ``"rule"``, ``"mixed"`` or ``"random"``.
    q
        Q table (n_states, 9) for ``greedy`` and ``mixed``.
    psi_target
        Target bank-angle index per beta bin (n_beta,) for ``rule`` and ``mixed``.
    alpha_target
        Target attack-angle index of the rule, -1 = hold the current one.
    switch_time
        ``mixed``: the greedy policy decides while the decision starts before this time [s].
    action
        ``constant``: the action taken at every decision (0..8, 4 = keep alpha and psi).
    meta
        Free-form JSON-serialisable description (stored in the evaluation file).
    """

    name: str
    kind: str
    q: NDArray[np.float64] | None = None
    psi_target: NDArray[np.int64] | None = None
    alpha_target: int = -1
    switch_time: float = 0.0
    action: int = 4
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        entry = POLICY_REGISTRY.get(self.kind)
        if entry is None:
            raise ValueError(
                f"policy {self.name!r}: kind = {self.kind!r}; valid: {', '.join(POLICY_REGISTRY)}"
            )
        if entry.needs_q and self.q is None:
            raise ValueError(f"policy {self.name!r}: kind {self.kind!r} needs a Q table")
        if entry.needs_psi_target and self.psi_target is None:
            raise ValueError(f"policy {self.name!r}: kind {self.kind!r} needs psi_target")
        if not math.isfinite(self.switch_time) or self.switch_time < 0:
            raise ValueError(f"policy {self.name!r}: switch_time = {self.switch_time} s")
        if not 0 <= self.action < N_ACTIONS:
            raise ValueError(
                f"policy {self.name!r}: action = {self.action}: must be in [0, {N_ACTIONS})"
            )

    @classmethod
    def learned(cls, q: NDArray[np.float64], name: str = "learned") -> Policy:
        """The greedy policy of the Q table ``q``."""
        return cls(name, "greedy", q=np.asarray(q, dtype=np.float64))

    @classmethod
    def rule(
        cls,
        psi_target: Sequence[int] | NDArray[np.int64],
        alpha_target: int,
        name: str = "distilled",
        meta: dict[str, Any] | None = None,
    ) -> Policy:
        """A rule table: target bank-angle index per beta bin, attack-angle target (-1 hold)."""
        return cls(
            name,
            "rule",
            psi_target=np.asarray(psi_target, dtype=np.int64),
            alpha_target=int(alpha_target),
            meta=dict(meta or {}),
        )

    @classmethod
    def mixed(
        cls,
        q: NDArray[np.float64],
        rule: Policy,
        switch_time: float = 100.0,
        name: str = "mixed",
    ) -> Policy:
        """Greedy in ``q`` before ``switch_time`` [s], then the rule policy ``rule``."""
        if rule.psi_target is None:
            raise ValueError(f"policy {rule.name!r} is not a rule policy (no psi_target)")
        return cls(
            name,
            "mixed",
            q=np.asarray(q, dtype=np.float64),
            psi_target=rule.psi_target,
            alpha_target=rule.alpha_target,
            switch_time=float(switch_time),
            meta={"rule": rule.name, **rule.meta},
        )

    @classmethod
    def random(cls, name: str = "random") -> Policy:
        """A uniformly random action at every decision."""
        return cls(name, "random")

    @classmethod
    def constant(cls, action: int = 4, name: str = "constant") -> Policy:
        """The action ``action`` (0..8) at every decision (4 = keep alpha and psi)."""
        return cls(name, "constant", action=int(action))

    @classmethod
    def fixed_control(
        cls, config: Config, alpha_deg: float | None = None, psi_deg: float = 0.0,
        name: str = "fixed",
    ) -> Policy:  # fmt: skip
        """Steer to fixed controls (default: the highest attack angle, psi = 0) one step per
        decision, then hold them: a rule whose target does not depend on beta."""
        grid_a = np.asarray(config.aero.alpha_deg)
        grid_p = np.asarray(config.control.psi_deg)
        a_deg = float(grid_a[-1]) if alpha_deg is None else float(alpha_deg)
        ia = int(np.argmin(np.abs(grid_a - a_deg)))
        ip = int(np.argmin(np.abs(grid_p - psi_deg)))
        if abs(grid_a[ia] - a_deg) > 1e-9 or abs(grid_p[ip] - psi_deg) > 1e-9:
            raise ValueError(
                f"fixed control alpha = {a_deg} deg, psi = {psi_deg} deg: not on the grids "
                f"{list(grid_a)} / {list(grid_p)} [deg]"
            )
        n_beta = config.observation.n_beta_bins
        return cls.rule([ip] * n_beta, ia, name=name, meta={"alpha_deg": a_deg, "psi_deg": psi_deg})

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (no Q table)."""
        d: dict[str, Any] = {"name": self.name, "kind": self.kind}
        if self.psi_target is not None:
            d["psi_target_index"] = [int(v) for v in self.psi_target]
            d["alpha_target_index"] = self.alpha_target
        if self.kind == "mixed":
            d["switch_time_s"] = self.switch_time
        if self.kind == "constant":
            d["action"] = self.action
        if self.meta:
            d["meta"] = self.meta
        return d
