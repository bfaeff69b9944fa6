"""flapmav_env.learn.learners: the one table of learners."""

import pytest

from flapmav_env.learn.learners import LEARNERS, Learner, learner

pytest.importorskip("stable_baselines3")


def test_every_sb3_interface_learner_loads_a_class_of_sb3s_interface():
    from stable_baselines3.common.base_class import BaseAlgorithm

    for row in LEARNERS.values():
        if row.module in ("stable_baselines3", "sbx"):
            if row.module == "sbx":
                pytest.importorskip("sbx")
            cls = row.load()
            assert issubclass(cls, BaseAlgorithm) and cls.__name__ == row.cls, row
            assert row.off_policy == (row.cls in ("SAC", "TD3")), row


def test_an_unknown_learner_and_a_missing_library_are_named():
    with pytest.raises(ValueError, match="algo = 'a2c' is not one of ppo, sac, td3, sbx-ppo"):
        learner("a2c")
    missing = Learner("x", "no_such_module_here", "X", "x", "extra-x", False, "")
    with pytest.raises(ImportError, match=r"algo = 'x' needs the extra-x extra \(pip install 'flapmav\[extra-x\]'\)"):
        missing.load()
