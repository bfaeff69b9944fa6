"""``flapmav thesis`` (flapmav_env.cli.thesis), run as a user runs it."""

import csv


def test_thesis_writes_the_comparison_without_nan(cli, tmp_path):
    figures = tmp_path / "figures.md"
    figures.write_text(
        "| id | figure | conditions | thesis value | where |\n|---|---|---|---|---|\n"
        "| k_op | the hover stiffness | psi0 = 0 | 4e-3 N·m/rad | §5.3 |\n"
        "| hover_power_scfm | hover power, SCFM | 1 s | 2.2 W | §6.3.4 |\n"
        "| nothing | unknown | | 1 W | - |\n",
        encoding="utf-8",
    )
    r = cli("thesis", "--figures", str(figures), "--out", str(tmp_path / "out"))
    assert "figure of merit" in r.stdout
    with (tmp_path / "out" / "thesis_comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["id"] for r in rows] == ["k_op", "hover_power_scfm", "nothing"]
    assert (
        float(rows[0]["model"]) > 0
        and rows[2]["model"] == ""
        and "nan" not in (tmp_path / "out" / "thesis_comparison.csv").read_text().lower()
    )


def test_a_missing_figures_file_is_one_line_and_exit_2(cli, tmp_path):
    r = cli("thesis", "--figures", str(tmp_path / "none.md"), "--out", str(tmp_path), check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "none.md" in r.stderr


def test_thesis_reads_the_shipped_figures_by_default(cli, tmp_path):
    from flapmav_env.study.thesis import FIGURES, read_figures

    cli("thesis", "--out", str(tmp_path))
    with (tmp_path / "thesis_comparison.csv").open() as fh:
        ids = [r["id"] for r in csv.DictReader(fh)]
    assert ids == [f.id for f in read_figures(FIGURES)] and "hover_power_mim" in ids
    assert "Phase-wise powers of the take-off and descent" in (tmp_path / "thesis_comparison.md").read_text()
    readings = (tmp_path / "psi20_readings.csv").read_text()
    assert "nan" not in readings.lower() and readings.startswith("reading,lift_plus_bw")
