"""Deep-RL on the pumping task: configuration checks, a tiny PPO run through the CLI, the
evaluation on the episode of ``kitetow pump evaluate``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from typer.testing import CliRunner

from kitetow.cli import app
from kitetow.config import Config, ConfigError, dump_config, parse_config
from kitetow.deeprl.envs import make_sb3_vec_env
from kitetow.physics.pump import N_PUMP_ACTIONS
from kitetow.pump_baseline import fly_policies, fly_policy, pump_preset
from kitetow.pump_env import KitePumpEnv
from kitetow.rl.pump_trainer import PumpTrainer
from kitetow.runs import load_metrics

from .conftest import TINY_KWARGS


def _pump_config(algo: str = "ppo", total: int = 128, **deeprl: Any) -> Config:
    """The pumping preset with 3 s episodes (60 decisions) and a tiny [deeprl] section."""
    data = pump_preset().model_dump()
    data["pump"] = {**data["pump"], "duration": 3.0}
    data["deeprl"] = {
        "task": "pump", "algo": algo, "total_decisions": total, "n_envs": 2,
        "checkpoint_every_decisions": 64, "net_arch": [8], "kwargs": TINY_KWARGS[algo],
        **deeprl,
    }  # fmt: skip
    return parse_config(data)


@pytest.mark.parametrize(
    ("deeprl", "match"),
    [
        ({"algo": "sac", "action": "discrete"}, "deeprl.action"),
        ({"algo": "dqn", "action": "box"}, "deeprl.action"),
        ({"observation": "discrete"}, "deeprl.observation"),
        ({"features": ["alpha"]}, "deeprl.features"),
        ({"task": "kite"}, "deeprl.task"),
    ],
)
def test_bad_pump_sections_name_the_key(deeprl: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_config({"deeprl": {"task": "pump", **deeprl}})


def test_bad_task_and_spaces_of_the_env_factory() -> None:
    cfg = Config()
    with pytest.raises(ValueError, match="task = 'walk'"):
        make_sb3_vec_env(cfg, 1, 0, "discrete", "box", task="walk")
    with pytest.raises(ValueError, match="one Box observation"):
        make_sb3_vec_env(cfg, 1, 0, "box", "discrete", task="pump")
    with pytest.raises(ValueError, match="scale_action: action = 'discrete'"):
        make_sb3_vec_env(cfg, 1, 0, "discrete", "box", task="pump", scale_action=True)


def test_fly_policy_is_the_rollout_of_kitetow_pump_evaluate() -> None:
    # a Q table whose greedy action is always 22 (reel out, keep the angles) flies the same
    # episode through the compiled rollout as the Python policy "always 22"
    cfg = _pump_config()
    trainer = PumpTrainer(cfg)
    q = np.zeros((trainer.n_states, N_PUMP_ACTIONS))
    q[:, 22] = 1.0
    want = trainer.rollout(q=q, seed=4, duration=2.0)
    stats, got = fly_policy(cfg, lambda obs: 22, seed=4, duration=2.0)
    np.testing.assert_array_equal(got, want)
    assert stats.flight_time == want[-1, 0]


def test_cli_trains_and_evaluates_ppo_on_the_pump_task(tmp_path: Path) -> None:
    cfg = _pump_config()
    path = tmp_path / "c.toml"
    dump_config(cfg, path)
    runner = CliRunner()
    run = tmp_path / "run"
    r = runner.invoke(app, ["deeprl", "train", str(path), "--out", str(run), "--no-progress"])
    assert r.exit_code == 0, r.output
    m = load_metrics(run)
    assert m["mean_power"].size >= 2  # 128 decisions of 60-decision episodes on 2 envs
    np.testing.assert_allclose(m["mean_power"], m["reel_work"] / m["duration"])
    summary = json.loads((run / "summary.json").read_text())
    assert "final_mean_power_w" in summary
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--length", "2"])
    assert r.exit_code == 0, r.output
    res = json.loads((run / "pump_results.json").read_text())
    for name in ("learned", "feedback", "static"):
        assert "mean_power" in res[name]
    assert res["evaluation_duration_s"] == 2.0
    assert "over_episodes" not in res
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--episodes", "3", "--length", "2"])
    assert r.exit_code == 0, r.output
    three = json.loads((run / "pump_results.json").read_text())
    assert three["learned"] == res["learned"]  # the first episode is the one above
    over = three["over_episodes"]
    assert over["seeds"] == [0, 1, 2]
    for name in ("learned", "feedback"):
        o = over[name]
        assert o["episodes"] == 3
        assert o["to_the_end"] + len(o["crash_times_s"]) == 3
        assert f"{name}: {o['to_the_end']}/3 episodes to the end" in r.output
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--episodes", "0"])
    assert r.exit_code == 2
    assert "--episodes 0" in r.output


def test_cli_bad_task_and_algo(tmp_path: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(app, ["deeprl", "train", "--task", "walk"])
    assert r.exit_code == 2
    assert "--task 'walk'" in r.output
    r = runner.invoke(app, ["deeprl", "train", "--task", "pump", "--algo", "a2c"])
    assert r.exit_code == 2
    assert "--algo 'a2c'" in r.output


def _train_cli(cfg: Config, tmp_path: Path) -> tuple[Path, str]:
    """``kitetow deeprl train`` of ``cfg`` into ``tmp_path/run``: the run and the output."""
    path = tmp_path / "c.toml"
    dump_config(cfg, path)
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["deeprl", "train", str(path), "--out", str(run), "--no-progress"])
    assert r.exit_code == 0, r.output
    return run, r.output


def test_pump_validation_scores_the_energy_of_whole_episodes(tmp_path: Path) -> None:
    """With validation the pump run keeps its best model, ``kitetow deeprl evaluate`` flies it
    (select = "best"), and the score is the reel energy of the validation episodes over their
    full length (a crash ends the energy, not the time)."""
    from kitetow.deeprl.algos import load_model
    from kitetow.deeprl.evaluate import block_actor
    from kitetow.deeprl.runs import BEST_MODEL_FILE, Checkpoint, validation_seed
    from kitetow.rl.pump_trainer import REC_ENERGY

    cfg = _pump_config(validation_episodes=2, validation_duration=2.0, select="best")
    run, output = _train_cli(cfg, tmp_path)
    runner = CliRunner()
    assert "validation at 64 decisions: mean reel power [W]" in output
    assert "best validation: mean reel power [W]" in output
    ck = Checkpoint.load(run)
    best = ck.best
    assert best is not None
    assert [v["decisions"] for v in ck.validation] == [64, 128]
    model = load_model(cfg, run / BEST_MODEL_FILE)
    seeds = [validation_seed(cfg.seed) + i for i in range(2)]
    flights = fly_policies(cfg, block_actor(model, False, seeds), seeds, duration=2.0)
    energy = sum(float(np.sum(rec[:, REC_ENERGY])) for _, rec in flights)
    assert energy / 4.0 == best["score"]
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--length", "2"])
    assert r.exit_code == 0, r.output
    assert json.loads((run / "pump_results.json").read_text())["model"] == BEST_MODEL_FILE
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--length", "2", "--model", "final"])
    assert r.exit_code == 0, r.output
    assert json.loads((run / "pump_results.json").read_text())["model"] == "model.zip"


@pytest.mark.parametrize("scale_action", [False, True])
def test_sac_learns_box_commands_on_the_pump_and_validation_rescores(
    tmp_path: Path, scale_action: bool
) -> None:
    """SAC (Box actions: alpha, psi, reel command) on the pumping task: trained, validated
    and evaluated through the CLI; the best score is the energy of the validation episodes
    flown again from the saved model (mapped from [-1, 1] with ``scale_action``)."""
    from kitetow.deeprl.algos import load_model
    from kitetow.deeprl.evaluate import block_actor
    from kitetow.deeprl.runs import BEST_MODEL_FILE, Checkpoint, validation_seed
    from kitetow.pump_env import config_action_space
    from kitetow.rl.pump_trainer import REC_ACTION, REC_ENERGY, REC_REEL

    cfg = _pump_config(
        "sac", validation_episodes=2, validation_duration=2.0, select="best",
        scale_action=scale_action,
    )  # fmt: skip
    assert cfg.deeprl is not None
    assert cfg.deeprl.action_kind == "box"
    run, output = _train_cli(cfg, tmp_path)
    assert "best validation: mean reel power [W]" in output
    best = Checkpoint.load(run).best
    assert best is not None
    model = load_model(cfg, run / BEST_MODEL_FILE)
    assert model.action_space.shape == (3,)
    space = config_action_space(cfg, "box")
    if scale_action:
        assert float(model.action_space.low[2]) == -1.0
    else:
        assert model.action_space == space
    seeds = [validation_seed(cfg.seed) + i for i in range(2)]
    flights = fly_policies(
        cfg, block_actor(model, False, seeds, space), seeds, duration=2.0, action="box"
    )
    energy = sum(float(np.sum(rec[:, REC_ENERGY])) for _, rec in flights)
    assert energy / 4.0 == best["score"]
    rec = flights[0][1]
    assert np.all(np.isnan(rec[:, REC_ACTION]))
    assert set(np.unique(rec[:, REC_REEL])) <= {0.0, 1.0, 2.0}
    r = CliRunner().invoke(app, ["deeprl", "evaluate", str(run), "--length", "2"])
    assert r.exit_code == 0, r.output
    res = json.loads((run / "pump_results.json").read_text())
    assert res["action"] == "box"
    assert res["model"] == BEST_MODEL_FILE


def test_box_flights_check_the_policys_actions() -> None:
    cfg = _pump_config()
    with pytest.raises(ValueError, match=r"expected \(2, 3\) finite"):
        fly_policies(cfg, lambda obs, run: np.zeros((2, 2)), [0, 1], duration=1.0, action="box")
    with pytest.raises(ValueError, match=r"expected \(1, 3\) finite"):
        fly_policies(cfg, lambda obs, run: [[0.2, np.nan, 1.0]], [0], duration=1.0, action="box")
    # the grid values of the observed angles and the reel-out speed fly as action 22 does
    pc = cfg.pump
    assert pc is not None
    pa = KitePumpEnv(cfg).arrays

    def on_grid(obs: np.ndarray, run: np.ndarray) -> list[list[float]]:
        ia = int(np.argmin(np.abs(pa.alpha - obs[0, 9])))
        ip = int(np.argmin(np.abs(pa.psi - obs[0, 10])))
        return [[float(pa.alpha[ia]), float(pa.psi[ip]), pc.reel_out_speed]]

    ((_, disc),) = fly_policies(cfg, lambda obs, run: [22], [3], duration=1.0)
    ((_, box),) = fly_policies(cfg, on_grid, [3], duration=1.0, action="box")
    np.testing.assert_array_equal(np.delete(disc, 11, axis=1), np.delete(box, 11, axis=1))


def test_cli_evaluates_a_pump_run_in_another_wind(tmp_path: Path) -> None:
    """``--wind W --out DIR``: the model and the controllers fly W from the same start, the
    files go to DIR with ``wind.json``; the run's own results are not touched."""
    run, _ = _train_cli(_pump_config(total=64), tmp_path)
    runner = CliRunner()
    r = runner.invoke(app, ["deeprl", "evaluate", str(run), "--length", "2"])
    assert r.exit_code == 0, r.output
    own = json.loads((run / "pump_results.json").read_text())
    assert own["wind"]["kind"] == "constant"
    out = tmp_path / "linear"
    args = ["deeprl", "evaluate", str(run), "--length", "2", "--wind", "linear", "--out", str(out)]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    got = json.loads((out / "pump_results.json").read_text())
    assert got["wind"]["kind"] == "linear"
    assert got["learned"] != own["learned"]
    assert json.loads((out / "wind.json").read_text())["wind_name"] == "linear"
    assert (out / "cycle.png").stat().st_size > 0
    assert json.loads((run / "pump_results.json").read_text()) == own
    again = runner.invoke(app, args)  # the same run and wind: the folder is reused
    assert again.exit_code == 0, again.output
    for bad, msg in (
        (["--wind", "linear"], "give --out DIR"),
        (["--out", str(tmp_path / "o")], "only with --wind"),
        (["--wind", "constant", "--out", str(out)], "holds the evaluation of"),
    ):
        r = runner.invoke(app, ["deeprl", "evaluate", str(run), *bad])
        assert r.exit_code == 2, r.output
        assert msg in r.output


def test_episodes_summary_counts_energy_over_the_full_length() -> None:
    """A crashed episode's energy counts over the full length; cycle powers and peak tensions
    only of the episodes that flew to the end."""
    from kitetow.analysis.pump import episodes_summary
    from kitetow.pump_baseline import CycleStats
    from kitetow.rl.pump_trainer import N_REC, REC_ENERGY

    nan = float("nan")
    rec_a, rec_b = np.zeros((4, N_REC)), np.zeros((2, N_REC))
    rec_a[:, REC_ENERGY] = [100.0, 200.0, 300.0, 400.0]
    rec_b[:, REC_ENERGY] = [50.0, 50.0]
    flights = [
        (CycleStats(3, 950.0, 300.0, 4e4, 2.0, 1.0, 10.0, "time_limit"), rec_a),
        (CycleStats(0, nan, nan, 3e4, nan, nan, 0.1, "crashed"), rec_b),
    ]
    got = episodes_summary(flights, 10.0)
    assert got == {
        "episodes": 2, "to_the_end": 1, "mean_power_w": (100.0 + 10.0) / 2,
        "cycle_power_w": [950.0, 950.0], "peak_tension_n": [4e4, 4e4], "crash_times_s": [0.1],
    }  # fmt: skip


def test_cli_action_override(tmp_path: Path) -> None:
    from kitetow.cli.deeprl_cmd import _train_config

    cfg = _train_config(None, "pump", "ppo", "box")
    assert cfg.deeprl is not None
    assert (cfg.deeprl.algo, cfg.deeprl.action_kind) == ("ppo", "box")
    path = tmp_path / "box.toml"
    dump_config(cfg, path)
    # a new algorithm keeps the configuration's space when it takes it, else its default
    sac = _train_config(path, None, "sac")
    dqn = _train_config(path, None, "dqn")
    assert sac.deeprl is not None
    assert dqn.deeprl is not None
    assert (sac.deeprl.action_kind, dqn.deeprl.action_kind) == ("box", "discrete")
    runner = CliRunner()
    r = runner.invoke(app, ["deeprl", "train", "--task", "pump", "--action", "grid"])
    assert r.exit_code == 2
    assert "--action 'grid': valid: discrete, box" in r.output
    r = runner.invoke(app, ["deeprl", "train", "--resume", str(tmp_path), "--action", "box"])
    assert r.exit_code == 2
    assert "--action cannot be used with --resume" in r.output
