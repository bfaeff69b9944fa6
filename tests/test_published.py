"""tests/published.py: the comparison of a table made now with the committed one, bit for bit
under the recorded versions and within each column's tolerance otherwise."""

import json

import pytest

from flapmav_env.study import tables
from flapmav_env.study.tables import library_versions, write_versions
from tests.published import RTOL_TRACKING, ToleranceWarning, assert_reproduces, differences, learned, physics

TABLE = """| maneuver | agent | runs | energy (J) [95 % CI] | RMS error (cm) [95 % CI] | lost control |
|---|---|---:|---:|---:|---:|
| Square | PPO-SCFM w2 | 5 × 5 | 21.609 [21.547, 21.669] | 2.08 [1.56, 2.54] | 0 % |

Runs: training seeds × evaluation seeds.
"""


def test_numbers_that_move_as_a_torch_upgrade_moved_them_agree():
    # torch 2.15.0 -> 2.16.0 (issue 24): the energy by 2.3e-4, the tracking error by 1-2 %.
    moved = TABLE.replace("21.609 [21.547, 21.669]", "21.614 [21.550, 21.674]").replace(
        "2.08 [1.56, 2.54]", "2.10 [1.59, 2.53]"
    )
    assert differences(moved, TABLE, learned) == []


def test_a_number_that_moves_past_its_columns_tolerance_fails():
    assert differences(TABLE.replace("21.609", "21.650"), TABLE, learned) == [
        "energy (J) [95 % CI]: 21.650 made against 21.609 published (rtol 0.001)"
    ]
    assert differences(TABLE.replace("2.08 [", "2.40 ["), TABLE, learned) == [
        f"RMS error (cm) [95 % CI]: 2.40 made against 2.08 published (rtol {RTOL_TRACKING:g})"
    ]
    assert differences(TABLE.replace("0 %", "4 %"), TABLE, learned) == [
        "lost control: 4 made against 0 published (rtol 0.001)"
    ]
    # The physics has no learned policy in it: 1e-6, and one unit of the last place.
    assert differences(TABLE.replace("21.609", "21.611"), TABLE, learned) == []
    assert differences(TABLE.replace("21.609", "21.610"), TABLE, physics) == []
    assert differences(TABLE.replace("21.609", "21.611"), TABLE, physics) != []


def test_the_last_printed_place_is_the_resolution():
    # 2.08 and 2.09 can be 2.0849 and 2.0851 rounded, even at rtol 0.
    assert differences("| a |\n| 2.08 |\n", "| a |\n| 2.09 |\n", lambda c: learned("energy")) == []
    assert differences("| a |\n| 2.07 |\n", "| a |\n| 2.09 |\n", lambda c: learned("energy")) != []
    # The finer place: "0" and "0.04" are CSV cells of 6 significant digits, 0.04 apart.
    assert differences("a\n0\n", "a\n0.04\n", learned, csv_file=True) == [
        "a: 0 made against 0.04 published (rtol 0.001)"
    ]
    assert differences("a\n0.00492313\n", "a\n0.00492312\n", learned, csv_file=True) == []
    # Whole numbers agree within rtol alone; 2,506,752 is one number.
    assert differences("2,506,752 steps", "2,506,753 steps", physics) == []
    assert differences("2,506,752 steps", "2,516,752 steps", learned) != []


def test_a_spread_is_compared_on_the_scale_of_what_it_spreads():
    published = "energy_J,energy_std_J\n21.6,0.0106\n"
    # The std over five seeds doubled, by 0.012 J: 5.5e-4 of the energy (measured, torch 2.16).
    assert differences("energy_J,energy_std_J\n21.6,0.0226\n", published, learned, csv_file=True) == []
    assert differences("energy_J,energy_std_J\n21.6,0.0526\n", published, learned, csv_file=True) == [
        "energy_std_J: 0.0526 made against 0.0106 published (rtol 0.001 of energy_J)"
    ]


def test_the_text_around_the_numbers_must_be_the_same():
    assert differences(TABLE.replace("PPO-SCFM w2", "PPO-SCFM w8"), TABLE, learned)[0].startswith("text differs")
    assert differences(TABLE.replace("Runs:", "Seeds:"), TABLE, learned)[0].startswith("text differs")
    assert differences(TABLE + "| Turn |\n", TABLE, learned) == ["6 lines made against 5 published"]


def test_csv_cells_are_numbers_of_their_own():
    # In a CSV a comma separates cells: "5,222" is 5 and 222, not five thousand.
    published = "a,b\n5,222\n"
    assert differences("a,b\n5,222.1\n", published, learned, csv_file=True) == []
    assert differences("a,b\n6,222\n", published, learned, csv_file=True) == [
        "a: 6 made against 5 published (rtol 0.001)"
    ]
    assert differences("a,c\n5,222\n", published, learned, csv_file=True)[0].startswith("the header")


def test_assert_reproduces_is_bit_for_bit_under_the_recorded_versions(tmp_path):
    (tmp_path / "table.md").write_text(TABLE)
    write_versions(tmp_path)  # what this process has loaded
    assert_reproduces(TABLE, tmp_path / "table.md", learned)
    with pytest.raises(AssertionError, match="made with the same versions"):
        assert_reproduces(TABLE.replace("21.609", "21.610"), tmp_path / "table.md", learned)


def test_assert_reproduces_is_tolerant_and_says_so_under_other_versions(tmp_path):
    (tmp_path / "table.md").write_text(TABLE)
    (tmp_path / "versions.json").write_text(json.dumps(library_versions(["numpy"]) | {"numpy": "0.0.1"}))
    with pytest.warns(ToleranceWarning, match=r"within its tolerances \(learned\), not bit for bit: numpy 0.0.1 -> \d"):
        assert_reproduces(TABLE.replace("21.609", "21.610"), tmp_path / "table.md", learned)
    with pytest.raises(AssertionError, match="1 numbers moved past their tolerance"):
        assert_reproduces(TABLE.replace("21.609", "21.700"), tmp_path / "table.md", learned)


def test_a_folder_without_its_versions_is_an_error(tmp_path):
    (tmp_path / "table.md").write_text(TABLE)
    with pytest.raises(AssertionError, match="versions.json is missing"):
        assert_reproduces(TABLE, tmp_path / "table.md", learned)


def test_write_versions_records_the_loaded_libraries_and_keeps_earlier_ones(tmp_path, monkeypatch):
    # design_gains.py writes into flapmav sysid's folder: what the other command recorded stays.
    monkeypatch.setattr(tables, "NUMERIC_LIBRARIES", {"numpy": "numpy"})
    (tmp_path / "versions.json").write_text(json.dumps({"control": "0.0.1", "numpy": "0.0.1"}))
    recorded = json.loads(write_versions(tmp_path).read_text())
    assert recorded["numpy"] == library_versions(["numpy"])["numpy"] != "0.0.1" and recorded["control"] == "0.0.1"
    assert {"python", "flapmav", "cpu_vendor"} <= set(recorded) and "torch" not in recorded
