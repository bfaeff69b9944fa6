"""Scoring agents (flapmav_env.evaluation): baselines and learned policies on the maneuver
tasks, over seeds, and the table. Learned policies need the ``train`` extra."""

import csv
from pathlib import Path

import pytest

from flapmav_env.evaluation import COLUMNS, MANEUVER_TASKS, baseline_agent, evaluate, learned_agent, markdown_table, score

ROOT = Path(__file__).resolve().parents[1]


def test_a_baseline_is_scored_over_its_seeds():
    row = score(baseline_agent("mim"), "Hover", [0, 1])
    assert tuple(row) == COLUMNS
    assert row["maneuver"] == "Hover" and row["agent"] == "MIM" and row["seeds"] == 2
    assert row["energy_J"] > 0 and row["energy_std_J"] > 0 and row["lost_control_rate"] == 0.0
    assert 0 < row["rms_error_m"] <= row["max_error_m"] < 0.05


def test_the_same_seeds_give_the_same_row():
    assert score(baseline_agent("scfm"), "Hover", [3]) == score(baseline_agent("scfm"), "Hover", [3])


def test_evaluate_writes_the_csv_and_the_markdown_of_its_rows(tmp_path):
    rows = evaluate([], [0], tmp_path / "eval", tasks=("Hover", "Line"), progress=False)
    assert [(r["maneuver"], r["agent"]) for r in rows] == [("Hover", "MIM"), ("Hover", "SCFM"), ("Line", "MIM"), ("Line", "SCFM")]
    with (tmp_path / "eval" / "evaluation.csv").open() as fh:
        written = list(csv.DictReader(fh))
    assert list(written[0]) == list(COLUMNS) and len(written) == 4
    assert (tmp_path / "eval" / "evaluation.md").read_text() == markdown_table(rows)
    assert MANEUVER_TASKS == ("Hover", "Square", "Line", "Circle", "TakeoffDescent", "Forward", "Turn")


def test_recording_the_first_seed_changes_no_number_and_writes_a_video_per_run(tmp_path):
    pytest.importorskip("moviepy")
    frames = []
    assert score(baseline_agent("mim"), "Hover", [0, 1], frames) == score(baseline_agent("mim"), "Hover", [0, 1])
    # The reset and the 1 s episode's 25 steps but the last, whose state the same-step reset replaced.
    assert len(frames) == 25
    evaluate([], [0], tmp_path / "eval", tasks=("Hover",), progress=False, video=tmp_path / "video")
    assert sorted(p.name for p in (tmp_path / "video").iterdir()) == ["hover_mim.mp4", "hover_scfm.mp4"]


def test_the_markdown_table():
    row = {"maneuver": "Hover", "agent": "MIM", "seeds": 5, "energy_J": 2.2244, "energy_std_J": 0.0123, "duration_s": 0.95,
           "mean_power_W": 2.2, "rms_error_m": 0.00612, "max_error_m": 0.0101, "lost_control_rate": 0.2}
    lines = markdown_table([row]).splitlines()
    assert lines[2] == "| Hover | MIM | 5 | 0.950 | 2.224 ± 0.012 | 2.200 | 0.0061 | 0.0101 | 20 % |"
    assert "exactly the maneuver's duration" in lines[-1]


def test_a_learned_policy_is_an_agent():
    pytest.importorskip("stable_baselines3")
    agent = learned_agent(ROOT / "training" / "policies" / "hover")
    assert agent.name == "PPO (Hover)" and agent.env_kwargs.get("actuation", "impedance") == "impedance"
    row = score(agent, "Hover", [0])
    assert row["agent"] == "PPO (Hover)" and row["energy_J"] > 0 and row["lost_control_rate"] == 0.0
