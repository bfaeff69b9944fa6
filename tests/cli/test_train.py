"""``flapmav train``: trains, checkpoints, resumes and evaluates on a short budget, as a
user runs it; bad input is one line naming the setting."""

import json

import pytest

pytest.importorskip("stable_baselines3")

SHORT = [
    "--num-envs", "4", "--set", "ppo.n_steps=32", "--set", "ppo.batch_size=64", "--set", "ppo.n_epochs=1",
    "--set", "checkpoint_every=128", "--set", "env.duration_s=1.0", "--set", "eval.seeds=[7]",
]  # fmt: skip


@pytest.fixture
def hover(tmp_path):
    path = tmp_path / "hover.toml"
    path.write_text('env_id = "FlapMAV-Hover-v4"\n')
    return path


def test_train_checkpoints_evaluates_and_resumes(cli, hover, tmp_path):
    out = tmp_path / "run"
    r = cli(
        "train",
        "--config",
        str(hover),
        "--out",
        str(out),
        "--timesteps",
        "256",
        "--eval-every",
        "128",
        "--seed",
        "2",
        *SHORT,
    )
    assert "trained ppo for 256 steps" in r.stdout and "did not reach MIM's level on Hover" in r.stdout
    assert "evaluations.csv" in r.stdout
    meta = json.loads((out / "train_meta.json").read_text())
    assert meta["seed"] == 2 and meta["timesteps"] == 256 and meta["time_to_mim"]["reached"] is False
    assert sorted(p.name for p in (out / "checkpoints").glob("model_*_steps.zip")) == [
        "model_128_steps.zip",
        "model_256_steps.zip",
    ]
    r = cli(
        "train",
        "--config",
        str(hover),
        "--out",
        str(out),
        "--timesteps",
        "384",
        "--eval-every",
        "128",
        "--seed",
        "2",
        "--resume",
        *SHORT,
    )
    assert "resuming from" in r.stdout and "model_256_steps.zip at 256 steps" in r.stdout
    assert json.loads((out / "train_meta.json").read_text())["timesteps"] == 384
    assert len((out / "evaluations.csv").read_text().splitlines()) == 1 + 3


def test_train_shows_its_progress(cli, hover, tmp_path):
    args = ["train", "--config", str(hover), "--out", str(tmp_path / "run"), "--timesteps", "128", "--eval-every", "64"]
    r = cli(*args, *SHORT)
    assert "FlapMAV-Hover-v4" in r.stderr and "step/s" in r.stderr and "eval " in r.stderr and "(MIM " in r.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "a2c"], "argument --algo: invalid choice: 'a2c'"),
        (["--set", 'algo="a2c"'], "algo = 'a2c' is not one of ppo, sac, td3, sbx-ppo, sbx-sac, sbx-td3, rllib-ppo"),
        (["--env-runners", "2"], "--env-runners = 2: only for --algo rllib-ppo"),
        (["--eval-every", "-3"], "eval.every_steps = -3 is outside the allowed range: whole numbers >= 0"),
        (["--max-wall-s", "-1"], "max_wall_s = -1 is outside the allowed range: whole numbers >= 0"),
        (["--set", "ppo.n_stepz=3"], r"\[ppo\]: .*n_stepz"),
    ],
)
def test_bad_input_is_one_line_naming_the_setting(cli, hover, tmp_path, args, message):
    import re

    r = cli("train", "--config", str(hover), "--out", str(tmp_path / "run"), "--timesteps", "64", *args, check=False)
    assert r.returncode == 2 and re.search(message, r.stderr), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_resuming_a_damaged_checkpoint_names_the_file(cli, hover, tmp_path):
    out = tmp_path / "run"
    cli("train", "--config", str(hover), "--out", str(out), "--timesteps", "128", *SHORT)
    ckpt = out / "checkpoints" / "model_128_steps.zip"
    ckpt.write_bytes(ckpt.read_bytes()[:200])
    r = cli("train", "--config", str(hover), "--out", str(out), "--timesteps", "256", "--resume", *SHORT, check=False)
    assert r.returncode == 2 and f"cannot resume: {ckpt}: not a readable SB3 model zip" in r.stderr


def test_train_runs_rllibs_ppo_with_evaluations(cli, hover, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "run"
    args = ["train", "--config", str(hover), "--out", str(out), "--algo", "rllib-ppo", "--timesteps", "256"]
    r = cli(*args, "--eval-every", "128", "--seed", "4", "--env-runners", "0", *SHORT)
    assert "trained rllib-ppo for 256 steps" in r.stdout and "did not reach MIM's level on Hover" in r.stdout
    assert f"wrote {out}/checkpoint/, train_meta.json, evaluations.csv" in r.stdout
    assert "FlapMAV-Hover-v4 (RLlib)" in r.stderr and "eval " in r.stderr and "(MIM " in r.stderr
    meta = json.loads((out / "train_meta.json").read_text())
    assert meta["trainer"] == "rllib" and meta["algo"] == "rllib-ppo" and meta["seed"] == 4
    assert meta["env_runners"] == 0 and meta["time_to_mim"]["reached"] is False
    # Two iterations of 4 vehicles x 32 steps, each evaluated.
    assert [line.split(",")[0] for line in (out / "evaluations.csv").read_text().splitlines()[1:]] == ["128", "256"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--env-runners", "-1"], r"--env-runners = -1 is outside the allowed range \[0, \d+\]"),
        (["--env-runners", "999"], r"--env-runners = 999 is outside the allowed range \[0, \d+\]"),
    ],
)
def test_bad_env_runners_are_one_line_naming_the_flag(cli, hover, tmp_path, args, message):
    import re

    pytest.importorskip("ray")
    base = ["train", "--config", str(hover), "--out", str(tmp_path / "run"), "--algo", "rllib-ppo"]
    r = cli(*base, "--timesteps", "64", *args, check=False)
    assert r.returncode == 2 and re.search(message, r.stderr), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
