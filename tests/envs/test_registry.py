"""The environments' ids and their registration (flapmav_env.envs.registry), and the core's registries behind them."""

import gymnasium as gym
import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.envs import TASKS


def test_every_task_is_registered_at_the_classes():
    for task in TASKS:
        spec = gym.spec(fm.env_id_of(task))
        assert spec.entry_point == "flapmav_env.envs:FlapMavEnv" and spec.kwargs == {"task": task}
        assert spec.vector_entry_point == "flapmav_env.envs:FlapMavVectorEnv"
    assert isinstance(gym.make("FlapMAV-Line-v4").unwrapped, fm.FlapMavEnv)


def test_the_core_registries_agree_with_the_name_lists():
    core = fm._core
    assert [t["name"] for t in core.TASK_TABLE] == core.TASKS == list(TASKS)
    assert [t["maneuver"] for t in core.TASK_TABLE if not t["random"]] == core.MANEUVERS
    for t in core.TASK_TABLE:
        assert set(t) == {"name", "maneuver", "duration_s", "doc", "random"} and t["doc"]
        assert t["random"] == (t["maneuver"] is None) == (t["duration_s"] is None)
        batch = core.BatchEnv(1, core.EnvConfig(task=t["name"]), params=None, flight=None, autoreset="disabled")
        if not t["random"]:
            assert core.maneuver_reference(t["maneuver"], np.zeros(1))[1] == t["duration_s"] == batch.duration(0)
    assert [c["name"] for c in core.CONTROLLER_TABLE] == core.CONTROLLERS
    assert [(c["name"], c["actuation"]) for c in core.CONTROLLER_TABLE] == core.BASELINE_ACTUATION
    sections = fm.FlightConfig().to_dict()
    for c in core.CONTROLLER_TABLE:
        assert set(c) == {"name", "actuation", "gains", "doc"} and c["doc"] and set(c["gains"]) <= set(sections)
    # The reward's terms are the first fields of the info, their formulas its docs, and they
    # add up to the reward.
    terms = core.REWARD_TERMS
    assert [t["name"] for t in terms] == [f["name"] for f in core.INFO_FIELDS[: len(terms)]]
    assert [t["formula"] for t in terms] == [f["doc"] for f in core.INFO_FIELDS[: len(terms)]]
    settings = {f["name"] for f in fm.EnvConfig.fields()}
    assert all(set(t) == {"name", "settings", "formula", "doc"} and set(t["settings"]) <= settings for t in terms)
    env = fm.FlapMavEnv("Square", duration_s=0.2)
    env.reset(seed=1)
    _, reward, _, _, info = env.step(np.full(5, 0.3, np.float32))
    assert reward == sum(info[t["name"]] for t in terms)


def test_a_process_that_never_imported_the_package_makes_the_env_by_its_module_id():
    import subprocess
    import sys

    code = "import gymnasium as gym; e = gym.make('flapmav_env:FlapMAV-Hover-v4'); print(e.reset(seed=0)[0].shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "(35,)"


def test_an_id_is_a_task_of_this_version_or_a_named_error():
    from flapmav_env.envs.registry import ENV_VERSION, task_of, vector_creator

    assert task_of(f"FlapMAV-Square-v{ENV_VERSION}") == "Square"
    with pytest.raises(
        ValueError, match=r"FlapMAV-Square-v3' is not a flapmav environment of this version: the environments are v4"
    ):
        task_of("FlapMAV-Square-v3")
    with pytest.raises(
        ValueError, match=r"'CartPole-v1' is not a flapmav environment: it is one of FlapMAV-Hover-v4, "
    ):
        task_of("CartPole-v1")
    assert vector_creator("FlapMAV-Hover-v4") is fm.FlapMavVectorEnv
