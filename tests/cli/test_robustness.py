"""``flapmav robustness`` (flapmav_env.cli.robustness), run as a user runs it."""

import csv

import pytest


def test_robustness_writes_the_tables_the_markdown_and_the_plot(tmp_path, cli):
    r = cli(
        "robustness",
        "--out",
        str(tmp_path),
        "--tasks",
        "Hover",
        "--episodes",
        "2",
        "--joint-episodes",
        "2",
        "--errors",
        "obs_delay",
        "mass",
        "--quiet",
    )
    with (tmp_path / "robustness.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    points = [(r["error"], r["value"]) for r in rows if r["agent"] == "MIM"]
    assert points == [
        ("nominal", ""),
        ("mass", "0.8"),
        ("mass", "0.9"),
        ("mass", "1.1"),
        ("mass", "1.2"),
        ("obs_delay", "1"),
        ("obs_delay", "2"),
        ("joint", ""),
    ]
    assert {r["agent"] for r in rows} == {"MIM", "MIM+roll", "SCFM"}
    assert all(r["seeds"] == "2" and "nan" not in (v.lower() for v in r.values()) for r in rows)
    with (tmp_path / "robustness_savings.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == len(points)
    assert (tmp_path / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (tmp_path / "robustness.md").read_text()
    assert "| point | MIM | MIM+roll | SCFM |" in text and "| obs delay 80 ms |" in text and "nan" not in text
    assert (tmp_path / "versions.json").exists() and (tmp_path / "robustness_summary.csv").exists()
    assert str(tmp_path / "robustness.md") in r.stdout and "| point |" not in r.stdout  # --quiet: no table


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tasks", "Orbit"], "flapmav robustness: error: --tasks = Orbit is not among the maneuvers Hover, "),
        (["--errors", "wind"], "flapmav robustness: error: --errors: errors = wind is not among mass, spring, "),
        (["--episodes", "0"], "flapmav robustness: error: --episodes = 0 is below 1\n"),
        (["--joint-episodes", "-1"], "flapmav robustness: error: --joint-episodes = -1 is below 0\n"),
        (["--seeds", "1", "1"], "flapmav robustness: error: --seeds = 1 1 repeats a seed\n"),
        (["--seeds", "-3"], "flapmav robustness: error: --seeds = -3 is outside the allowed range [0, 2**64 - 1]\n"),
        (["--policy", "no/such/dir"], "flapmav robustness: error: --policy = no/such/dir: no such folder\n"),
        (["--seeds", "1", "--episodes", "2"], "argument --episodes: not allowed with argument --seeds"),
    ],
)
def test_robustness_refuses_bad_input_in_one_line(tmp_path, cli, args, message):
    r = cli("robustness", "--out", str(tmp_path), *args, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert message in r.stderr
    assert not (tmp_path / "robustness.csv").exists()
