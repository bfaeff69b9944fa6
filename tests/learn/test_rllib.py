"""flapmav_env.learn.rllib: RLlib's progress rows, its checkpoint swapped in whole, and short
runs with evaluations against MIM, stopping at MIM's level or at the wall-time limit,
and resuming with the curve up to the checkpoint.

These need the ``scale`` extra (Ray RLlib) and ``train``; `make test` installs both, and
they are skipped without Ray. Ray runs locally in this process (no env runners)."""

import csv
import json
import math

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")

from flapmav_env.learn import evaluation  # noqa: E402
from flapmav_env.learn.config import train_config  # noqa: E402
from flapmav_env.learn.rllib import (  # noqa: E402
    CHECKPOINT,
    COLUMNS,
    PROGRESS,
    latest_checkpoint,
    progress_row,
    save,
    train,
    unsmoothed,
)

# 4 vehicles x 64 steps: 256 steps an iteration.
SMALL = ["num_envs=4", "ppo.n_steps=64", "ppo.batch_size=128", "ppo.n_epochs=1", "checkpoint_every=256"]


def config(tmp_path, steps, extra=()):
    path = tmp_path / "c.toml"
    path.write_text('env_id = "FlapMAV-Hover-v4"\n[env]\nduration_s = 1.0\n')
    return train_config(path, [f"total_timesteps={steps}", *SMALL, "eval.seeds=[7]", *extra])


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _curve(out):
    with (out / "evaluations.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_a_progress_row_has_sb3s_names_and_blanks_where_rllib_has_no_value():
    result = {
        "training_iteration": 3,
        "time_total_s": 1.5,
        "env_runners": {"num_env_steps_sampled_lifetime": 768.0, "episode_return_mean": -2.0},
        "learners": {"default_policy": {"vf_loss": float("nan"), "entropy": 4.2}},
    }
    row = progress_row(result)
    assert list(row) == list(COLUMNS)
    assert row["time/total_timesteps"] == "768" and row["time/iterations"] == "3"
    assert row["train/entropy"] == "4.2" and row["train/value_loss"] == "" and row["train/loss"] == ""
    # Without scaled rewards RLlib's own return is the environment's.
    assert row["rollout/ep_rew_mean"] == row["rollout/ep_rew_scaled_mean"] == "-2.0"


def test_each_iterations_time_is_read_back_from_rllibs_moving_average():
    times, ema, read = [2.0, 0.5, 0.7, 0.6], math.nan, []
    for t in times:
        new = t if math.isnan(ema) else 0.99 * ema + 0.01 * t  # RLlib's EmaStats.push
        read.append(unsmoothed(ema, new))
        ema = new
    assert read == pytest.approx(times, rel=1e-9)


class FakeAlgo:
    """Writes a folder as ``save_to_path`` does, or fails halfway."""

    def __init__(self, fail=False):
        self.fail = fail

    def save_to_path(self, path):
        from pathlib import Path

        Path(path).mkdir()
        (Path(path) / "state").write_text("x")
        if self.fail:
            raise OSError("disk full")


def test_a_checkpoint_replaces_the_previous_one_only_once_complete(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    save(FakeAlgo(), tmp_path, 256, 1.5)
    path, so_far = latest_checkpoint(tmp_path)
    assert path == tmp_path / CHECKPOINT and so_far == {"timesteps": 256, "wall_time_s": 1.5}
    with pytest.raises(OSError, match="disk full"):
        save(FakeAlgo(fail=True), tmp_path, 512, 3.0)
    assert latest_checkpoint(tmp_path)[1]["timesteps"] == 256  # the half-written one is not read
    # Killed between the swap's two renames: the previous one is read from checkpoint.old.
    (tmp_path / CHECKPOINT).rename(tmp_path / f"{CHECKPOINT}.old")
    assert latest_checkpoint(tmp_path)[0] == tmp_path / f"{CHECKPOINT}.old"
    (tmp_path / f"{CHECKPOINT}.old" / PROGRESS).write_text('{"timesteps": ')
    with pytest.raises(ValueError, match=f"{PROGRESS}: not a checkpoint's progress record"):
        latest_checkpoint(tmp_path)


def test_a_run_evaluates_stops_at_mims_level_and_resumes_with_its_curve(local_ray, tmp_path, monkeypatch):
    calls = []

    def reached_at_the_second(row, level):
        calls.append(row["rms_error_m"])
        return len(calls) >= 2

    monkeypatch.setattr(evaluation, "reaches", reached_at_the_second)
    out = tmp_path / "run"
    cfg = config(tmp_path, 4096, ["eval.every_steps=256", "eval.stop_at_mim=true"])
    meta = train(cfg, 3, out, progress=False)
    # Evaluated after the first and second iterations, and stopped at the second.
    assert len(calls) == 2 and meta["timesteps"] == 512
    assert meta["trainer"] == "rllib" and meta["algo"] == "rllib-ppo" and meta["seed"] == 3
    assert 0 < meta["env_s"] < meta["learn_s"] <= meta["process_s"] and 0 < meta["eval_s"] < meta["learn_s"]
    ttm = meta["time_to_mim"]
    assert ttm["reached"] and ttm["steps"] == 512 and 0 < ttm["wall_s"] <= meta["process_s"]
    assert ttm["task"] == "Hover" and ttm["seeds"] == [7] and math.isfinite(ttm["mim_rms_error_m"])
    assert json.loads((out / "train_meta.json").read_text())["time_to_mim"] == ttm
    curve = _curve(out)
    assert list(curve[0]) == list(evaluation.CURVE_COLUMNS)
    assert [int(r["steps"]) for r in curve] == [256, 512] and [r["reached"] for r in curve] == ["False", "True"]
    assert all(math.isfinite(float(r["rms_error_m"])) for r in curve)
    # The policy evaluated last is the checkpoint the run ends with.
    assert json.loads((out / CHECKPOINT / PROGRESS).read_text())["timesteps"] == 512

    # Resumed without stopping at MIM: the curve is kept up to the checkpoint and goes on.
    cfg["eval"]["stop_at_mim"] = False
    cfg["total_timesteps"] = 768
    meta = train(cfg, 3, out, resume=True, progress=False)
    assert meta["timesteps"] == 768 and meta["time_to_mim"]["steps"] == 512
    assert [int(r["steps"]) for r in _curve(out)] == [256, 512, 768]
    with (out / "progress.csv").open() as fh:
        assert [int(r["time/iterations"]) for r in csv.DictReader(fh)] == [1, 2, 3]


def test_a_wall_time_limit_stops_and_saves(local_ray, tmp_path):
    # The process started over a second ago: the first iteration ends past the limit.
    out = tmp_path / "run"
    meta = train(config(tmp_path, 10_000_000, ["max_wall_s=1", "checkpoint_every=100000"]), 0, out, progress=False)
    assert meta["timesteps"] == 256 and "time_to_mim" not in meta and meta["eval_s"] == 0.0
    assert json.loads((out / CHECKPOINT / PROGRESS).read_text())["timesteps"] == 256


def test_a_config_for_another_learner_is_refused(tmp_path):
    cfg = config(tmp_path, 256, ['algo="sac"'])
    with pytest.raises(ValueError, match="algo = 'sac': RLlib trains PPO"):
        train(cfg, 0, tmp_path / "run", progress=False)
