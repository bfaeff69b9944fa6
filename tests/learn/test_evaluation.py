"""flapmav_env.learn.evaluation: MIM's level, computed, and the evaluations during training."""

import time

import numpy as np
import pytest

from flapmav_env.envs.policies import BaselinePolicy
from flapmav_env.learn.evaluation import PROCESS_START, Evaluator, Level, eval_task, mim_level, reaches
from flapmav_env.study.evaluation import EVAL_SEEDS, baseline_agent, score


def test_mims_level_is_mims_own_evaluation():
    level = mim_level("Hover", EVAL_SEEDS)
    row = score(baseline_agent("mim"), "Hover", EVAL_SEEDS)
    assert (level.rms_error_m, level.energy_J) == (row["rms_error_m"], row["energy_J"])
    assert level.seeds == EVAL_SEEDS and 0 < level.rms_error_m < 0.05 and 1 < level.energy_J < 5


def test_reaching_needs_the_error_the_energy_and_no_lost_control():
    level = Level("Hover", (1,), 0.01, 2.0)
    ok = {"rms_error_m": 0.01, "energy_J": 2.0, "lost_control_rate": 0.0}
    assert reaches(ok, level)
    assert not reaches(ok | {"rms_error_m": 0.0101}, level)
    assert not reaches(ok | {"energy_J": 2.001}, level)
    assert not reaches(ok | {"lost_control_rate": 0.2, "energy_J": 0.5}, level)


def test_mim_flown_as_a_policy_reaches_its_own_level_and_doing_nothing_does_not():
    level = mim_level("Hover", EVAL_SEEDS[:2])
    evaluator = Evaluator(level, {"actuation": "impedance"})

    def mim_act():
        policy = {}

        def act(obs):
            if "p" not in policy:  # MIM's controller, stepping beside the evaluation's env
                from flapmav_env.envs import FlapMavVectorEnv

                policy["p"] = BaselinePolicy("mim", FlapMavVectorEnv("Hover", len(obs)))
            return policy["p"].predict(obs)[0]

        return act

    row = evaluator(100, mim_act)
    assert row["reached"] and row["rms_error_m"] == pytest.approx(level.rms_error_m, rel=1e-12)
    row = evaluator(200, lambda: lambda obs: np.zeros((len(obs), 5), dtype=np.float32))
    assert not row["reached"] and row["rms_error_m"] > level.rms_error_m
    assert [r["steps"] for r in evaluator.rows] == [100, 200] and evaluator.reached["steps"] == 100
    assert 0 < evaluator.eval_s <= row["wall_s"] and row["train_s"] == pytest.approx(row["wall_s"] - row["eval_s"])


def test_the_task_flown_and_the_clock():
    assert eval_task("FlapMAV-Square-v4") == "Square"
    assert eval_task("FlapMAV-RandomWaypoints-v4") == "Hover"
    assert eval_task("FlapMAV-Hover-v4", "Line") == "Line"
    assert time.time() - 3600 < PROCESS_START <= time.time()
