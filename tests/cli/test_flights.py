"""``flapmav fly`` and ``flapmav bench`` (flapmav_env.cli.flights): run as a user runs them,
and run_bench."""

import csv
import json

import pytest

from flapmav_env.cli.flights import run_bench
from flapmav_env.study.flight import CSV_COLUMNS, markdown_table


def test_fly_cli_json_csv_and_plot(tmp_path, cli):
    out = cli(
        "fly",
        "--controller",
        "mim",
        "--maneuver",
        "line",
        "--json",
        "--csv",
        str(tmp_path / "l.csv"),
        "--plot",
        str(tmp_path / "l.png"),
    )
    r = json.loads(out.stdout)
    for key in (
        "energy_J",
        "mean_power_W",
        "duration_s",
        "rms_error_m",
        "max_error_m",
        "final_speed_mps",
        "lost_control",
    ):
        assert key in r
    assert r["lost_control"] is False and r["energy_J"] > 0 and r["duration_s"] == pytest.approx(7.0)
    with (tmp_path / "l.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [c[0] for c in CSV_COLUMNS]
    assert len(rows) == 175  # 7 s at 25 cycles per second
    assert float(rows[-1]["energy_J"]) < r["energy_J"]
    assert (tmp_path / "l.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "suffix, text",
    [
        (".toml", "[[waypoint]]\nt = 1.5\nx = 0.3\nz = 0.4\n[[waypoint]]\nt = 3\nx = 0\nz = 0.2\n"),
        (".csv", "t,x,z\n1.5,0.3,0.4\n3,0,0.2\n"),
    ],
)
def test_waypoint_files(tmp_path, suffix, text, cli):
    path = tmp_path / f"hop{suffix}"
    path.write_text(text)
    r = json.loads(cli("fly", "--controller", "scfm", "--maneuver", str(path), "--json").stdout)
    assert r["maneuver"] == "hop" and r["duration_s"] == pytest.approx(4.0, abs=0.05)
    assert not r["lost_control"] and r["max_error_m"] < 0.1


def test_a_partial_gains_file_changes_only_what_it_sets(tmp_path, cli):
    # A first user's file: before, it was refused with "missing field `deadband`".
    (tmp_path / "roll.toml").write_text("[steer]\nmim_roll_dk = 5.0\n")
    (tmp_path / "same.toml").write_text("[steer]\n")
    fly = ("fly", "--controller", "mim", "--maneuver", "turn", "--json")
    rolled = json.loads(cli(*fly, "--gains", str(tmp_path / "roll.toml")).stdout)
    same = json.loads(cli(*fly, "--gains", str(tmp_path / "same.toml")).stdout)
    default = json.loads(cli(*fly).stdout)
    assert same == default and rolled["energy_J"] != default["energy_J"]
    (tmp_path / "typo.toml").write_text("[steer]\nmim_rol_dk = 5.0\n")
    r = cli(*fly, "--gains", str(tmp_path / "typo.toml"), check=False)
    assert r.returncode == 2 and "unknown field `mim_rol_dk`" in r.stderr, r.stderr


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--controller", "pid", "--maneuver", "hover"], "invalid choice: 'pid'"),
        (["--controller", "mim", "--maneuver", "loop"], 'maneuver "loop" is not one of'),
        (
            ["--controller", "mim", "--maneuver", "hover", "--duration", "-1"],
            "--duration: duration_s = -1.0 s is outside",
        ),
        (["--controller", "mim", "--maneuver", "nowhere.csv"], "cannot read"),
        (
            ["--controller", "mim", "--maneuver", "hover", "--video", "f.avi"],
            "--video = 'f.avi': the file must end in .mp4 or .gif",
        ),
    ],
)
def test_fly_bad_input_is_one_line_and_exit_2(args, needle, cli):
    r = cli("fly", *args, check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr


def test_fly_writes_a_video_a_frame_per_cycle(tmp_path, cli):
    pytest.importorskip("moviepy")
    from moviepy import VideoFileClip

    cli(
        "fly",
        "--controller",
        "mim",
        "--maneuver",
        "hover",
        "--duration",
        "0.6",
        "--video",
        str(tmp_path / "v" / "hover.mp4"),
    )
    clip = VideoFileClip(str(tmp_path / "v" / "hover.mp4"))
    assert clip.fps == 25 and clip.duration == pytest.approx(0.6, abs=0.05) and list(clip.size) == [640, 360]
    clip.close()


def test_bench_writes_tables_and_plots_without_nan(tmp_path):
    rows = run_bench(tmp_path, maneuvers=("hover", "line"), progress=False)
    assert len(rows) == 4
    text = (tmp_path / "energy_per_maneuver.csv").read_text()
    assert "nan" not in text.lower()
    md = (tmp_path / "energy_per_maneuver.md").read_text()
    assert md == markdown_table(rows) and "| line | MIM |" in md
    for m in ("hover", "line"):
        for c in ("mim", "scfm"):
            assert (tmp_path / "plots" / f"{m}_{c}.png").exists()
    assert (tmp_path / "energy_per_maneuver.png").exists()


def test_bench_writes_the_turn_and_fast_flight_tables_without_nan(tmp_path):
    run_bench(tmp_path, maneuvers=("forward", "turn"), progress=False)
    for name in ("turn", "fast_flight"):
        text = (tmp_path / f"{name}.csv").read_text()
        assert "nan" not in text.lower(), name
        assert (tmp_path / f"{name}.md").read_text().startswith("| controller |")
    turn = (tmp_path / "turn.md").read_text()
    assert "| MIM | thesis |" in turn and "| MIM | thesis + roll loop |" in turn and "| SCFM | thesis |" in turn
    fast = (tmp_path / "fast_flight.md").read_text()
    assert "| MIM | hover |" in fast and "| SCFM | relative |" in fast


def test_bench_writes_the_takeoff_phases_table(tmp_path):
    run_bench(tmp_path, maneuvers=("takeoff-descent",), progress=False)
    text = (tmp_path / "takeoff_phases.csv").read_text()
    assert "nan" not in text.lower()
    rows = list(csv.DictReader(text.splitlines()))
    assert [r["controller"] for r in rows] == ["mim", "scfm"]
    assert all(float(r["climb_mean_power_W"]) > 0 and float(r["descent_mean_power_W"]) > 0 for r in rows)
    assert (tmp_path / "takeoff_phases.md").read_text().startswith("| controller | climb (s) |")
