"""flapmav soak: its files, and bad flags named."""

import csv

import pytest

from flapmav_env.cli import main


def test_soak_writes_its_tables_and_picture(tmp_path, capsys):
    main(
        [
            "soak",
            "--out",
            str(tmp_path),
            "--seconds",
            "3",
            "--vehicles",
            "8",
            "--phases",
            "vector",
            "--interval-s",
            "0.5",
            "--quiet",
        ]
    )
    with (tmp_path / "soak.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["autoreset"] for r in rows] == ["next_step", "same_step", "disabled"]
    assert all(r["nonfinite"] == "0" and r["replay_identical"] == "True" for r in rows)
    assert (tmp_path / "soak.png").stat().st_size > 0 and (tmp_path / "soak_timeline.csv").exists()
    assert "| vector | disabled | 8 |" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--phases", "vector,gpu"], "--phases = vector,gpu: gpu is not among"),
        (["--seconds", "-1"], "--seconds = -1"),
        (["--vehicles", "0"], "--vehicles = 0"),
    ],
)
def test_bad_flags_are_named(tmp_path, capsys, flags, needle):
    assert main(["soak", "--out", str(tmp_path), *flags]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1
