"""flapmav_env.learn.train: short runs of every learner of SB3's interface, checkpoints,
resuming (the replay buffer too), evaluations and stopping at MIM's level.

These need the ``train`` extra (and ``jax`` for SBX); `make test` installs both."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from flapmav_env.learn import evaluation  # noqa: E402
from flapmav_env.learn.config import train_config  # noqa: E402
from flapmav_env.learn.learners import LEARNERS  # noqa: E402
from flapmav_env.learn.train import latest_checkpoint, load_buffer, save_buffer, train  # noqa: E402

SMALL = {
    "ppo": ["ppo.n_steps=32", "ppo.batch_size=64", "ppo.n_epochs=1"],
    "sac": ["sac.learning_starts=64", "sac.batch_size=32"],
    "td3": ["td3.learning_starts=64", "td3.batch_size=32", "td3.action_noise=0.1"],
    "sbx-ppo": ["sbx-ppo.n_steps=32", "sbx-ppo.batch_size=64", "sbx-ppo.n_epochs=1"],
    "sbx-sac": ["sbx-sac.learning_starts=64", "sbx-sac.batch_size=32"],
    "sbx-td3": ["sbx-td3.learning_starts=64", "sbx-td3.batch_size=32"],
}


def config(tmp_path, algo, steps=256, extra=()):
    path = tmp_path / "c.toml"
    path.write_text('env_id = "FlapMAV-Hover-v4"\nnum_envs = 4\n[env]\nduration_s = 1.0\n')
    return train_config(
        path,
        [f'algo="{algo}"', f"total_timesteps={steps}", "checkpoint_every=128", *SMALL[algo], *extra],
    )


def test_the_table_and_the_small_configs_agree():
    assert set(SMALL) == {name for name in LEARNERS if name != "rllib-ppo"}


@pytest.mark.parametrize("algo", list(SMALL))
def test_every_learner_trains_checkpoints_evaluates_and_resumes(tmp_path, algo):
    if LEARNERS[algo].module == "sbx":
        pytest.importorskip("sbx")
    cfg = config(tmp_path, algo, extra=["eval.every_steps=128", "eval.seeds=[7]"])
    out = tmp_path / "run"
    meta = train(cfg, 1, out, progress=False)
    assert meta["timesteps"] == 256 and meta["algo"] == algo
    assert 0 < meta["env_s"] < meta["learn_s"] <= meta["process_s"] and meta["eval_s"] > 0
    ttm = meta["time_to_mim"]
    assert ttm["task"] == "Hover" and ttm["seeds"] == [7] and not ttm["reached"] and ttm["wall_s"] is None
    # Evaluated at the first step of a rollout once 128 steps are done (one step of the 4
    # vehicles in: a rollout is 32 steps on policy, 1 off policy), and at the end.
    first = "128" if LEARNERS[algo].off_policy else "132"
    lines = (out / "evaluations.csv").read_text().splitlines()
    assert lines[0].split(",") == list(evaluation.CURVE_COLUMNS)
    assert [r.split(",")[0] for r in lines[1:]] == [first, "256"]
    model, stats = latest_checkpoint(out)
    assert model.name == "model_256_steps.zip" and stats.exists()
    assert (out / "checkpoints" / "replay_256_steps.npz").exists() == LEARNERS[algo].off_policy
    # Resuming continues from the checkpoint's steps and keeps the curve up to it.
    cfg["total_timesteps"] = 384
    meta = train(cfg, 1, out, resume=True, progress=False)
    assert meta["timesteps"] == 384
    steps = [r.split(",")[0] for r in (out / "evaluations.csv").read_text().splitlines()[1:]]
    assert steps == [first, "256", "384"]


def test_a_replay_buffer_round_trips_and_a_damaged_one_is_named(tmp_path):
    from stable_baselines3 import SAC

    from flapmav_env.envs.sb3 import FlapMavVecEnv

    env = FlapMavVecEnv("FlapMAV-Hover-v4", 2)
    model = SAC("MlpPolicy", env, learning_starts=50, buffer_size=200, seed=0)
    model.learn(120)
    path = tmp_path / "replay.npz"
    save_buffer(model, path)
    other = SAC("MlpPolicy", env, buffer_size=200, seed=1)
    load_buffer(other, path)
    assert other.replay_buffer.pos == model.replay_buffer.pos
    assert np.array_equal(other.replay_buffer.observations, model.replay_buffer.observations)
    assert np.array_equal(other.replay_buffer.rewards, model.replay_buffer.rewards)
    small = SAC("MlpPolicy", env, buffer_size=100, seed=1)
    with pytest.raises(
        ValueError, match=r"replay.npz: its observations has shape \(100, 2, \d+\), the learner.s buffer \(50, 2, \d+\)"
    ):
        load_buffer(small, path)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="replay.npz: not a readable replay buffer"):
        load_buffer(other, path)


def test_training_stops_at_the_first_evaluation_that_reaches_mims_level(tmp_path, monkeypatch):
    calls = []

    def reached_at_the_second(row, level):
        calls.append(row["rms_error_m"])
        return len(calls) >= 2

    monkeypatch.setattr(evaluation, "reaches", reached_at_the_second)
    cfg = config(tmp_path, "ppo", steps=4096, extra=["eval.every_steps=128", "eval.seeds=[7]", "eval.stop_at_mim=true"])
    meta = train(cfg, 1, tmp_path / "run", progress=False)
    assert len(calls) == 2 and meta["timesteps"] == 260  # the first step of the third rollout
    assert meta["time_to_mim"]["reached"] and meta["time_to_mim"]["steps"] == 260
    assert 0 < meta["time_to_mim"]["wall_s"] <= meta["process_s"]
    saved = json.loads((tmp_path / "run" / "train_meta.json").read_text())
    assert saved["time_to_mim"] == meta["time_to_mim"]


def test_a_wall_time_limit_stops_and_saves(tmp_path):
    cfg = config(tmp_path, "ppo", steps=10_000_000, extra=["max_wall_s=1"])
    meta = train(cfg, 1, tmp_path / "run", progress=False)
    assert meta["timesteps"] < 10_000_000 and (tmp_path / "run" / "model.zip").exists()


@pytest.mark.parametrize("algo", list(SMALL))
def test_the_fast_recipe_holds_settings_every_learner_takes(tmp_path, algo):
    from pathlib import Path

    if LEARNERS[algo].module == "sbx":
        pytest.importorskip("sbx")
    root = Path(__file__).resolve().parents[2]
    cfg = train_config(root / "training" / "configs" / "fast_hover.toml", [f'algo="{algo}"', "total_timesteps=0"])
    meta = train(cfg, 0, tmp_path / "run", progress=False)
    assert meta["timesteps"] == 0 and meta["config"][LEARNERS[algo].section] == cfg[LEARNERS[algo].section]


def test_the_last_evaluation_is_what_flapmav_evaluate_scores_for_the_saved_policy(tmp_path):
    import csv

    from flapmav_env.study.evaluation import evaluate

    cfg = config(tmp_path, "ppo", extra=["eval.every_steps=128", "eval.seeds=[7, 8]"])
    train(cfg, 1, tmp_path / "run", progress=False)
    with (tmp_path / "run" / "evaluations.csv").open() as fh:
        last = list(csv.DictReader(fh))[-1]
    rows = evaluate([tmp_path / "run"], [7, 8], tasks=("Hover",), progress=False, side_by_side="Hover")
    (learned,) = [r for r in rows if r["agent"].startswith("PPO")]
    # evaluations.csv keeps 6 significant digits
    assert learned["rms_error_m"] == pytest.approx(float(last["rms_error_m"]), rel=1e-5)
    assert learned["energy_J"] == pytest.approx(float(last["energy_J"]), rel=1e-5)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3", "sbx-ppo"])
def test_a_fresh_residual_policy_acts_zero_and_flies_its_baseline(tmp_path, algo):
    from flapmav_env.envs.policies import BaselinePolicy
    from flapmav_env.envs.sb3 import FlapMavVecEnv
    from flapmav_env.learn.train import _build, make_env

    if LEARNERS[algo].module == "sbx":
        pytest.importorskip("sbx")
    cfg = config(tmp_path, algo, extra=['env.residual="mim"', 'env_id="FlapMAV-Square-v4"'])
    env = make_env(cfg, seed=3)
    if LEARNERS[algo].module == "sbx":
        with pytest.raises(ValueError, match=r"algo = 'sbx-ppo' cannot start a residual policy at zero"):
            _build(LEARNERS[algo], cfg, 3, env)
        return
    model = _build(LEARNERS[algo], cfg, 3, env)
    obs = env.reset()
    residual, plain = FlapMavVecEnv("FlapMAV-Square-v4", 4, residual="mim"), FlapMavVecEnv("FlapMAV-Square-v4", 4)
    mim = BaselinePolicy("mim", plain)
    residual.seed(5), plain.seed(5)
    o_res, o_plain = residual.reset(), plain.reset()
    for _ in range(30):
        act, _ = model.predict(env.normalize_obs(o_res), deterministic=True)
        assert np.array_equal(act, np.zeros_like(act)), act
        o_res, r_res, _, _ = residual.step(act)
        o_plain, r_plain, _, _ = plain.step(mim.predict(o_plain)[0])
        assert np.array_equal(o_res, o_plain) and np.array_equal(r_res, r_plain)
    assert obs.shape == (4, env.observation_space.shape[0])


def test_the_critic_warm_up_holds_the_policy_and_then_frees_it(tmp_path):
    # Held for every step, a residual policy's action stays zero (it still flies its
    # baseline) while its value function learns; freed after the first rollout, it moves.
    from stable_baselines3.common.utils import set_random_seed

    from flapmav_env.learn.train import _build, hold_policy, make_env, one_thread
    from flapmav_env.study.checkpoints import load_ppo

    base = config(tmp_path, "ppo", extra=['env.residual="mim"'])
    one_thread()  # as train does before it builds: the same initial weights, to the bit
    set_random_seed(0)
    fresh = _build(LEARNERS["ppo"], base, 0, make_env(base, 0))
    for warmup, moved in ((256, False), (32 * 4, True)):
        out = tmp_path / f"w{warmup}"
        cfg = config(
            tmp_path, "ppo", extra=['env.residual="mim"', "ppo.learning_rate=1e-2", f"critic_warmup_steps={warmup}"]
        )
        train(cfg, 0, out, progress=False)
        env = fresh.get_env()
        spaces = {"observation_space": env.observation_space, "action_space": env.action_space}
        policy = load_ppo(out / "model.zip", device="cpu", **spaces).policy
        assert bool(policy.action_net.weight.abs().sum() > 0) is moved, warmup
        assert bool((policy.log_std != fresh.policy.log_std).any()) is moved, warmup
        if not moved:  # no gradient reaches the actor's hidden layers through the zero layer
            held = zip(policy.mlp_extractor.policy_net.parameters(), fresh.policy.mlp_extractor.policy_net.parameters())
            assert all(bool((a == b).all()) for a, b in held)
        learned = zip(policy.value_net.parameters(), fresh.policy.value_net.parameters())
        assert any(bool((a != b).any()) for a, b in learned), "the critic learns either way"
    hold_policy(fresh, True)
    assert not fresh.policy.action_net.weight.requires_grad and not fresh.policy.log_std.requires_grad
    assert all(p.requires_grad for p in fresh.policy.value_net.parameters())
    hold_policy(fresh, False)
    assert fresh.policy.action_net.weight.requires_grad and fresh.policy.log_std.requires_grad


def test_a_critic_warm_up_is_ppos_and_a_whole_number(tmp_path):
    with pytest.raises(ValueError, match=r"critic_warmup_steps = 100 needs algo = 'ppo'.*not 'sac'"):
        train(config(tmp_path, "sac", extra=["critic_warmup_steps=100"]), 0, tmp_path / "x", progress=False)
    with pytest.raises(ValueError, match=r"critic_warmup_steps = 100 holds a residual policy at its baseline"):
        train(config(tmp_path, "ppo", extra=["critic_warmup_steps=100"]), 0, tmp_path / "x", progress=False)
    with pytest.raises(ValueError, match=r"critic_warmup_steps = -1 is outside the allowed range: whole numbers >= 0"):
        config(tmp_path, "ppo", extra=["critic_warmup_steps=-1"])
