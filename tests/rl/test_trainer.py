"""The compiled trainer: agreement with a step-by-step Python reference, chunk and
checkpoint invariance, thread-count independence, metrics sanity."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from conftest import small_config
from kitetow.physics.decision import run_decision
from kitetow.physics.layout import CRASHED, N_OUT, NONFINITE, O_BETA, RUNNING, S_T, S_VX, S_WIND_T0
from kitetow.rl.episode import reset_env_py
from kitetow.rl.rewards import crash_penalty, decision_reward
from kitetow.rl.sarsa import act_and_learn, learn_terminal
from kitetow.rl.spaces import ObservationSpace
from kitetow.rl.trainer import Trainer, TrainerState, concat_metrics
from kitetow.wind import ConstantWind


def _run(
    trainer: Trainer,
    state: TrainerState,
    max_episodes: int = 10**9,
    max_decisions: int | None = None,
) -> dict[str, np.ndarray]:
    parts = []
    while not state.done:
        parts.append(trainer.run_chunk(state, max_episodes, max_decisions))
    return concat_metrics(parts)


def _metrics_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def trainer() -> Trainer:
    return Trainer(small_config())


def test_matches_python_reference(trainer: Trainer) -> None:
    """K = 1: the compiled loop equals the spec's update order written out in Python."""
    cfg = trainer.config
    state = trainer.init_state(3)
    ref = state.copy()
    budget = 600
    state.budget[0] = budget
    metrics = _run(trainer, state)

    space = ObservationSpace.from_config(cfg)
    p = trainer.phys
    s = ref.env_state[0]
    rng = ref.env_rng[0]
    out = np.zeros(N_OUT)
    obs = int(ref.cur_obs[0])
    has_prev, s0, a0, r0 = False, 0, 0, 0.0
    ret, returns, x0 = 0.0, [], float(ref.ep_x0[0])
    t = 0
    dists = []
    while t < budget:
        a, _eps, _eta = act_and_learn(
            ref.q, ref.visits, trainer.sp, ref.agent_rng, t, obs, has_prev, s0, a0, r0,
            ref.tr_sa[0], ref.tr_val[0], ref.tr_pos[0], ref.tr_n[0:1],
        )  # fmt: skip
        t += 1
        st = run_decision(s, p.p, p.cl, p.cd, p.psi, int(a), trainer.step, trainer.wind.kernel,
                          trainer.wind.data, rng, out)  # fmt: skip
        r = float(decision_reward(out, trainer.rp))
        ret += r
        if st == RUNNING:
            has_prev, s0, a0, r0 = True, obs, int(a), r
            obs = space.observe(int(s[13]), int(s[14]), float(out[O_BETA]))
            continue
        r_term = float(crash_penalty(s[S_T], trainer.rp)) if st in (CRASHED, NONFINITE) else 0.0
        learn_terminal(ref.q, ref.visits, trainer.sp, obs, int(a), r, r_term,
                     ref.tr_sa[0], ref.tr_val[0], ref.tr_pos[0], ref.tr_n[0:1])  # fmt: skip
        returns.append(ret + r_term)
        dists.append(s[S_VX] - x0)
        x0, _ = reset_env_py(s, p.p, trainer.ic, rng, p.n_alpha, p.n_psi)
        obs = space.observe(int(s[13]), int(s[14]), 0.0)
        has_prev, ret = False, 0.0
    assert len(returns) >= 5
    np.testing.assert_array_equal(state.q, ref.q)
    np.testing.assert_array_equal(state.visits, ref.visits)
    np.testing.assert_array_equal(metrics["return"], returns)
    np.testing.assert_array_equal(metrics["distance"], dists)
    np.testing.assert_array_equal(state.env_state, ref.env_state)


def test_chunk_boundaries_do_not_change_results(trainer: Trainer) -> None:
    a = trainer.init_state(1)
    ma = _run(trainer, a)
    b = trainer.init_state(1)
    mb = _run(trainer, b, max_episodes=1, max_decisions=17)
    assert a.equal(b)
    _metrics_equal(ma, mb)


def test_save_load_in_the_middle(trainer: Trainer, tmp_path: Path) -> None:
    a = trainer.init_state(2)
    ma = _run(trainer, a)
    b = trainer.init_state(2)
    m1 = trainer.run_chunk(b, 10**9, max_decisions=1234)
    b.save(tmp_path / "state.npz")
    c = TrainerState.load(tmp_path / "state.npz")
    assert c.equal(b)
    trainer.check_state(c)
    m2 = _run(trainer, c)
    assert a.equal(c)
    _metrics_equal(ma, concat_metrics([m1, m2]))
    assert not list(tmp_path.glob("*.tmp"))


def test_state_of_another_config_is_rejected(trainer: Trainer) -> None:
    other = Trainer(small_config(reward={"low_factor": 0.3}))
    with pytest.raises(ValueError, match="another configuration"):
        other.check_state(trainer.init_state(0))


def test_budget_is_exact(trainer: Trainer) -> None:
    st = trainer.init_state(0)
    m = _run(trainer, st, max_episodes=7)
    assert st.decisions == trainer.budget == 3000
    assert st.done
    assert m["length"].sum() <= 3000
    assert m["decisions"][-1] <= 3000
    assert trainer.run_chunk(st, 5)["return"].size == 0  # nothing left to do
    assert st.visits.sum() == 3000


def test_metrics_sanity(trainer: Trainer) -> None:
    cfg = trainer.config
    st = trainer.init_state(4)
    m = _run(trainer, st)
    n_full = cfg.episode.n_decisions(cfg.control.decision_interval)  # 41
    assert np.all(m["length"] >= 1)
    assert np.all(m["length"] <= n_full)
    np.testing.assert_array_equal(m["episode"], np.arange(m["episode"].size))
    np.testing.assert_allclose(m["distance"], m["x_final"] - m["x0"])
    assert np.all((m["x0"] >= 0) & (m["x0"] < 100) & (m["y0"] >= -20) & (m["y0"] < 20))
    full = m["crashed"] == 0
    assert np.all(m["length"][full] == n_full)
    np.testing.assert_allclose(m["duration"][full], cfg.episode.duration + cfg.integrator.dt)
    assert np.all(np.isnan(m["crash_time"][full]))
    crashed = m["crashed"] == 1
    assert crashed.any()
    assert full.any()
    np.testing.assert_array_equal(m["crash_time"][crashed], m["duration"][crashed])
    assert np.all(m["return"][crashed] < -500)  # -1000 penalty (crash before 200 s)
    assert np.all(m["nonfinite"] == 0)
    assert np.all(m["env"] == 0)
    assert np.all(np.diff(m["decisions"]) == m["length"][1:])
    assert np.all((m["eps"] > 0) & (m["eps"] <= cfg.sarsa.eps0))
    assert np.all((m["eta"] > 0) & (m["eta"] <= cfg.sarsa.lr0))


def test_threads_do_not_change_results_in_process() -> None:
    cfg = small_config(train={"n_envs": 3, "budget_decisions": 2500})
    tr = Trainer(cfg)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = tr.init_state(0)
        ma = _run(tr, a, max_episodes=13)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        b = tr.init_state(0)
        mb = _run(tr, b, max_episodes=13)
    finally:
        numba.set_num_threads(old)
    assert a.equal(b)
    _metrics_equal(ma, mb)
    assert set(ma["env"].tolist()) == {0, 1, 2}


def test_batch_mode_shares_one_table() -> None:
    cfg = small_config(train={"n_envs": 4, "budget_decisions": 2000})
    tr = Trainer(cfg)
    st = tr.init_state(0)
    m = _run(tr, st)
    assert st.visits.sum() == 2000
    assert st.decisions == 2000
    # in lockstep the environments take turns: each has done ~500 decisions in total
    per_env = [m["length"][m["env"] == k].sum() + st.ep_length[k] for k in range(4)]
    assert per_env == [500, 500, 500, 500]


@pytest.mark.parametrize("kind", ["gridded", "lognoise", "constant"])
def test_batch_physics_for_every_wind_and_thread_count(kind: str) -> None:
    """K = 16: every wind goes through the SIMD kernel with semi-implicit Euler (fused, staged
    or prefetched), RK4 only with a fused wind; 1 and 2 threads give bit-identical runs."""
    from kitetow.physics.batch import BATCH_FUSED, BATCH_PREFETCHED, BATCH_STAGED
    from kitetow.wind.gridded import GriddedWind

    wind = None
    if kind == "gridded":
        rng = np.random.default_rng(5)
        frames = 12.0 + 2.0 * rng.standard_normal((5, 11, 12, 16, 3)).astype(np.float32)
        wind = GriddedWind(frames, np.linspace(0.0, 60.0, 11), x0=0.0, dx=20.0, y0=-120.0,
                           dy=20.0, dt_frame=2.0)  # fmt: skip
        cfg = small_config(train={"n_envs": 16, "budget_decisions": 1600})
    else:
        cfg = small_config(wind={"kind": kind}, train={"n_envs": 16, "budget_decisions": 1600})
    tr = Trainer(cfg, wind=wind)
    assert tr.batch_physics
    expected = {"constant": BATCH_FUSED, "lognoise": BATCH_PREFETCHED, "gridded": BATCH_STAGED}
    assert tr.wind_hooks == expected[kind]
    # RK4 samples the wind four times a step: only a fused wind goes through the SIMD kernel
    rk4 = cfg.model_copy(update={"integrator": cfg.integrator.model_copy(update={"scheme": "rk4"})})
    assert Trainer(rk4, wind=wind).batch_physics == (kind == "constant")
    assert not Trainer(small_config(train={"n_envs": 15})).batch_physics
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = tr.init_state(0)
        ma = _run(tr, a)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = tr.init_state(0)
        mb = _run(tr, b)
    finally:
        numba.set_num_threads(old)
    assert a.equal(b)
    _metrics_equal(ma, mb)
    assert a.decisions == 1600
    assert ma["return"].size > 16


class _OffsetWind(ConstantWind):
    @property
    def time_offset_range(self) -> float:
        return 100.0


def test_random_initial_controls_and_flow_offset() -> None:
    cfg = small_config(initial={"alpha0_deg": "random", "psi0_deg": "random"}, train={"n_envs": 16})
    tr = Trainer(cfg, wind=_OffsetWind())
    st = tr.init_state(0)
    ia, ip, _ = tr.space.unravel(st.cur_obs)
    assert len(set(ia.tolist())) > 3
    assert len(set(ip.tolist())) > 3
    t0 = st.env_state[:, S_WIND_T0]
    assert np.all((t0 >= 0) & (t0 < 100))
    assert len(set(t0.tolist())) == 16
    # the paper's training start: alpha0 = 20 deg (index 7), psi0 = 0 (index 5), flow clock 0
    st0 = Trainer(small_config(train={"n_envs": 4})).init_state(0)
    ia0, ip0, ib0 = tr.space.unravel(st0.cur_obs)
    assert set(ia0.tolist()) == {7}
    assert set(ip0.tolist()) == {5}
    assert set(ib0.tolist()) == {4}
    assert np.all(st0.env_state[:, S_WIND_T0] == 0)


def test_initial_controls_must_be_on_the_grid() -> None:
    with pytest.raises(ValueError, match=r"initial.alpha0_deg = 19.0"):
        Trainer(small_config(initial={"alpha0_deg": 19.0}))


def test_variants_run(trainer: Trainer) -> None:
    for algo in ("expected_sarsa", "sarsa_lambda", "q_learning"):
        tr = Trainer(small_config(sarsa={"algorithm": algo}))
        st = tr.init_state(0)
        m = _run(tr, st)
        assert st.done
        assert m["return"].size > 10
        assert np.all(np.isfinite(st.q))
        assert np.all(st.tr_n == 0) or algo == "sarsa_lambda"


_SCRIPT = textwrap.dedent(
    """
    import hashlib, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from conftest import small_config
    from kitetow.rl.trainer import Trainer
    cfg = small_config(wind={{"kind": "lognoise"}}, train={{"n_envs": 4, "budget_decisions": 3000}})
    tr = Trainer(cfg)
    st = tr.init_state(11)
    h = hashlib.sha256()
    while not st.done:
        m = tr.run_chunk(st, 5)
        for k in sorted(m):
            h.update(np.ascontiguousarray(m[k]).tobytes())
    for name, arr in sorted(st.as_arrays().items()):
        h.update(name.encode()); h.update(np.ascontiguousarray(arr).tobytes())
    print("HASH", h.hexdigest(), st.episodes)
    """
)


@pytest.mark.slow
def test_threads_do_not_change_results_subprocess() -> None:
    """NUMBA_NUM_THREADS = 1 and 2 in separate processes give bit-identical runs (noisy wind)."""
    script = _SCRIPT.format(tests=str(Path(__file__).parent))
    procs = []
    for n in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": n}
        procs.append(subprocess.Popen([sys.executable, "-c", script], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))  # fmt: skip
    outs = []
    for pr in procs:
        so, se = pr.communicate(timeout=900)
        assert pr.returncode == 0, se
        outs.append(next(line for line in so.splitlines() if line.startswith("HASH")))
    assert outs[0] == outs[1]
    assert int(outs[0].split()[2]) > 10
    assert hashlib.sha256(outs[0].encode()).hexdigest()  # non-empty


def test_warm_start_from_a_q_file(tmp_path: Path) -> None:
    q = np.arange(792 * 9, dtype=float).reshape(792, 9)
    np.save(tmp_path / "q.npy", q)
    np.savetxt(tmp_path / "q.csv", q, delimiter=",")
    for name in ("q.npy", "q.csv"):
        st = Trainer(small_config(sarsa={"q_init_path": str(tmp_path / name)})).init_state(0)
        np.testing.assert_array_equal(st.q, q)
    np.save(tmp_path / "bad.npy", q[:10])
    with pytest.raises(ValueError, match=r"q_init_path = .*bad.npy.*shape \(10, 9\)"):
        Trainer(small_config(sarsa={"q_init_path": str(tmp_path / "bad.npy")})).init_state(0)
