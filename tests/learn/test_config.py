"""flapmav_env.learn.config: training configs, their defaults, overrides and errors."""

import pytest

from flapmav_env.learn.config import TRAIN_DEFAULTS, TRAIN_KEYS, train_config
from flapmav_env.learn.learners import LEARNERS
from flapmav_env.study.evaluation import EVAL_SEEDS

HOVER = 'env_id = "FlapMAV-Hover-v4"\n'


def test_a_training_config_is_the_file_over_the_defaults_with_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('env_id = "FlapMAV-Hover-v4"\nnum_envs = 4\n[ppo]\nn_steps = 64\n')
    cfg = train_config(path, ["ppo.learning_rate=1e-4", "env.duration_s=2.0"])
    assert cfg["num_envs"] == 4 and cfg["ppo"] == {"n_steps": 64, "learning_rate": 1e-4}
    assert cfg["env"] == {"duration_s": 2.0} and cfg["normalize"] == TRAIN_DEFAULTS["normalize"]
    assert TRAIN_DEFAULTS["env"] == {}, "the defaults are not changed"
    with pytest.raises(ValueError, match="expected key=value"):
        train_config(path, ["ppo.n_steps"])
    path.write_text("num_envs = 4\n")
    with pytest.raises(ValueError, match="must name env_id"):
        train_config(path)


def test_every_learner_has_its_section_and_ppo_is_the_default(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(HOVER)
    cfg = train_config(path)
    assert cfg["algo"] == "ppo" and cfg["max_wall_s"] == 0
    assert {row.section for row in LEARNERS.values()} <= set(TRAIN_KEYS)
    assert cfg["eval"] == {"every_steps": 0, "seeds": list(EVAL_SEEDS), "task": "", "stop_at_mim": False}
    cfg = train_config(path, ['algo="sbx-sac"', "sbx-sac.gradient_steps=4", "eval.every_steps=1000"])
    assert cfg["algo"] == "sbx-sac" and cfg["sbx-sac"] == {"gradient_steps": 4} and cfg["eval"]["every_steps"] == 1000


@pytest.mark.parametrize(
    "override, message",
    [
        ('algo="a2c"', "algo = 'a2c' is not one of ppo, sac, td3"),
        ("algo=3", "algo = 3 must be a string"),
        ("max_wall_s=-1", "max_wall_s = -1 is outside the allowed range: whole numbers >= 0"),
        ("eval.every_steps=-5", "eval.every_steps = -5 is outside the allowed range: whole numbers >= 0"),
        ("eval.seeds=[]", r"eval.seeds = \[\] must be a non-empty list of whole numbers"),
        ("eval.seeds=[1, -2]", r"eval.seeds = \[1, -2\] must be a non-empty list"),
        ("eval.stop_at_mim=1", "eval.stop_at_mim = 1 must be true or false"),
        ("eval.task=3", "eval.task = 3 must be a task's name"),
        ("eval.every=3", "unknown key eval.every; the keys of \\[eval\\] are every_steps, seeds, task, stop_at_mim"),
        ("a2c.n_steps=3", "unknown key 'a2c'"),
    ],
)
def test_a_bad_value_is_named_with_its_allowed_range(tmp_path, override, message):
    path = tmp_path / "c.toml"
    path.write_text(HOVER)
    with pytest.raises(ValueError, match=message):
        train_config(path, [override])
