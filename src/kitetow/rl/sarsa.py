"""Tabular SARSA and its registered variants, as compiled kernels (spec 3.5-3.6).

The learner keeps a Q table ``q[s, a]`` and visit counts ``visits[s, a]``. One decision of an
episode is the kernel :func:`act_and_learn`, the end of an episode :func:`learn_terminal`; both
implement the **update order of the paper's code** (spec 3.5, "Update order"):

1. In state ``S_t`` choose ``A_t`` epsilon-greedily with ``eps(t)`` (``t`` = global decision
   counter): with probability ``eps`` a uniform action, else the argmax of ``q[S_t]``, ties to
   the **lowest index**. Increment ``visits[S_t, A_t]``.
2. If ``t`` is not the first decision of the episode, update the previous pair::

       Q(S_{t-1}, A_{t-1}) += eta(n(S_{t-1}, A_{t-1})) [R_{t-1} + gamma B_t - Q(S_{t-1}, A_{t-1})]

   with ``n`` its visit count *now* (it already includes every selection so far, also the one of
   step 1 if the pair is the same) and the bootstrap ``B_t``:

   * ``sarsa`` (the paper): ``B_t = Q(S_t, A_t)``;
   * ``expected_sarsa``: ``B_t = sum_a pi(a | S_t) Q(S_t, a)`` under the epsilon-greedy policy
     with the same ``eps(t)`` (greedy = lowest-index argmax);
   * ``sarsa_lambda``: as ``sarsa``, but the TD error ``delta`` is applied to every pair with an
     eligibility trace (below);
   * ``q_learning`` (off-policy, the original code's ``ql``): ``B_t = max_a Q(S_t, a)``; the
     behaviour stays epsilon-greedy.

3. Simulate the decision, get ``R_t`` and ``S_{t+1}`` (done by the caller).
4. If the episode ended: ``Q(S_t, A_t) += eta(n_before) [R_t + gamma R_term - Q(S_t, A_t)]``
   with ``n_before = visits[S_t, A_t] - 1`` (the count before this visit's increment, as the
   original code) and ``R_term`` the crash penalty or 0.

``gamma = 1`` by default (all paper runs).

SARSA(lambda) with accumulating traces (``sarsa_lambda``; KP's ``et``, documented choices):

* before each update the trace of the updated pair grows by 1; every traced pair ``x`` then gets
  ``Q(x) += eta(n(x)) delta e(x)`` (its **own visit-based** rate; KP used a global-step rate),
  and then every trace decays by ``gamma lambda``; traces below ``trace_cutoff`` (1e-3) are
  deleted;
* the terminal update has no bootstrap term (KP's uninitialised bootstrap is a bug, spec 6.15);
  the terminal pair uses ``eta(n_before)`` like SARSA, so ``lambda = 0`` reproduces ``sarsa``
  exactly; traces are cleared at the end of every episode.

Traces are stored sparsely per environment: ``tr_sa[i]`` (flat pair ``s * n_actions + a``),
``tr_val[i]`` for ``i < tr_n[0]``, and ``tr_pos[sa]`` (position in the list or -1). The list
capacity comes from :func:`trace_capacity`; a full list evicts its smallest trace (cannot happen
with the computed capacity).

:class:`TabularAgent` drives the same kernels from Python (tests, small MDPs).
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from kitetow._io import open_npz
from kitetow._jit import njit_callee
from kitetow._rng import seed_states, uniform
from kitetow.config.rl import ALGORITHM_NAMES
from kitetow.rl.episode import random_index
from kitetow.rl.schedules import (
    SP_ALGO,
    SP_CUTOFF,
    SP_GAMMA,
    SP_LAMBDA,
    eps_kernel,
    lr_kernel,
)

ALGO_SARSA = 0
ALGO_EXPECTED_SARSA = 1
ALGO_SARSA_LAMBDA = 2
ALGO_Q_LEARNING = 3


@dataclass(frozen=True)
class Learner:
    """One registered tabular learner.

    Attributes:
        name: the configuration name (``sarsa.algorithm``).
        code: the kernels' code (``ALGO_*``, the position in
            ``kitetow.config.rl.ALGORITHM_NAMES``).
        bootstrap: what the update bootstraps on (``"q"``: Q(S_t, A_t), ``"expected"``: its
            mean under the epsilon-greedy policy, ``"max"``: max_a Q(S_t, a)).
        traces: True if the TD error goes to every pair with an eligibility trace.
    """

    name: str
    code: int
    bootstrap: str
    traces: bool

    @property
    def on_policy(self) -> bool:
        """True when the bootstrap follows the behaviour policy (not ``q_learning``)."""
        return self.bootstrap != "max"


#: The registry: configuration name -> :class:`Learner`.
LEARNERS: dict[str, Learner] = {
    e.name: e
    for e in (
        Learner("sarsa", ALGO_SARSA, bootstrap="q", traces=False),
        Learner("expected_sarsa", ALGO_EXPECTED_SARSA, bootstrap="expected", traces=False),
        Learner("sarsa_lambda", ALGO_SARSA_LAMBDA, bootstrap="q", traces=True),
        Learner("q_learning", ALGO_Q_LEARNING, bootstrap="max", traces=False),
    )
}
#: Registered learners: name -> code (a view of :data:`LEARNERS`).
ALGORITHMS: dict[str, int] = {n: e.code for n, e in LEARNERS.items()}
if tuple(ALGORITHMS) != ALGORITHM_NAMES or list(ALGORITHMS.values()) != list(
    range(len(ALGORITHMS))
):  # pragma: no cover - guarded by tests
    raise RuntimeError(f"ALGORITHM_NAMES {ALGORITHM_NAMES} != registry {tuple(ALGORITHMS)}")


def learner(name: str) -> Learner:
    """The registry entry of ``name``; ``ValueError`` listing the valid names otherwise."""
    try:
        return LEARNERS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(LEARNERS)}") from None


def algorithm_code(name: str) -> int:
    """Code of the learner ``name``; ``ValueError`` listing the valid names otherwise."""
    return learner(name).code


# ----------------------------------------------------------------------------- Q table
def init_q(
    n_states: int,
    n_actions: int,
    q0: float,
    noise: float,
    seed: int | np.random.SeedSequence,
) -> NDArray[np.float64]:
    """Q0 (1 + noise xi), xi ~ N(0, 1) independent per entry (spec 3.5: Q0 = 3000, noise 0.01).

    The deviates come from a numpy Generator on ``seed`` (a SeedSequence child), never from a
    global stream.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rng = np.random.Generator(np.random.PCG64(ss))
    return q0 * (1.0 + noise * rng.standard_normal((n_states, n_actions)))


def load_q(
    path: str | Path, n_states: int, n_actions: int, source: str = "sarsa.q_init_path"
) -> NDArray[np.float64]:
    """Load a Q table from ``.npy``, ``.npz`` (key ``q``) or text/CSV (``n_states`` rows).

    Raises ``ValueError`` naming the file and where it came from when the shape is not
    ``(n_states, n_actions)`` or a value is not finite. ``source`` is that origin: a
    configuration key (the default, shown as ``sarsa.q_init_path = 'FILE'``) or a command-line
    option such as ``--policy`` (shown as ``--policy 'FILE'``).
    """
    path = Path(path)
    where = f"{source} {str(path)!r}" if source.startswith("-") else f"{source} = {str(path)!r}"
    try:
        if path.suffix == ".npy":
            q = np.load(path, allow_pickle=False)
        elif path.suffix == ".npz":
            with open_npz(path) as z:
                q = z["q"]
        else:
            q = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None, ndmin=2)
        q = np.asarray(q, dtype=np.float64)
    except KeyError:
        raise ValueError(f"{where}: no array 'q' in the .npz file; expected a Q table") from None
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:
        reason = getattr(err, "strerror", None) or str(err) or type(err).__name__
        raise ValueError(
            f"{where}: cannot be read as a Q table ({reason}); expected .npy, .npz with 'q', or CSV"
        ) from None
    if q.shape != (n_states, n_actions):
        raise ValueError(
            f"{where}: Q table has shape {q.shape}, expected ({n_states}, {n_actions})"
        )
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{where}: Q table has non-finite values")
    return q


# ----------------------------------------------------------------------------- policies
@njit_callee
def greedy(q: np.ndarray, s: int) -> int:
    """argmax_a q[s, a], ties to the lowest index."""
    best = 0
    v = q[s, 0]
    for a in range(1, q.shape[1]):
        if q[s, a] > v:
            v = q[s, a]
            best = a
    return best


@njit_callee
def select(q: np.ndarray, s: int, eps: float, rng: np.ndarray) -> int:
    """Epsilon-greedy action in ``s``: one uniform draw decides, a second picks the random action."""
    if uniform(rng) < eps:
        return random_index(rng, q.shape[1])
    return greedy(q, s)


@njit_callee
def expected_value(q: np.ndarray, s: int, eps: float) -> float:
    """sum_a pi(a|s) q[s, a] for the epsilon-greedy policy (greedy = lowest-index argmax)."""
    n_a = q.shape[1]
    tot = 0.0
    for a in range(n_a):
        tot += q[s, a]
    return (1.0 - eps) * q[s, greedy(q, s)] + eps * tot / n_a


# ----------------------------------------------------------------------------- traces
def trace_capacity(gamma: float, lam: float, cutoff: float, n_pairs: int) -> int:
    """Largest number of live traces: a trace last bumped ``k`` steps ago is at most
    ``(gamma lam)^k / (1 - gamma lam)``, so it is deleted once that is below ``cutoff``."""
    d = gamma * lam
    if d <= 0.0:
        return min(n_pairs, 2)
    if d >= 1.0 or cutoff <= 0.0:
        return n_pairs
    k = math.log(cutoff * (1.0 - d)) / math.log(d)
    return int(min(n_pairs, max(2, math.floor(k) + 4)))


@njit_callee
def _trace_bump(
    sa: int, tr_sa: np.ndarray, tr_val: np.ndarray, tr_pos: np.ndarray, tr_n: np.ndarray
) -> None:
    i = tr_pos[sa]
    if i >= 0:
        tr_val[i] += 1.0
        return
    n = tr_n[0]
    if n == tr_sa.shape[0]:  # full: evict the smallest (does not happen with trace_capacity)
        j_min = 0
        for j in range(1, n):
            if tr_val[j] < tr_val[j_min]:
                j_min = j
        tr_pos[tr_sa[j_min]] = -1
        n -= 1
        tr_sa[j_min] = tr_sa[n]
        tr_val[j_min] = tr_val[n]
        tr_pos[tr_sa[j_min]] = j_min
    tr_sa[n] = sa
    tr_val[n] = 1.0
    tr_pos[sa] = n
    tr_n[0] = n + 1


@njit_callee
def _trace_apply(
    q: np.ndarray,
    visits: np.ndarray,
    sp: np.ndarray,
    delta: float,
    decay: float,
    special_sa: int,
    special_eta: float,
    tr_sa: np.ndarray,
    tr_val: np.ndarray,
    tr_pos: np.ndarray,
    tr_n: np.ndarray,
) -> None:
    """Q(x) += eta(n(x)) delta e(x) for every traced pair (``special_sa`` uses ``special_eta``),
    then e *= decay, deleting traces below the cutoff."""
    n_a = q.shape[1]
    cutoff = sp[SP_CUTOFF]
    i = 0
    n = tr_n[0]
    while i < n:
        sa = tr_sa[i]
        s = sa // n_a
        a = sa - s * n_a
        eta = special_eta if sa == special_sa else lr_kernel(float(visits[s, a]), sp)
        q[s, a] += eta * delta * tr_val[i]
        v = tr_val[i] * decay
        if v < cutoff or v == 0.0:
            tr_pos[sa] = -1
            n -= 1
            if i < n:
                tr_sa[i] = tr_sa[n]
                tr_val[i] = tr_val[n]
                tr_pos[tr_sa[i]] = i
            continue  # re-examine slot i (now holds the moved entry)
        tr_val[i] = v
        i += 1
    tr_n[0] = n


@njit_callee
def trace_clear(tr_sa: np.ndarray, tr_pos: np.ndarray, tr_n: np.ndarray) -> None:
    """Delete every trace."""
    for i in range(tr_n[0]):
        tr_pos[tr_sa[i]] = -1
    tr_n[0] = 0


# ----------------------------------------------------------------------------- one step
@njit_callee
def learn(
    q: np.ndarray,
    visits: np.ndarray,
    sp: np.ndarray,
    s0: int,
    a0: int,
    r0: float,
    s1: int,
    a1: int,
    eps1: float,
    tr_sa: np.ndarray,
    tr_val: np.ndarray,
    tr_pos: np.ndarray,
    tr_n: np.ndarray,
) -> float:
    """The delayed update of (s0, a0) after (s1, a1) was chosen with ``eps1``; returns its eta."""
    algo = int(sp[SP_ALGO])
    gamma = sp[SP_GAMMA]
    if algo == ALGO_EXPECTED_SARSA:
        boot = expected_value(q, s1, eps1)
    elif algo == ALGO_Q_LEARNING:
        boot = q[s1, greedy(q, s1)]
    else:
        boot = q[s1, a1]
    delta = r0 + gamma * boot - q[s0, a0]
    eta = lr_kernel(float(visits[s0, a0]), sp)
    if algo == ALGO_SARSA_LAMBDA:
        sa0 = s0 * q.shape[1] + a0
        _trace_bump(sa0, tr_sa, tr_val, tr_pos, tr_n)
        _trace_apply(
            q, visits, sp, delta, gamma * sp[SP_LAMBDA], sa0, eta, tr_sa, tr_val, tr_pos, tr_n
        )
    else:
        q[s0, a0] += eta * delta
    return eta


@njit_callee
def act_and_learn(
    q: np.ndarray,
    visits: np.ndarray,
    sp: np.ndarray,
    rng: np.ndarray,
    t: int,
    s: int,
    has_prev: bool,
    s0: int,
    a0: int,
    r0: float,
    tr_sa: np.ndarray,
    tr_val: np.ndarray,
    tr_pos: np.ndarray,
    tr_n: np.ndarray,
) -> tuple[int, float, float]:
    """Steps 1-2 of the update order at global step ``t`` in state ``s``.

    Returns ``(action, eps, eta)``; ``eta`` is NaN when no update was made (first decision).
    """
    eps = eps_kernel(float(t), sp)
    a = select(q, s, eps, rng)
    visits[s, a] += 1
    eta = np.nan
    if has_prev:
        eta = learn(q, visits, sp, s0, a0, r0, s, a, eps, tr_sa, tr_val, tr_pos, tr_n)
    return a, eps, eta


@njit_callee
def learn_terminal(
    q: np.ndarray,
    visits: np.ndarray,
    sp: np.ndarray,
    s: int,
    a: int,
    r: float,
    r_term: float,
    tr_sa: np.ndarray,
    tr_val: np.ndarray,
    tr_pos: np.ndarray,
    tr_n: np.ndarray,
) -> float:
    """Step 4: the terminal update of (s, a) with ``r + gamma r_term``; returns its eta.

    Clears the traces (every learner).
    """
    gamma = sp[SP_GAMMA]
    delta = r + gamma * r_term - q[s, a]
    eta = lr_kernel(float(visits[s, a] - 1), sp)
    if int(sp[SP_ALGO]) == ALGO_SARSA_LAMBDA:
        sa = s * q.shape[1] + a
        _trace_bump(sa, tr_sa, tr_val, tr_pos, tr_n)
        _trace_apply(q, visits, sp, delta, 0.0, sa, eta, tr_sa, tr_val, tr_pos, tr_n)
    else:
        q[s, a] += eta * delta
    trace_clear(tr_sa, tr_pos, tr_n)
    return eta


class TabularAgent:
    """One learner on a table of ``n_states x n_actions``, driven step by step from Python.

    Uses exactly the compiled kernels of the trainer. Call :meth:`act` with the current state
    and the reward of the previous decision (ignored on the first decision of an episode), and
    :meth:`end` with the last reward and the terminal reward when the episode is over.

    Parameters
    ----------
    n_states, n_actions
        Table size [-].
    sp
        Packed learner parameters (:func:`kitetow.rl.schedules.make_params` or
        :func:`~kitetow.rl.schedules.schedule_params`).
    seed
        Seed of the Q-table noise and of the action stream.
    q0, q0_noise
        Initial value [reward units] and its relative noise [-].
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        sp: NDArray[np.float64],
        seed: int = 0,
        q0: float = 0.0,
        q0_noise: float = 0.0,
    ) -> None:
        ss = np.random.SeedSequence(seed)
        q_seed, a_seed = ss.spawn(2)
        self.sp = np.asarray(sp, dtype=np.float64)
        self.q = init_q(n_states, n_actions, q0, q0_noise, q_seed)
        self.visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.rng = seed_states(a_seed, 1)[0]
        self.t = 0
        n_pairs = n_states * n_actions
        cap = trace_capacity(self.sp[SP_GAMMA], self.sp[SP_LAMBDA], self.sp[SP_CUTOFF], n_pairs)
        self.tr_sa = np.zeros(cap, dtype=np.int64)
        self.tr_val = np.zeros(cap)
        self.tr_pos = np.full(n_pairs, -1, dtype=np.int64)
        self.tr_n = np.zeros(1, dtype=np.int64)
        self._prev: tuple[int, int] | None = None

    def act(self, s: int, r_prev: float = 0.0) -> int:
        """Choose the action in ``s`` (and update the previous pair with ``r_prev``)."""
        s0, a0 = self._prev if self._prev is not None else (0, 0)
        a, _eps, _eta = act_and_learn(
            self.q, self.visits, self.sp, self.rng, self.t, int(s), self._prev is not None,
            s0, a0, float(r_prev), self.tr_sa, self.tr_val, self.tr_pos, self.tr_n,
        )  # fmt: skip
        self.t += 1
        self._prev = (int(s), int(a))
        return int(a)

    def end(self, r_last: float, r_term: float = 0.0) -> float:
        """Terminal update with the last reward and the terminal reward; returns its eta."""
        if self._prev is None:
            raise RuntimeError("end() called before any act() in this episode")
        s, a = self._prev
        eta = learn_terminal(
            self.q, self.visits, self.sp, s, a, float(r_last), float(r_term),
            self.tr_sa, self.tr_val, self.tr_pos, self.tr_n,
        )  # fmt: skip
        self._prev = None
        return float(eta)

    def greedy_action(self, s: int) -> int:
        """The greedy action in ``s`` (lowest index on ties)."""
        return int(np.argmax(self.q[s]))
