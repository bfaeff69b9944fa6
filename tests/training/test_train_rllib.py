"""training/train_rllib.py: a short RLlib run, its checkpoint, resuming, and the policy
scored by the evaluation like an SB3 one.

These need the ``scale`` extra (Ray RLlib) and ``train``; `make test` installs both. Ray
runs locally here (one process per env runner); tests/test_cluster.py runs a real cluster."""

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))

import train_rllib  # noqa: E402

from flapmav_env import FlapMavVectorEnv  # noqa: E402
from flapmav_env.envs import rllib  # noqa: E402
from flapmav_env.study.evaluation import learned_agent, score  # noqa: E402
from tests.training.small import OVERRIDES  # noqa: E402

SMALL = [*OVERRIDES, "ppo.n_epochs=2"]
CONFIG = ROOT / "training" / "configs" / "hover.toml"


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def run(local_ray, tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib")
    cfg = train_rllib.load_config(CONFIG, SMALL)
    cfg["total_timesteps"] = 512
    first = train_rllib.train(cfg, 3, out, resume=False, progress=False)
    rows_before = _rows(out)
    cfg["total_timesteps"] = 1024
    second = train_rllib.train(cfg, 3, out, resume=True, progress=False)
    return out, cfg, first, rows_before, second


def _rows(out):
    with (out / "progress.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_a_run_trains_checkpoints_and_resumes(run):
    out, _, first, rows_before, second = run
    assert first["trainer"] == "rllib" and first["seed"] == 3 and first["timesteps"] >= 512
    assert len(rows_before) == 2  # 2 iterations of 4 vehicles x 64 steps
    rows = _rows(out)
    # Resuming continued the step and iteration counts and kept the rows before it.
    assert rows[:2] == rows_before and len(rows) == 4
    assert [int(r["time/iterations"]) for r in rows] == [1, 2, 3, 4]
    steps = [int(r["time/total_timesteps"]) for r in rows]
    assert steps == sorted(steps) and steps[-1] == second["timesteps"] >= 1024
    for key in ("train/value_loss", "train/policy_gradient_loss", "train/entropy", "time/time_elapsed"):
        assert all(math.isfinite(float(r[key])) for r in rows), key
    # The logged return is in the environment's units, not the scaled one RLlib learns from.
    assert any(r["rollout/ep_rew_mean"] for r in rows)
    assert json.loads((out / "checkpoint" / train_rllib.PROGRESS).read_text())["timesteps"] == second["timesteps"]
    assert second["wall_time_s"] > first["wall_time_s"] and len(second["env_runner_nodes"]) == 1
    # SB3's log_std_init was applied: the entropy of 5 Gaussians of log-std -1 is 5 x 0.419.
    assert float(rows_before[0]["train/entropy"]) == pytest.approx(
        5 * (0.5 * math.log(2 * math.pi * math.e) - 1.0), abs=0.1
    )


def test_a_checkpoint_given_by_a_relative_path_loads(run, monkeypatch):
    # Ray reads a path as a URI, and a relative one has no scheme ("URI has empty scheme"):
    # flapmav evaluate --policy training/policies/trainers failed so.
    out, *_ = run
    monkeypatch.chdir(out.parent)
    obs, _ = FlapMavVectorEnv("Hover", 2).reset(seed=[5, 6])
    relative = rllib.RLlibPolicy(Path(out.name) / "checkpoint").predict(obs)[0]
    np.testing.assert_array_equal(relative, rllib.RLlibPolicy(out / "checkpoint").predict(obs)[0])


def test_the_policy_acts_as_rllib_would_and_is_scored_like_an_sb3_one(run):
    out, cfg, *_ = run
    policy = rllib.RLlibPolicy(out / "checkpoint")
    algo = rllib.build_algorithm(cfg, 3)
    algo.restore_from_path(str(out / "checkpoint"))
    try:
        obs, _ = FlapMavVectorEnv("Hover", 3).reset(seed=[5, 6, 7])
        # The filter's frozen statistics are the runner's own ...
        state = algo.env_runner.get_state(components="env_to_module_connector")["env_to_module_connector"]
        from ray.rllib.utils.filter import RunningStat

        stats = RunningStat.from_state(state["MeanStdFilter"][None]["running_stats"][0])
        np.testing.assert_array_equal(policy.filter["mean"], stats.mean)
        # ... and the actions are the trained module's means on the filtered observations.
        import torch

        out_ = algo.get_module().forward_inference({"obs": torch.from_numpy(policy.normalize(obs))})
        mean = out_["action_dist_inputs"].numpy()[:, :5]
        np.testing.assert_allclose(policy.predict(obs)[0], np.clip(mean, -1, 1), rtol=1e-6, atol=1e-7)
    finally:
        algo.stop()
    agent = learned_agent(out)
    assert agent.name == "PPO-MIM w2 (Hover, RLlib)" and agent.training_seed == 3
    row = score(agent, "Hover", [1000, 1001])
    assert row["agent"] == agent.name and all(math.isfinite(row[k]) for k in ("energy_J", "rms_error_m", "max_error_m"))


def test_bad_settings_are_named(local_ray, tmp_path, capsys):
    cfg = train_rllib.load_config(CONFIG, SMALL)
    with pytest.raises(ValueError, match="num_envs = 4 must be a multiple of num_env_runners = 3"):
        rllib.algorithm_config(cfg, 0, num_env_runners=3)
    cfg["ppo"]["target_kl"] = 0.01
    with pytest.raises(ValueError, match=r"\[ppo\] target_kl: not mapped"):
        rllib.algorithm_config(cfg, 0)
    with pytest.raises(SystemExit):
        train_rllib.main(["--config", str(CONFIG), "--out", str(tmp_path), "--env-runners", "-1"])
    assert "--env-runners = -1 must be >= 0" in capsys.readouterr().err
