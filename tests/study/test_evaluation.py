"""Scoring agents (flapmav_env.study.evaluation): baselines and learned policies on the maneuver
tasks, over seeds, the folders of policies, and what evaluate writes. Learned policies need
the ``train`` extra."""

import csv
import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from flapmav_env.study import aggregate
from flapmav_env.study.evaluation import (
    COLUMNS,
    MANEUVER_TASKS,
    baseline_agent,
    baseline_agents,
    evaluate,
    learned_agent,
    policy_folders,
    policy_name,
    policy_names,
    score,
)

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "training" / "policies" / "study"


def test_a_baseline_is_scored_over_its_seeds():
    row = score(baseline_agent("mim"), "Hover", [0, 1])
    assert tuple(row)[: len(COLUMNS)] == COLUMNS
    assert row["maneuver"] == "Hover" and row["agent"] == "MIM" and row["seeds"] == 2 and row["training_seed"] is None
    assert row["energy_J"] > 0 and row["energy_std_J"] > 0 and row["lost_control_rate"] == 0.0
    assert 0 < row["rms_error_m"] <= row["max_error_m"] < 0.05
    assert len(row["energy_per_seed_J"]) == 2 and sum(row["energy_per_seed_J"]) / 2 == pytest.approx(row["energy_J"])


def test_the_same_seeds_give_the_same_row():
    assert score(baseline_agent("scfm"), "Hover", [3]) == score(baseline_agent("scfm"), "Hover", [3])


def test_the_roll_loop_baseline_flies_the_turn_and_is_mims_alone():
    assert [a.name for a in baseline_agents()] == ["MIM", "MIM+roll", "SCFM"]
    thesis, looped = (score(a, "Turn", [0]) for a in baseline_agents()[:2])
    assert looped["rms_error_m"] < thesis["rms_error_m"] / 3
    with pytest.raises(ValueError, match="roll_loop is MIM's"):
        baseline_agent("scfm", roll_loop=True)


def test_evaluate_writes_the_rows_the_aggregates_and_the_tables(tmp_path):
    rows = evaluate([], [0, 1], tmp_path / "eval", tasks=("Hover", "Line"), progress=False, side_by_side="Hover")
    assert [(r["maneuver"], r["agent"]) for r in rows] == [
        (t, a) for t in ("Hover", "Line") for a in ("MIM", "MIM+roll", "SCFM")
    ]
    with (tmp_path / "eval" / "runs.csv").open() as fh:
        written = list(csv.DictReader(fh))
    assert list(written[0]) == list(COLUMNS) and len(written) == 6
    agg = aggregate.aggregate(rows)
    with (tmp_path / "eval" / "evaluation.csv").open() as fh:
        assert [r["agent"] for r in csv.DictReader(fh)] == [r["agent"] for r in agg]
    assert (tmp_path / "eval" / "evaluation.md").read_text() == aggregate.markdown_table(agg)
    assert (tmp_path / "eval" / "pareto.md").read_text() == aggregate.pareto_table(agg)
    assert (tmp_path / "eval" / "best.md").read_text() == aggregate.best_table(agg)
    assert MANEUVER_TASKS == ("Hover", "Square", "Line", "Circle", "TakeoffDescent", "Forward", "Turn")
    with pytest.raises(ValueError, match="side_by_side = 'Turn'"):
        evaluate([], [0], None, tasks=("Hover",), progress=False, side_by_side="Turn")


def test_recording_the_first_seed_changes_no_number_and_writes_a_video_per_run(tmp_path):
    pytest.importorskip("moviepy")
    frames = []
    assert score(baseline_agent("mim"), "Hover", [0, 1], frames) == score(baseline_agent("mim"), "Hover", [0, 1])
    # The reset and the 1 s episode's 25 steps but the last, whose state the same-step reset replaced.
    assert len(frames) == 25
    evaluate(
        [], [0], tmp_path / "eval", tasks=("Hover",), progress=False, video=tmp_path / "video", side_by_side="Hover"
    )
    assert sorted(p.name for p in (tmp_path / "video").iterdir()) == [
        "hover_mim-roll.mp4",
        "hover_mim.mp4",
        "hover_scfm.mp4",
    ]


def test_policy_folders_find_a_policy_a_group_and_a_study(tmp_path):
    for group, seeds in (("b", (10, 2)), ("a", (0,))):
        for s in seeds:
            (tmp_path / "study" / group / f"seed{s}").mkdir(parents=True)
            (tmp_path / "study" / group / f"seed{s}" / "train_meta.json").write_text("{}")
    (tmp_path / "study" / "b" / "notes").mkdir()
    study = tmp_path / "study"
    assert policy_folders(study / "b" / "seed2") == [study / "b" / "seed2"]
    assert policy_folders(study / "b") == [study / "b" / "seed2", study / "b" / "seed10"]
    assert policy_folders(study) == [study / "a" / "seed0", study / "b" / "seed2", study / "b" / "seed10"]
    (study / "study.json").write_text(json.dumps({"groups": {"b": {}, "a": {}}}))
    assert policy_folders(study)[0] == study / "b" / "seed2", "the study's own order"
    with pytest.raises(ValueError, match="holds no policy"):
        policy_folders(tmp_path / "study" / "b" / "notes")


def test_a_policy_is_named_by_its_actuation_weight_and_task():
    meta = {"env_id": "FlapMAV-RandomWaypoints-v4", "config": {"env": {"w_energy": 0.5}}}
    assert policy_name(meta) == "PPO-MIM w0.5"
    meta = {"env_id": "FlapMAV-Hover-v4", "config": {"env": {"actuation": "scfm"}}}
    assert policy_name(meta) == "PPO-SCFM w2 (Hover)"
    env = {"residual": "mim", "gains": {"steer": {"mim_roll_dk": 5.0}}, "w_energy": 8.0}
    meta = {"env_id": "FlapMAV-RandomRegimes-v4", "config": {"env": env}}
    assert policy_name(meta) == "PPO-MIM+roll-residual w8 (RandomRegimes)"
    meta["config"]["env"] = {"residual": "scfm", "actuation": "scfm", "w_energy": 8.0}
    assert policy_name(meta) == "PPO-SCFM-residual w8 (RandomRegimes)"
    # A residual bounded otherwise than by default says so; the default bound does not.
    meta["config"]["env"] = {**env, "residual_fraction": 0.1, "w_energy": 2.0}
    assert policy_name(meta) == "PPO-MIM+roll-residual w2 (RandomRegimes, fraction 0.1)"
    meta["config"]["env"] = {**env, "residual_fraction": 0.25}
    assert policy_name(meta) == "PPO-MIM+roll-residual w8 (RandomRegimes)"


def test_policies_of_one_name_and_different_budgets_are_told_apart_with_their_task():
    def meta(env_id: str, steps: int, **env: Any) -> dict[str, Any]:
        return {"env_id": env_id, "config": {"total_timesteps": steps, "env": {"w_energy": 8.0, **env}}}

    metas = [
        meta("FlapMAV-Hover-v4", 600_000),
        meta("FlapMAV-Hover-v4", 2_000_000),
        meta("FlapMAV-Hover-v4", 600_000, actuation="scfm"),
        meta("FlapMAV-Circle-v4", 600_000),
        meta("FlapMAV-RandomWaypoints-v4", 5_000_000),
        meta("FlapMAV-RandomWaypoints-v4", 2_500_000, w_energy=2.0),
    ]
    assert policy_names(metas) == [
        "PPO-MIM w8 (Hover, 0.6M steps)",
        "PPO-MIM w8 (Hover, 2M steps)",
        "PPO-SCFM w8 (Hover, 0.6M steps)",  # the whole task: it still pairs with its MIM
        "PPO-MIM w8 (Circle)",  # one budget on its task: no note
        "PPO-MIM w8",
        "PPO-MIM w2",  # different budgets but different names
    ]
    assert aggregate.pairs([{"agent": n} for n in policy_names(metas)]) == [
        ("PPO-MIM w8 (Hover, 0.6M steps)", "PPO-SCFM w8 (Hover, 0.6M steps)")
    ]
    assert aggregate.kind("PPO-MIM w8 (Hover, 2M steps)", MANEUVER_TASKS) == "specialist"
    assert policy_names(metas[3:]) == [policy_name(m) for m in metas[3:]], "no budget told, none named"


def test_a_learned_policy_is_an_agent():
    pytest.importorskip("stable_baselines3")
    folder = policy_folders(STUDY)[0]
    agent = learned_agent(folder)
    meta = json.loads((folder / "train_meta.json").read_text())
    assert agent.name == policy_name(meta) and agent.training_seed == meta["seed"]
    row = score(agent, "Hover", [0])
    assert row["agent"] == agent.name and row["training_seed"] == meta["seed"] and row["energy_J"] > 0


def test_a_specialist_is_scored_on_its_own_maneuver_only(tmp_path):
    pytest.importorskip("stable_baselines3")
    folder = tmp_path / "hover"
    shutil.copytree(policy_folders(STUDY)[0], folder)
    meta = json.loads((folder / "train_meta.json").read_text())
    meta["env_id"] = "FlapMAV-Hover-v4"
    (folder / "train_meta.json").write_text(json.dumps(meta))
    agent = learned_agent(folder)
    assert agent.maneuver == "Hover" and agent.flies("Hover") and not agent.flies("Line")
    rows = evaluate([folder], [0], None, tasks=("Hover", "Line"), progress=False, side_by_side="Line")
    assert [(r["maneuver"], r["agent"]) for r in rows if r["training_seed"] is not None] == [("Hover", agent.name)]
    assert learned_agent(policy_folders(STUDY)[0]).maneuver is None, "the generalist flies every maneuver"


def test_a_group_of_seeds_is_aggregated_over_its_training_seeds(tmp_path):
    pytest.importorskip("stable_baselines3")
    group = policy_folders(STUDY)[:2]
    for i, folder in enumerate(group):
        shutil.copytree(folder, tmp_path / "g" / f"seed{i}")
    rows = evaluate([tmp_path / "g"], [0, 1], None, tasks=("Hover",), progress=False, side_by_side="Hover")
    learned = [r for r in rows if r["training_seed"] is not None]
    assert len(learned) == 2
    agg = aggregate.aggregate(rows)
    assert agg[0]["training_seeds"] == 2 and agg[0]["seeds"] == 2
    assert agg[0]["energy_J"] == pytest.approx((learned[0]["energy_J"] + learned[1]["energy_J"]) / 2)
