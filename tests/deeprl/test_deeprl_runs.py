"""Deep-RL runs: smoke training, run directory, resume, determinism, evaluation.

Each run is a few hundred decisions of 2.5 s episodes (tests/deeprl/conftest.py); the first
test loads the environment kernels (from the shared cache) and imports torch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from typer.testing import CliRunner

from kitetow.cli import app
from kitetow.config import Config, ConfigError, dump_config, load_config, parse_config
from kitetow.deeprl.evaluate import DeepPolicy, evaluate_deep, load_deep_policy
from kitetow.deeprl.runs import (
    CHECKPOINT_JSON,
    MODEL_FILE,
    Checkpoint,
    create_deep_run,
    train_deep_run,
)
from kitetow.physics.params import pack
from kitetow.rl.episode import FLOAT_COLUMNS, INT_COLUMNS
from kitetow.rl.evaluate import Policy, evaluate, summary
from kitetow.rl.spaces import ObservationSpace
from kitetow.runs import RunError, load_metrics, load_run_config

from .conftest import tiny_config


def _check_run_dir(run: Path, config: Config, decisions: int) -> dict[str, Any]:
    assert load_run_config(run) == config
    assert (run / MODEL_FILE).is_file()
    status = json.loads((run / "status.json").read_text())
    assert status["status"] == "complete"
    assert status["decisions"] == decisions >= config.deeprl.total_decisions  # type: ignore[union-attr]
    m = load_metrics(run)
    names = {n for n, _ in FLOAT_COLUMNS} | {n for n, _ in INT_COLUMNS} | {"wall_time"}
    assert set(m) == names
    n = m["distance"].size
    assert n >= 1
    assert np.array_equal(m["episode"], np.arange(n))
    assert np.all(np.diff(m["decisions"]) >= 0)
    assert m["decisions"][-1] <= decisions
    assert np.all(m["length"] >= 1)
    assert np.all(m["duration"] > 0)
    assert np.allclose(m["distance"], m["x_final"] - m["x0"])
    assert json.loads((run / "meta.json").read_text())["format"] == "kitetow-deeprl-run-1"
    return m


@pytest.mark.parametrize(
    ("algo", "action"),
    [("ppo", "discrete"), ("dqn", "discrete"), ("sac", "box"), ("td3", "box"), ("ppo", "box")],
    ids=["ppo", "dqn", "sac", "td3", "ppo-box"],
)
def test_smoke_training_writes_a_run_directory(tmp_path: Path, algo: str, action: str) -> None:
    cfg = tiny_config(algo, total=160, action=action)
    run = create_deep_run(cfg, tmp_path / "run")
    res = train_deep_run(run, progress=False)
    assert res.status == "complete"
    m = _check_run_dir(run, cfg, res.decisions)
    assert np.all(np.isfinite(m["return"]))
    ck = Checkpoint.load(run)
    assert ck.decisions == res.decisions
    assert (ck.replay_buffer is not None) == (algo != "ppo")
    # only the files of the last checkpoint are kept
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == sorted(
        Path(n).name for n in (ck.model, ck.replay_buffer) if n is not None
    )
    if action == "box":
        _check_box_evaluation(run, cfg)


def _check_box_evaluation(run: Path, cfg: Config) -> None:
    """A trained Box model flies the test episodes; an episode's flight does not depend on
    how many others are flown (the model always sees blocks of ``chunk`` rows)."""
    policy = load_deep_policy(run)
    assert policy.action == "box"
    three = evaluate_deep(cfg, policy, chunk=2)
    assert three.sizes["episode"] == 3
    assert json.loads(three.attrs["policy_json"])["action"] == "box"
    assert np.all(np.isfinite(three["distance"].values))
    assert np.all(three["length"].values >= 1)
    ph = pack(cfg)
    alpha = three["alpha"].values
    ok = np.isfinite(alpha)
    assert np.all((alpha[ok] >= np.float32(ph.alpha[0])) & (alpha[ok] <= np.float32(ph.alpha[-1])))
    assert np.all(np.isin(three["dec_action"].values, np.arange(-1, 9)))
    one = evaluate_deep(cfg, policy, n_episodes=1, chunk=2)
    for v in one.data_vars:
        assert np.array_equal(one[v].values, three[v].values[:1], equal_nan=True), v


def test_interrupted_run_resumes_and_continues_the_count(tmp_path: Path) -> None:
    cfg = tiny_config("dqn", total=200)
    runs = [_interrupted_and_resumed(cfg, tmp_path / name) for name in ("a", "b")]
    # reproducible: the same checkpoint resumes to the same run
    ma, mb = load_metrics(runs[0]), load_metrics(runs[1])
    for k in ma:
        if k != "wall_time":
            assert np.array_equal(ma[k], mb[k], equal_nan=True), k
    for wa, wb in zip(_weights(runs[0]), _weights(runs[1]), strict=True):
        assert np.array_equal(wa, wb)


def _interrupted_and_resumed(cfg: Config, out: Path) -> Path:
    run = create_deep_run(cfg, out)
    first = train_deep_run(run, progress=False, max_decisions=100)
    assert first.status == "interrupted"
    assert first.exit_code == 130
    ck = Checkpoint.load(run)
    assert ck.decisions == first.decisions == 100
    assert ck.replay_buffer is not None
    before = load_metrics(run)
    with pytest.raises(Exception, match="continue it with: kitetow deeprl train --resume"):
        train_deep_run(run, progress=False)
    second = train_deep_run(run, resume=True, progress=False)
    assert second.status == "complete"
    assert second.decisions == 200
    m = _check_run_dir(run, cfg, 200)
    n0 = before["distance"].size
    assert np.array_equal(m["distance"][:n0], before["distance"])
    assert m["decisions"][n0] > 100  # episodes after the resume count on from the checkpoint
    assert np.all(np.diff(m["wall_time"]) >= 0)
    return run


def _weights(run: Path) -> list[np.ndarray]:
    from kitetow.deeprl.algos import load_model

    model = load_model(load_run_config(run), run / Checkpoint.load(run).model)
    return [p.detach().numpy().copy() for p in model.policy.parameters()]


def test_one_seed_one_result(tmp_path: Path) -> None:
    cfg = tiny_config("ppo", total=128)
    runs = []
    for name in ("a", "b"):
        run = create_deep_run(cfg, tmp_path / name)
        assert train_deep_run(run, progress=False).status == "complete"
        runs.append(run)
    ma, mb = load_metrics(runs[0]), load_metrics(runs[1])
    for k in ma:
        if k != "wall_time":
            assert np.array_equal(ma[k], mb[k], equal_nan=True), k
    for wa, wb in zip(_weights(runs[0]), _weights(runs[1]), strict=True):
        assert np.array_equal(wa, wb)
    other = create_deep_run(cfg.model_copy(update={"seed": 8}), tmp_path / "c")
    train_deep_run(other, progress=False)
    assert not np.array_equal(load_metrics(other)["x0"], ma["x0"])


class _Constant:
    """A stand-in model: the same action in every observation."""

    def __init__(self, action: int) -> None:
        self.action = action

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        assert deterministic
        return np.full(len(obs), self.action), None


@pytest.mark.parametrize("observation", ["discrete", "box"])
def test_deep_evaluation_flies_the_tabular_test_episodes(observation: str) -> None:
    """A model choosing what a tabular policy chooses flies the same episodes, bit for bit."""
    cfg = parse_config({"seed": 2, "evaluate": {"episodes": 4, "duration": 6.0}})
    deep = evaluate_deep(cfg, DeepPolicy("c", _Constant(5), "ppo", observation), chunk=3)
    tab = evaluate(cfg, Policy.constant(5))
    for v in tab.data_vars:
        assert np.array_equal(deep[v].values, tab[v].values, equal_nan=True), v
    assert deep.attrs["policy_kind"] == "deep"
    assert summary(deep)["crashes"] == summary(tab)["crashes"]


class _GridCommand:
    """A stand-in Box model: the (alpha, psi) targets [rad] on the grid that the discrete
    action ``action`` reaches from the observed angles."""

    def __init__(self, cfg: Config, action: int, observation: str) -> None:
        ph = pack(cfg)
        self.alpha, self.psi = ph.alpha, ph.psi
        self.n_beta = ObservationSpace.from_config(cfg).n_beta
        self.move = (action // 3 - 1, action % 3 - 1)
        self.observation = observation

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        assert deterministic
        n_psi = self.psi.shape[0]
        if self.observation == "discrete":
            ia, ip = obs // (self.n_beta * n_psi), (obs // self.n_beta) % n_psi
        else:  # features alpha, psi, beta (float32 of the applied angles)
            ia = np.abs(self.alpha[None, :] - obs[:, :1]).argmin(axis=1)
            ip = np.abs(self.psi[None, :] - obs[:, 1:2]).argmin(axis=1)
        ja = np.clip(ia + self.move[0], 0, self.alpha.shape[0] - 1)
        jp = np.clip(ip + self.move[1], 0, n_psi - 1)
        # float64: a float32 command misses the grid value by up to 1e-8 rad (another flight)
        return np.stack([self.alpha[ja], self.psi[jp]], axis=1), None


@pytest.mark.parametrize("observation", ["discrete", "box"])
def test_box_commands_on_the_grid_fly_the_tabular_test_episodes(observation: str) -> None:
    """Box commands to the grid values of a discrete action fly its episodes, bit for bit;
    ``dec_action`` records the grid move each command made."""
    cfg = parse_config({"seed": 2, "evaluate": {"episodes": 4, "duration": 6.0}})
    action = 2  # alpha down, psi up: both reach the end of their grid in some episodes
    model = _GridCommand(cfg, action, observation)
    deep = evaluate_deep(cfg, DeepPolicy("g", model, "sac", observation, action="box"), chunk=3)
    tab = evaluate(cfg, Policy.constant(action))
    for v in tab.data_vars:
        if v != "dec_action":
            assert np.array_equal(deep[v].values, tab[v].values, equal_nan=True), v
    ia, ip = tab["dec_i_alpha"].values.astype(int), tab["dec_i_psi"].values.astype(int)
    da = np.clip(ia - 1, 0, model.alpha.shape[0] - 1) - ia
    dp = np.clip(ip + 1, 0, model.psi.shape[0] - 1) - ip
    made = np.where(tab["dec_action"].values >= 0, 3 * (da + 1) + dp + 1, -1)
    assert np.array_equal(deep["dec_action"].values, made)
    assert set(np.unique(made)) >= {action, 5}  # both the full move and psi alone occur


def test_cli_train_and_evaluate_a_deep_run(tmp_path: Path) -> None:
    cfg = tiny_config("ppo", total=64)
    path = tmp_path / "c.toml"
    dump_config(cfg, path)
    runner = CliRunner()
    run = tmp_path / "run"
    r = runner.invoke(app, ["deeprl", "train", str(path), "--out", str(run), "--no-progress"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["deeprl", "train", str(path), "--out", str(run), "--no-progress"])
    assert r.exit_code == 2
    assert "kitetow deeprl train --resume" in r.output
    r = runner.invoke(app, ["evaluate", str(run), "-p", "learned", "-p", "fixed", "--no-progress"])
    assert r.exit_code == 0, r.output
    report = json.loads((run / "eval" / "summary.json").read_text())
    for name in ("learned", "fixed"):
        assert report[name]["episodes"] == 3
        for key in ("distance_median_m", "distance_mean_m", "crashes", "crash_fraction"):
            assert key in report[name]
    r = runner.invoke(app, ["evaluate", str(run), "-p", "mixed", "--no-progress"])
    assert r.exit_code == 2
    assert "needs a Q table" in r.output
    r = runner.invoke(app, ["evaluate", str(run), "--model", "best", "--no-progress"])
    assert r.exit_code == 2
    assert "no validated model" in r.output
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--model", "last", "--no-progress"])
    assert r.exit_code == 2
    assert "--model 'last': valid: final, best" in r.output
    assert (run / CHECKPOINT_JSON).exists()
    assert load_config(run / "config.toml").deeprl == cfg.deeprl


def _validation_decisions(run: Path) -> list[int]:
    return [int(v["decisions"]) for v in Checkpoint.load(run).validation]


def test_validation_keeps_the_best_model_and_changes_nothing_else(tmp_path: Path) -> None:
    """Every checkpoint validates; the best model is the one of the highest score (the first
    of equal ones), it is what the evaluation flies with select = "best", and its score is the
    one recorded. Training itself is the same bits as without validation."""
    from kitetow.deeprl.algos import load_model
    from kitetow.deeprl.runs import BEST_MODEL_FILE, Validator

    plain = tiny_config("ppo", total=256)
    cfg = tiny_config(
        "ppo", total=256, validation_episodes=2, validation_duration=5.0, select="best"
    )
    runs = {}
    for name, c in (("plain", plain), ("val", cfg)):
        runs[name] = create_deep_run(c, tmp_path / name)
        assert train_deep_run(runs[name], progress=False).status == "complete"
    run = runs["val"]
    ma, mb = load_metrics(runs["plain"]), load_metrics(run)
    for k in ma:
        if k != "wall_time":
            assert np.array_equal(ma[k], mb[k], equal_nan=True), k
    for wa, wb in zip(_weights(runs["plain"]), _weights(run), strict=True):
        assert np.array_equal(wa, wb)
    ck = Checkpoint.load(run)
    assert _validation_decisions(run) == [64, 128, 192, 256]
    scores = [v["score"] for v in ck.validation]
    best = ck.best
    assert best is not None
    assert best["score"] == max(scores)
    assert best["decisions"] == ck.validation[scores.index(max(scores))]["decisions"]
    assert ck.best_model == f"checkpoints/best_{int(best['decisions']):012d}.zip"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == sorted(
        Path(n).name for n in (ck.model, ck.best_model) if n is not None
    )
    summary = json.loads((run / "summary.json").read_text())["validation"]
    assert summary["best_score"] == best["score"]
    assert summary["history"] == ck.validation
    assert "validation" not in json.loads((runs["plain"] / "summary.json").read_text())
    policy = load_deep_policy(run)
    assert policy.meta["model"] == BEST_MODEL_FILE
    assert load_deep_policy(run, model="final").meta["model"] == MODEL_FILE
    assert load_deep_policy(runs["plain"]).meta["model"] == MODEL_FILE
    with pytest.raises(RunError, match="no validated model"):
        load_deep_policy(runs["plain"], model="best")
    with pytest.raises(ValueError, match="model = 'last'"):
        load_deep_policy(run, model="last")
    from kitetow.wind import make_wind

    validator = Validator(cfg, make_wind(cfg.wind))
    assert validator.score(load_model(cfg, run / BEST_MODEL_FILE)) == best["score"]
    assert validator.score(load_model(cfg, run / MODEL_FILE)) == scores[-1]
    # the validation episodes are not the test episodes
    test = evaluate_deep(cfg, policy, n_episodes=2, duration=5.0)
    val = evaluate_deep(cfg, policy, n_episodes=2, duration=5.0, seed=validator.seed)
    assert not np.array_equal(test["x0"].values, val["x0"].values)


def test_validation_history_survives_an_interruption(tmp_path: Path) -> None:
    cfg = tiny_config("ppo", total=256, validation_episodes=1, validation_duration=5.0)
    whole = create_deep_run(cfg, tmp_path / "whole")
    train_deep_run(whole, progress=False)
    run = create_deep_run(cfg, tmp_path / "sliced")
    assert train_deep_run(run, progress=False, max_decisions=128).status == "interrupted"
    assert _validation_decisions(run) == [64, 128]
    first = Checkpoint.load(run).validation
    assert first == [
        {**v, "wall_time_s": w["wall_time_s"]}
        for v, w in zip(Checkpoint.load(whole).validation[:2], first, strict=True)
    ]
    assert train_deep_run(run, resume=True, progress=False).status == "complete"
    assert _validation_decisions(run) == [64, 128, 192, 256]
    assert Checkpoint.load(run).validation[:2] == first
    assert (run / "best_model.zip").is_file()


def test_select_best_needs_validation() -> None:
    from kitetow.config import ConfigError

    with pytest.raises(ConfigError, match=r"deeprl\.select"):
        parse_config({"deeprl": {"select": "best"}})
    with pytest.raises(ConfigError, match=r"deeprl\.validation_episodes"):
        parse_config({"deeprl": {"validation_episodes": -1}})
    with pytest.raises(ConfigError, match=r"deeprl\.validation_duration"):
        parse_config({"deeprl": {"validation_episodes": 1, "validation_duration": 0.0}})


def test_td3_explores_with_its_own_noise_stream_saved_with_the_model(tmp_path: Path) -> None:
    """TD3's default exploration noise (0.1 of the half range) comes from one explicit stream
    for all environments: different noise per environment, the same for the same seed, and
    the model file carries the stream's state on to a resumed run."""
    from kitetow.deeprl.algos import load_model
    from kitetow.deeprl.noise import GaussianActionNoise

    cfg = tiny_config("td3", total=96, n_envs=2)
    run = create_deep_run(cfg, tmp_path / "run")
    train_deep_run(run, progress=False)
    ck = Checkpoint.load(run)
    model = load_model(cfg, run / ck.model)
    noise = model.action_noise
    assert isinstance(noise, GaussianActionNoise)
    assert noise.sigma == 0.1
    again = load_model(cfg, run / ck.model).action_noise
    a, b = noise(), again()
    assert a.shape == (2, 2)
    assert np.array_equal(a, b)  # the saved state, not a fresh stream
    assert not np.array_equal(a[0], a[1])
    fresh = GaussianActionNoise(0.1, 2, 2, cfg.seed)()
    assert not np.array_equal(a, fresh)  # 96 decisions of training drew from it
    # a second run of the same configuration draws the same noise and learns the same
    other = create_deep_run(cfg, tmp_path / "other")
    train_deep_run(other, progress=False)
    for wa, wb in zip(_weights(run), _weights(other), strict=True):
        assert np.array_equal(wa, wb)
    sac = tiny_config("sac", total=64)
    assert sac.deeprl is not None
    assert sac.deeprl.noise_sigma == 0.0


@pytest.mark.parametrize(
    ("deeprl", "match"),
    [
        ({"algo": "ppo", "action_noise": 0.1}, r"deeprl\.action_noise = 0\.1: only sac and td3"),
        ({"algo": "td3", "action_noise": -0.1}, r"deeprl\.action_noise = -0\.1: expected a"),
        ({"algo": "td3", "action_noise": [0.1, -0.2]}, r"standard deviation >= 0, or one per"),
        ({"algo": "td3", "action_noise": []}, r"deeprl\.action_noise"),
        ({"algo": "td3", "kwargs": {"action_noise": 0.1}}, r"set deeprl\.action_noise"),
    ],
)
def test_bad_action_noise_names_the_key(deeprl: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_config({"deeprl": deeprl})


def test_action_noise_per_action(tmp_path: Path) -> None:
    """One standard deviation per action: a zero leaves that action without noise; a list of
    the wrong length is refused when the model is built, naming the key."""
    from kitetow.deeprl.algos import load_model

    cfg = tiny_config("td3", total=64, action_noise=[0.0, 0.3])
    run = create_deep_run(cfg, tmp_path / "run")
    train_deep_run(run, progress=False)
    noise = load_model(cfg, run / Checkpoint.load(run).model).action_noise
    draws = np.array([noise() for _ in range(200)])
    assert np.all(draws[..., 0] == 0.0)
    np.testing.assert_allclose(draws[..., 1].std(), 0.3, rtol=0.15)
    bad = tiny_config("td3", total=64, action_noise=[0.1, 0.1, 0.1])
    with pytest.raises(ConfigError, match=r"action_noise = \[0\.1, 0\.1, 0\.1\]: 3 values for 2"):
        train_deep_run(create_deep_run(bad, tmp_path / "bad"), progress=False)
