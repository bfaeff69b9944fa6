"""flapmav_env.study.checkpoints: normalisation statistics as JSON, and SB3 models loaded without
unpickling; every bad file named. Needs the ``train`` extra."""

import json
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from flapmav_env.envs.sb3 import FlapMavVecEnv  # noqa: E402
from flapmav_env.study.checkpoints import load_ppo, normalizer, read_stats, save_stats, stats_of  # noqa: E402


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A VecNormalize that has seen some steps, and a (barely) trained PPO saved by SB3."""
    folder = tmp_path_factory.mktemp("run")
    venv = VecNormalize(FlapMavVecEnv("FlapMAV-Hover-v4", 4), clip_obs=7.5, gamma=0.97)
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, policy_kwargs={"net_arch": [16]})
    model.learn(128)
    model.save(str(folder / "model.zip"))
    save_stats(venv, folder / "stats.json")
    return folder, venv, model


def test_statistics_read_back_bit_for_bit_and_normalise_as_vecnormalize(trained):
    folder, venv, _ = trained
    a, b = stats_of(venv), read_stats(folder / "stats.json")
    for field in a.__dataclass_fields__:
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert b.clip_obs == 7.5 and b.gamma == 0.97
    obs = np.random.default_rng(0).normal(0, 3, (5, venv.observation_space.shape[0])).astype(np.float32)
    venv.training = False
    np.testing.assert_array_equal(b.normalize_obs(obs), venv.normalize_obs(obs))
    again = normalizer(folder / "stats.json", FlapMavVecEnv("FlapMAV-Hover-v4", 2), training=False)
    np.testing.assert_array_equal(again.normalize_obs(obs), venv.normalize_obs(obs))
    np.testing.assert_array_equal(again.ret_rms.var, venv.ret_rms.var)


def test_the_model_loads_without_unpickling_and_acts_as_sb3s_loader(trained, monkeypatch):
    folder, venv, _ = trained
    obs = venv.reset()
    expected = PPO.load(str(folder / "model.zip")).predict(obs, deterministic=True)[0]
    import cloudpickle

    def refuse(*_args, **_kw):
        raise AssertionError("unpickled")

    monkeypatch.setattr(cloudpickle, "loads", refuse)
    model = load_ppo(folder / "model.zip", observation_space=venv.observation_space, action_space=venv.action_space)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], expected)
    assert model.clip_range(1.0) == 0.2 and model.num_timesteps == 128


def _damaged(tmp_path, text):
    path = tmp_path / "stats.json"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda t: t[: len(t) // 2], "not valid JSON"),
        (lambda t: t.replace('"flapmav-vecnormalize-1"', '"other"'), "format = 'other'"),
        (lambda t: t.replace('"clip_obs": 7.5', '"clip_obs": "big"'), "clip_obs = 'big'"),
        (lambda t: t.replace('"obs"', '"observations"'), "missing or misplaced entry"),
        (lambda t: json.dumps({**json.loads(t), "ret": {"mean": 0, "var": -1.0, "count": 1}}), "negative"),
    ],
)
def test_a_damaged_statistics_file_is_named(trained, tmp_path, edit, needle):
    text = (trained[0] / "stats.json").read_text()
    path = _damaged(tmp_path, edit(text))
    with pytest.raises(ValueError, match=needle) as e:
        read_stats(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_statistics_for_other_observations_are_refused_by_name(trained, tmp_path):
    doc = json.loads((trained[0] / "stats.json").read_text())
    doc["obs"]["mean"], doc["obs"]["var"] = doc["obs"]["mean"][:-1], doc["obs"]["var"][:-1]
    path = _damaged(tmp_path, json.dumps(doc))
    with pytest.raises(
        ValueError, match=r"stats.json: statistics of observations of shape \(\d+,\), but the environment's"
    ):
        normalizer(path, FlapMavVecEnv("FlapMAV-Hover-v4", 1))


def test_a_truncated_or_foreign_model_is_named(trained, tmp_path):
    folder, venv, _ = trained
    spaces = {"observation_space": venv.observation_space, "action_space": venv.action_space}
    raw = (folder / "model.zip").read_bytes()
    (tmp_path / "cut.zip").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="cut.zip: not a readable SB3 model zip"):
        load_ppo(tmp_path / "cut.zip", **spaces)
    with pytest.raises(ValueError, match="none.zip: no such model file"):
        load_ppo(tmp_path / "none.zip", **spaces)
    import gymnasium as gym

    other = gym.spaces.Box(-1, 1, (venv.observation_space.shape[0] + 1,), np.float32)
    with pytest.raises(ValueError, match=r"model.zip: a model of observation_space shape"):
        load_ppo(folder / "model.zip", observation_space=other, action_space=venv.action_space)
    # A pickled entry it does not know is refused, never unpickled.
    with zipfile.ZipFile(folder / "model.zip") as z, zipfile.ZipFile(tmp_path / "odd.zip", "w") as w:
        for item in z.infolist():
            data = z.read(item.filename)
            if item.filename == "data":
                doc = json.loads(data)
                doc["surprise"] = {":type:": "<class 'object'>", ":serialized:": "gAR9lC4="}
                data = json.dumps(doc).encode()
            w.writestr(item, data)
    with pytest.raises(ValueError, match=r"odd.zip: pickled entries \['surprise'\]"):
        load_ppo(tmp_path / "odd.zip", **spaces)
