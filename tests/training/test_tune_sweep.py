"""training/tune_sweep.py: sweep files, and a local Tune sweep killed (SIGKILL, by its test
seam, at the instant Tune registers a checkpoint) and resumed without rerunning its
finished trial. (The sweep on a cluster, with the combined table:
tests/training/test_cluster.py; kills at every stage of a checkpoint's writing:
training/tune_kill_points.py.)"""

import json
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))

import tune_sweep  # noqa: E402

from tests.training.small import sweep_file  # noqa: E402

MANEUVERS = ("hover", "square", "line", "circle", "takeoff_descent", "forward")


def test_the_study_file_is_the_published_study():
    sweep = tune_sweep.load_sweep(ROOT / "training" / "sweeps" / "study.toml")
    assert {g.trainer for g in sweep.groups} == {"sb3"} and sweep.seeds == (0, 1, 2, 3, 4)
    assert [g.name for g in sweep.groups] == [
        *("mim_w0.5", "mim_w2", "mim_w8", "mim_w32", "scfm_w2"),
        *("regimes_mim_w8", "residual_mim_roll_w8", "residual_mim_roll_w2_f0.1"),
        *("regimes_mim_w8_randomized", "residual_mim_roll_w2_f0.1_randomized", "residual_scfm_w8"),
        *(f"specialist_{a}_{m}" for a in ("mim", "scfm") for m in MANEUVERS),
        *("specialist_mim_hover_2m", "specialist_mim_circle_2m"),
    ]
    assert sweep.groups[1].config == "generalist.toml" and sweep.groups[4].config == "generalist_scfm.toml"
    assert {g.config for g in sweep.groups[5:11]} == {"regimes.toml"}
    assert {g.config for g in sweep.groups[11:]} == {"specialist.toml"}
    # The randomised twins differ from their nominal groups by the randomisation alone.
    named = {g.name: list(g.overrides) for g in sweep.groups}
    for twin in ("regimes_mim_w8", "residual_mim_roll_w2_f0.1"):
        extra = [o for o in named[f"{twin}_randomized"] if o not in named[twin]]
        assert extra and all(o.split("=")[0].split(".")[1].startswith(("randomize", "noise_")) for o in extra), extra
        assert all(o in named[f"{twin}_randomized"] for o in named[twin])
    # The sweep is what study.json records, and every published run was trained with its
    # group's overrides (the environment's thread count aside: it changes no number).
    published = json.loads((ROOT / "training" / "policies" / "study" / "study.json").read_text())["groups"]
    assert {g.name: list(g.overrides) for g in sweep.groups} == {n: g["overrides"] for n, g in published.items()}
    for g in sweep.groups:
        for seed in sweep.seeds:
            meta = json.loads(
                (ROOT / "training" / "policies" / "study" / g.name / f"seed{seed}" / "train_meta.json").read_text()
            )
            for item in g.overrides:
                key, value = item.split("=", 1)
                if key == "env.threads":
                    continue
                node = meta["config"]
                for part in key.split("."):
                    node = node[part]
                assert node == tomllib.loads(f"v = {value}")["v"], (g.name, seed, item)


def test_the_residual_over_mim_roll_flies_mim_rolls_gains():
    from flapmav_env.learn.config import train_config
    from flapmav_env.study.flight import ROLL_LOOP

    group = next(
        g for g in tune_sweep.load_sweep(ROOT / "training" / "sweeps" / "study.toml").groups if "roll" in g.name
    )
    cfg = train_config(ROOT / "training" / "configs" / group.config, group.overrides)
    assert cfg["env"]["residual"] == "mim" and cfg["env"]["gains"] == {"steer": ROLL_LOOP}
    assert cfg["critic_warmup_steps"] > 0


def test_groups_that_are_not_the_sweeps_are_refused_by_name(tmp_path, capsys):
    with pytest.raises(SystemExit):
        tune_sweep.main(
            [str(ROOT / "training" / "sweeps" / "study.toml"), "--out", str(tmp_path), "--groups", "mim_w3"]
        )
    assert "--groups mim_w3: not groups of" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, message",
    [
        ('trainer = "ppo"\n[[group]]\nconfig = "hover.toml"', "trainer = 'ppo' is not one of sb3, rllib"),
        ('seeds = [-1]\n[[group]]\nconfig = "hover.toml"', r"seeds = \[-1\] must be whole numbers >= 0"),
        ('[[group]]\nconfig = "nope.toml"', "group 1: config = 'nope.toml' is not a file"),
        ('env_runners = 2\n[[group]]\nconfig = "hover.toml"', "env_runners = 2 is RLlib's"),
        (
            '[[group]]\nconfig = "hover.toml"\ntrainer = "rllib"\nenv_runners = -1',
            "group 1: env_runners = -1 must be a whole number >= 0",
        ),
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
    path.write_text(
        'trainer = "rllib"\nenv_runners = 1\noverrides = ["num_envs=4"]\n[[group]]\nconfig = "hover.toml"\n'
        'grid = { "env.w_energy" = [0.5, 2.0], "env.actuation" = ["impedance", "scfm"] }\n'
    )
    sweep = tune_sweep.load_sweep(path)
    assert all(g.trainer == "rllib" and g.env_runners == 1 for g in sweep.groups)
    assert [g.name for g in sweep.groups] == [
        "hover_w_energy0.5_actuationimpedance",
        "hover_w_energy0.5_actuationscfm",
        "hover_w_energy2_actuationimpedance",
        "hover_w_energy2_actuationscfm",
    ]
    assert sweep.groups[1].overrides == ("env.w_energy=0.5", 'env.actuation="scfm"', "num_envs=4")


SWEEP = sweep_file("hover_{total_timesteps}", "total_timesteps = [512, 4096]")
LONG = "hover_4096_seed0"
#: The long trial's 12th checkpoint (of 16), the instant Tune has registered it: where
#: Tune's num_to_keep=1 deleted the 11th, which the experiment state on storage still named
#: until the driver's next save (the bug: the resume then found the checkpoint gone).
KILL = tune_sweep.KillPoint("registered", LONG, 12)


def _results(storage, trial):
    path = storage / "two" / trial / "result.json"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_a_sweep_killed_as_tune_registers_a_checkpoint_resumes_without_rerunning_finished_trials(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    import tune_kill_points

    (tmp_path / "two.toml").write_text(SWEEP)
    storage, out = tmp_path / "tune", tmp_path / "pol"
    cmd = [
        sys.executable,
        str(ROOT / "training" / "tune_sweep.py"),
        str(tmp_path / "two.toml"),
        "--out",
        str(out),
        "--storage",
        str(storage),
        "--no-evaluate",
        "--max-concurrent",
        "1",
        "--quiet",
    ]
    # The sweep SIGKILLs its own process group at the kill point (the seam); this waits for
    # it and for every process of its session (Ray's workers too) to be gone.
    first = tune_kill_points.run_once(cmd, tmp_path / "first.log", KILL, timeout_s=300)
    assert first.returncode == -signal.SIGKILL, first.log[-3000:]
    killed = tune_kill_points.snapshot(storage / "two")
    # What --resume reads: the short trial finished, the long one at a checkpoint that exists.
    assert killed.trials is not None and killed.finished() == ["hover_512_seed0"], killed.trials
    assert not killed.missing, f"the experiment state names checkpoints that are gone: {killed.missing}"
    restart = killed.named_steps.get(LONG, 0)
    assert restart < killed.newest_steps[LONG] == 12 * 256
    again = tune_kill_points.run_once([*cmd, "--resume"], tmp_path / "again.log", None, timeout_s=300)
    assert again.returncode == 0, again.log[-3000:]
    # The finished trial was not run again; the other continued from the checkpoint the
    # state named (it repeats the steps after it, never goes back before it) to its total.
    assert (storage / "two" / "hover_512_seed0" / "result.json").read_text() == killed.results["hover_512_seed0"]
    rows = _results(storage, LONG)
    starts = [r["timesteps"] for r in rows if r["iterations_since_restore"] == 1]  # each run's first checkpoint
    assert starts[0] == 256 and starts[-1] == restart + 256 and rows[-1]["timesteps"] == 4096, (starts, restart)
    # One checkpoint a trial is left, the last; the policies and the record are whole.
    for trial in ("hover_512_seed0", LONG):
        assert [d.name for d in (storage / "two" / trial).glob("checkpoint_*")] == [
            _results(storage, trial)[-1]["checkpoint_dir_name"]
        ]
    for group, total in (("hover_512", 512), ("hover_4096", 4096)):
        meta = json.loads((out / group / "seed0" / "train_meta.json").read_text())
        assert meta["timesteps"] == total and (out / group / "seed0" / "model.zip").exists()
    assert not list(out.glob("*/.seed*")), "a partial policy copy was left"
    study = json.loads((out / "study.json").read_text())
    assert list(study["groups"]) == ["hover_512", "hover_4096"] and study["groups"]["hover_512"]["trainer"] == "sb3"


@pytest.mark.parametrize(
    "text, parsed",
    [
        ("registered:hover_512_seed0:3", tune_sweep.KillPoint("registered", "hover_512_seed0", 3)),
        ("complete:a", tune_sweep.KillPoint("complete", "a", 1)),
        ("persisted:a:last+0.5", tune_sweep.KillPoint("persisted", "a", 0, 0.5)),
        ("nope:a", "not STAGE:TRIAL"),
        ("registered:a:0", "N = 0 must be"),
        ("registered:a:x", "N must be a whole number"),
        ("reported:a:2+-1", "SECONDS = -1 must be"),
        ("reported:a:2+90", "SECONDS = 90 must be in"),
    ],
)
def test_the_kill_seam_says_where_it_kills(text, parsed):
    if isinstance(parsed, str):
        with pytest.raises(ValueError, match=parsed):
            tune_sweep.KillPoint.parse(text)
    else:
        assert tune_sweep.KillPoint.parse(text) == parsed and tune_sweep.KillPoint.parse(str(parsed)) == parsed


def test_the_kill_seam_is_refused_where_its_kill_would_reach_other_processes(tmp_path, monkeypatch, capsys):
    (tmp_path / "s.toml").write_text(sweep_file("a", '"env.w_energy" = [2.0]'))
    monkeypatch.setenv(tune_sweep.KILL_AT, "registered:a_seed0:2")
    with pytest.raises(SystemExit):
        tune_sweep.main([str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--address", "auto"])
    assert "only for a local sweep" in capsys.readouterr().err
    monkeypatch.setenv(tune_sweep.KILL_AT, "registered")
    with pytest.raises(SystemExit):
        tune_sweep.main([str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")])
    assert "not STAGE:TRIAL" in capsys.readouterr().err


def test_checkpoints_are_pruned_only_below_the_one_the_state_names(tmp_path):
    fs = pytest.importorskip("pyarrow.fs").LocalFileSystem()
    for trial, n in (("a", 5), ("b", 3), ("c", 2)):
        for i in range(n):
            (tmp_path / trial / f"checkpoint_{i:06d}").mkdir(parents=True)
        (tmp_path / trial / "result.json").write_text("")

    def left():
        return {t: sorted(d.name[-1] for d in (tmp_path / t).glob("checkpoint_*")) for t in "abc"}

    P = tune_sweep.Persisted
    named = {"a": P("checkpoint_000002", "RUNNING"), "b": P("checkpoint_000002", "TERMINATED"), "c": P(None, "PENDING")}
    tune_sweep.prune_checkpoints(fs, str(tmp_path), named)  # while running: newer ones may be named next
    assert left() == {"a": ["2", "3", "4"], "b": ["2"], "c": ["0", "1"]}
    tune_sweep.prune_checkpoints(fs, str(tmp_path), named, orphans=True)  # before a resume: a killed run's go
    assert left() == {"a": ["2"], "b": ["2"], "c": []} and (tmp_path / "a" / "result.json").exists()


def test_a_sweep_trains_with_rllib_too(tmp_path):
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    text = sweep_file("hover_rllib", '"env.w_energy" = [2.0]').replace(
        'trainer = "sb3"', 'trainer = "rllib"\nenv_runners = 1'
    )
    (tmp_path / "r.toml").write_text(text)
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "tune_sweep.py"),
            str(tmp_path / "r.toml"),
            "--out",
            str(tmp_path / "pol"),
            "--storage",
            str(tmp_path / "tune"),
            "--timesteps",
            "512",
            "--tasks",
            "Hover",
            "--eval-seeds",
            "1000",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    policy = tmp_path / "pol" / "hover_rllib" / "seed0"
    meta = json.loads((policy / "train_meta.json").read_text())
    assert meta["trainer"] == "rllib" and meta["env_runners"] == 1 and len(meta["env_runner_nodes"]) == 2
    assert (policy / "checkpoint" / "learner_group").is_dir()
    assert (
        "| Hover | PPO-MIM w2 (Hover, RLlib) | 1 × 1 |"
        in (tmp_path / "pol" / "evaluation" / "evaluation.md").read_text()
    )


def test_groups_may_have_trainers_of_their_own(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        '[[group]]\nname = "a"\nconfig = "hover.toml"\n[[group]]\nname = "b"\nconfig = "hover.toml"\ntrainer = "rllib"\nenv_runners = 2\n'
    )
    a, b = tune_sweep.load_sweep(path).groups
    assert (a.trainer, a.env_runners, b.trainer, b.env_runners) == ("sb3", 0, "rllib", 2)


def test_a_grid_may_sweep_the_vehicle(tmp_path):
    # Vehicle parameters are config keys too ([env.params]): each run flies its own vehicle.
    from flapmav_env import FlapMavVectorEnv
    from flapmav_env.learn.config import train_config

    path = tmp_path / "s.toml"
    path.write_text(
        '[[group]]\nname = "rho{env.params.rho}"\nconfig = "hover.toml"\ngrid = { "env.params.rho" = [1.0, 1.2] }\n'
    )
    groups = tune_sweep.load_sweep(path).groups
    assert [g.name for g in groups] == ["rho1", "rho1.2"]
    cfg = train_config(ROOT / "training" / "configs" / "hover.toml", groups[1].overrides)
    assert cfg["env"]["params"] == {"rho": 1.2}
    assert FlapMavVectorEnv("Hover", 1, **cfg["env"]).reset(seed=0)[0].shape == (1, 35)
