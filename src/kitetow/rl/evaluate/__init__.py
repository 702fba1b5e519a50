"""Compiled batch evaluation of fixed policies on test episodes, recorded for analysis.

A policy (:class:`Policy`) is one of

* ``greedy``: argmax of a Q table in the current observation, ties to the lowest index (the
  learned policy, spec 4.1: epsilon = 0);
* ``rule``: a rule table (:mod:`kitetow.rl.distill`): the attack-angle index moves one step per
  decision towards a target (or is held), the bank-angle index one step towards a target that
  depends on the observed beta bin (the distilled policy of the paper, Fig. 4b; a constant target
  gives the fixed-control baseline);
* ``mixed``: greedy for the decisions that start before ``switch_time``, the rule afterwards
  (spec 4.1: decision k uses the first policy while k < floor(switch_time / dt_dec) + 1, i.e.
  401 decisions for 100 s);
* ``random``: a uniform action at every decision;
* ``constant``: the same action at every decision (:mod:`kitetow.rl.policies`' ``fixed``).

**One rollout.** Every evaluation of a fixed policy in the package (:func:`evaluate`,
:func:`flight_episode`, :func:`kitetow.rl.policies.rollout`) runs the one compiled episode
loop :func:`play_episode` through :func:`run_episodes`.

**Test episodes** differ from training (:func:`evaluate`): the vehicle start is drawn from
``config.initial`` ranges, alpha0 and psi0 are uniformly random grid values, and with
``protocol="random"`` (the default) the flow clock starts at a random time in the flow's period
(winds with a period, i.e. gridded/synthetic frames). ``protocol="paper"`` starts every episode at
flow time 0 (spec 4.1: the flow restarted at frame 1000 for each of the 166 episodes).

**Streams.** ``numpy.random.SeedSequence([seed, EVAL_STREAM_KEY])`` spawns two sets of one
xoshiro stream per episode: the environment streams (initial conditions, flow-time offset, wind
noise) and the policy streams (random actions). Episode i of two evaluations with the same seed
therefore starts from the same state whatever the policy, and results do not depend on the
number of threads or on how the episodes are split into chunks.

**Records** (per episode, per decision and a decimated trajectory) are written by the compiled
kernel into preallocated arrays; :func:`evaluate` returns them as one :class:`xarray.Dataset`
(saved as netCDF by :func:`save_evaluation`). :func:`flight_episode` re-flies one test episode
with its trajectory sampled inside the decisions (every 0.025 s by default), for figures and
animations. All quantities SI (m, s, rad, N, W).

The package has one job per module; every name is importable from :mod:`kitetow.rl.evaluate`:
``records`` (record layouts, the dataset, its file and summary), ``kernels`` (policy codes and
the compiled episode loop), ``policy`` (:class:`Policy`) and ``rollout`` (test episodes,
:func:`evaluate`, :func:`flight_episode`).
"""

from __future__ import annotations

from kitetow.rl.evaluate.kernels import (
    N_PI,
    PI_ACTION,
    PI_ALPHA_TARGET,
    PI_KIND,
    PI_SWITCH,
    POLICY_CONSTANT,
    POLICY_GREEDY,
    POLICY_KINDS,
    POLICY_MIXED,
    POLICY_RANDOM,
    POLICY_REGISTRY,
    POLICY_RULE,
    choose_action,
    play_batch,
    play_episode,
    rule_action,
    sampled_decision,
)
from kitetow.rl.evaluate.policy import (
    Policy,
)
from kitetow.rl.evaluate.records import (
    DECISION_INT,
    DF_BETA,
    DF_REWARD,
    EF_CRASH_T,
    EF_DIST,
    EF_DUR,
    EF_HEIGHT,
    EF_PATH,
    EF_POWER,
    EF_RET,
    EF_T0,
    EF_X,
    EF_X0,
    EF_Y,
    EF_Y0,
    EI_ALPHA0,
    EI_CRASHED,
    EI_FALLBACK,
    EI_LEN,
    EI_NONFINITE,
    EI_PSI0,
    EPISODE_FLOAT,
    EPISODE_INT,
    N_DF,
    N_EF,
    N_EI,
    N_TR,
    TR_ALPHA,
    TR_BETA,
    TR_KX,
    TR_KY,
    TR_KZ,
    TR_POWER,
    TR_PSI,
    TR_T,
    TR_TENSION,
    TR_VX,
    TR_VY,
    TRAJ_FLOAT,
    EpisodeRecords,
    PolicyInfo,
    load_evaluation,
    records_dataset,
    save_evaluation,
    summary,
)
from kitetow.rl.evaluate.rollout import (
    EVAL_STREAM_KEY,
    FLIGHT_SAMPLE_INTERVAL,
    Protocol,
    decisions_per_episode,
    episode_streams,
    eval_defaults,
    evaluate,
    flight_episode,
    flow_period,
    run_episodes,
    switch_decision,
)

__all__ = [
    "DECISION_INT",
    "DF_BETA",
    "DF_REWARD",
    "EF_CRASH_T",
    "EF_DIST",
    "EF_DUR",
    "EF_HEIGHT",
    "EF_PATH",
    "EF_POWER",
    "EF_RET",
    "EF_T0",
    "EF_X",
    "EF_X0",
    "EF_Y",
    "EF_Y0",
    "EI_ALPHA0",
    "EI_CRASHED",
    "EI_FALLBACK",
    "EI_LEN",
    "EI_NONFINITE",
    "EI_PSI0",
    "EPISODE_FLOAT",
    "EPISODE_INT",
    "EVAL_STREAM_KEY",
    "FLIGHT_SAMPLE_INTERVAL",
    "N_DF",
    "N_EF",
    "N_EI",
    "N_PI",
    "N_TR",
    "PI_ACTION",
    "PI_ALPHA_TARGET",
    "PI_KIND",
    "PI_SWITCH",
    "POLICY_CONSTANT",
    "POLICY_GREEDY",
    "POLICY_KINDS",
    "POLICY_MIXED",
    "POLICY_RANDOM",
    "POLICY_REGISTRY",
    "POLICY_RULE",
    "TRAJ_FLOAT",
    "TR_ALPHA",
    "TR_BETA",
    "TR_KX",
    "TR_KY",
    "TR_KZ",
    "TR_POWER",
    "TR_PSI",
    "TR_T",
    "TR_TENSION",
    "TR_VX",
    "TR_VY",
    "EpisodeRecords",
    "Policy",
    "PolicyInfo",
    "Protocol",
    "choose_action",
    "decisions_per_episode",
    "episode_streams",
    "eval_defaults",
    "evaluate",
    "flight_episode",
    "flow_period",
    "load_evaluation",
    "play_batch",
    "play_episode",
    "records_dataset",
    "rule_action",
    "run_episodes",
    "sampled_decision",
    "save_evaluation",
    "summary",
    "switch_decision",
]
