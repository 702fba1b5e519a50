"""Tabular reinforcement learning for the kite-towed vehicle (spec section 3).

* :mod:`~kitetow.rl.spaces`: observation discretisation (792 states by default);
* :mod:`~kitetow.rl.rewards`: rewards and crash penalty, registered by name;
* :mod:`~kitetow.rl.schedules`: learning-rate and exploration schedules;
* :mod:`~kitetow.rl.sarsa`: SARSA, expected SARSA and SARSA(lambda) kernels;
* :mod:`~kitetow.rl.trainer`: compiled training in chunks, batch mode, resumable state;
* :mod:`~kitetow.rl.policies`: greedy, random and fixed rollouts for a quick evaluation.
"""

from kitetow.rl.policies import POLICIES, greedy_rollout, rollout
from kitetow.rl.rewards import REWARDS, get_reward
from kitetow.rl.sarsa import ALGORITHMS, LEARNERS, Learner, TabularAgent
from kitetow.rl.spaces import ObservationSpace
from kitetow.rl.trainer import Trainer, TrainerState, concat_metrics

__all__ = [
    "ALGORITHMS",
    "LEARNERS",
    "POLICIES",
    "REWARDS",
    "Learner",
    "ObservationSpace",
    "TabularAgent",
    "Trainer",
    "TrainerState",
    "concat_metrics",
    "get_reward",
    "greedy_rollout",
    "rollout",
]
