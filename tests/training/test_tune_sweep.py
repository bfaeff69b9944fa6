"""training/tune_sweep.py: sweep files, and a local Tune sweep killed (SIGKILL) and resumed
without rerunning its finished trial. (The sweep on a cluster, with the combined table:
tests/training/test_cluster.py.)"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))

import tune_sweep  # noqa: E402

from tests.training.small import sweep_file  # noqa: E402


def test_the_study_file_is_the_published_study():
    sweep = tune_sweep.load_sweep(ROOT / "training" / "sweeps" / "study.toml")
    assert {g.trainer for g in sweep.groups} == {"sb3"} and sweep.seeds == (0, 1, 2, 3, 4)
    assert [g.name for g in sweep.groups] == ["mim_w0.5", "mim_w2", "mim_w8", "mim_w32", "scfm_w2"]
    assert sweep.groups[1].config == "generalist.toml" and sweep.groups[4].config == "generalist_scfm.toml"
    # The overrides the published runs were trained with (training/policies/study/study.json),
    # then one environment thread each.
    published = json.loads((ROOT / "training" / "policies" / "study" / "study.json").read_text())["groups"]
    assert {g.name: list(g.overrides) for g in sweep.groups} == {n: [*g["overrides"], "env.threads=1"] for n, g in published.items()}


@pytest.mark.parametrize(
    "text, message",
    [
        ('trainer = "ppo"\n[[group]]\nconfig = "hover.toml"', "trainer = 'ppo' is not one of sb3, rllib"),
        ('seeds = [-1]\n[[group]]\nconfig = "hover.toml"', r"seeds = \[-1\] must be whole numbers >= 0"),
        ('[[group]]\nconfig = "nope.toml"', "group 1: config = 'nope.toml' is not a file"),
        ('env_runners = 2\n[[group]]\nconfig = "hover.toml"', "env_runners = 2 is RLlib's"),
        ('[[group]]\nconfig = "hover.toml"\ntrainer = "rllib"\nenv_runners = -1', "group 1: env_runners = -1 must be a whole number >= 0"),
        ('[[group]]\nname = "same"\nconfig = "hover.toml"\ngrid = { "env.w_energy" = [1.0, 2.0] }', "repeat"),
        ('[[group]]\nconfig = "hover.toml"\ngrid = { "ppo.n_steps" = ["x"] }', ""),
        ("seeds = [0]", "no \\[\\[group\\]\\]"),
        ('trainers = "sb3"', "unknown key\\(s\\) trainers"),
    ],
)
def test_bad_sweep_files_are_named(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    if message:
        with pytest.raises(ValueError, match=message):
            tune_sweep.load_sweep(path)
    else:  # a value the config takes as it is (TOML): the run would say what is wrong
        assert tune_sweep.load_sweep(path).groups[0].overrides == ('ppo.n_steps="x"',)


def test_grid_points_become_named_groups(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('trainer = "rllib"\nenv_runners = 1\noverrides = ["num_envs=4"]\n[[group]]\nconfig = "hover.toml"\n'
                    'grid = { "env.w_energy" = [0.5, 2.0], "env.actuation" = ["impedance", "scfm"] }\n')
    sweep = tune_sweep.load_sweep(path)
    assert all(g.trainer == "rllib" and g.env_runners == 1 for g in sweep.groups)
    assert [g.name for g in sweep.groups] == [
        "hover_w_energy0.5_actuationimpedance", "hover_w_energy0.5_actuationscfm", "hover_w_energy2_actuationimpedance", "hover_w_energy2_actuationscfm",
    ]
    assert sweep.groups[1].overrides == ("env.w_energy=0.5", 'env.actuation="scfm"', "num_envs=4")


SWEEP = sweep_file("hover_{total_timesteps}", "total_timesteps = [512, 12288]")

def _results(storage, trial):
    path = storage / "two" / trial / "result.json"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_a_killed_sweep_resumes_without_rerunning_finished_trials(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    (tmp_path / "two.toml").write_text(SWEEP)
    storage, out = tmp_path / "tune", tmp_path / "pol"
    cmd = [sys.executable, str(ROOT / "training" / "tune_sweep.py"), str(tmp_path / "two.toml"), "--out", str(out),
           "--storage", str(storage), "--no-evaluate", "--max-concurrent", "1", "--quiet"]
    log = (tmp_path / "first.log").open("w")
    first = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.time() + 240
        # Interrupt once the short trial has finished and the long one has checkpointed.
        while time.time() < deadline and not (
            any(r.get("done") for r in _results(storage, "hover_512_seed0")) and len(_results(storage, "hover_12288_seed0")) >= 2
        ):
            assert first.poll() is None, (tmp_path / "first.log").read_text()[-3000:]
            time.sleep(0.2)
        # SIGKILL, to the whole process group: the driver and Ray's processes die at once,
        # with no chance to save anything.
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=120)
        for _ in range(200):
            try:
                os.killpg(first.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            raise AssertionError("processes of the killed sweep outlived it")
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait()
    finished = (storage / "two" / "hover_512_seed0" / "result.json").read_text()
    interrupted = _results(storage, "hover_12288_seed0")
    assert interrupted and not interrupted[-1]["done"], "the long trial was cut short"
    again = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    # The finished trial was not run again; the other continued from its checkpoint.
    assert (storage / "two" / "hover_512_seed0" / "result.json").read_text() == finished
    # (It may repeat the steps after its last persisted checkpoint, never go back to the start.)
    steps = [r["timesteps"] for r in _results(storage, "hover_12288_seed0")]
    assert steps == sorted(steps) and steps.count(256) == 1 and steps[-1] == 12288, steps
    assert len(steps) > len(interrupted)
    for group, total in (("hover_512", 512), ("hover_12288", 12288)):
        meta = json.loads((out / group / "seed0" / "train_meta.json").read_text())
        assert meta["timesteps"] == total and (out / group / "seed0" / "model.zip").exists()
    study = json.loads((out / "study.json").read_text())
    assert list(study["groups"]) == ["hover_512", "hover_12288"] and study["groups"]["hover_512"]["trainer"] == "sb3"


def test_a_sweep_trains_with_rllib_too(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    text = sweep_file("hover_rllib", '"env.w_energy" = [2.0]').replace('trainer = "sb3"', 'trainer = "rllib"\nenv_runners = 1')
    (tmp_path / "r.toml").write_text(text)
    r = subprocess.run([sys.executable, str(ROOT / "training" / "tune_sweep.py"), str(tmp_path / "r.toml"), "--out", str(tmp_path / "pol"),
                        "--storage", str(tmp_path / "tune"), "--timesteps", "512", "--tasks", "Hover", "--eval-seeds", "1000", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    policy = tmp_path / "pol" / "hover_rllib" / "seed0"
    meta = json.loads((policy / "train_meta.json").read_text())
    assert meta["trainer"] == "rllib" and meta["env_runners"] == 1 and len(meta["env_runner_nodes"]) == 2
    assert (policy / "checkpoint" / "learner_group").is_dir()
    assert "| Hover | PPO-MIM w2 (Hover, RLlib) | 1 × 1 |" in (tmp_path / "pol" / "evaluation" / "evaluation.md").read_text()


def test_groups_may_have_trainers_of_their_own(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[[group]]\nname = "a"\nconfig = "hover.toml"\n[[group]]\nname = "b"\nconfig = "hover.toml"\ntrainer = "rllib"\nenv_runners = 2\n')
    a, b = tune_sweep.load_sweep(path).groups
    assert (a.trainer, a.env_runners, b.trainer, b.env_runners) == ("sb3", 0, "rllib", 2)


def test_a_grid_may_sweep_the_vehicle(tmp_path):
    # Vehicle parameters are config keys too ([env.params]): each run flies its own vehicle.
    from flapmav_env import FlapMavVectorEnv
    from flapmav_env.config import ppo_config

    path = tmp_path / "s.toml"
    path.write_text('[[group]]\nname = "rho{env.params.rho}"\nconfig = "hover.toml"\ngrid = { "env.params.rho" = [1.0, 1.2] }\n')
    groups = tune_sweep.load_sweep(path).groups
    assert [g.name for g in groups] == ["rho1", "rho1.2"]
    cfg = ppo_config(ROOT / "training" / "configs" / "hover.toml", groups[1].overrides)
    assert cfg["env"]["params"] == {"rho": 1.2}
    assert FlapMavVectorEnv("Hover", 1, **cfg["env"]).reset(seed=0)[0].shape == (1, 35)
