"""``flapmav drift`` (flapmav_env.cli.drift), run as a user runs it."""

import csv


def test_drift_writes_the_table_the_summary_and_the_plot(tmp_path, cli):
    r = cli("drift", "--out", str(tmp_path), "--distances", "0.5", "--bearings", "90", "--quiet")
    with (tmp_path / "drift.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 2 * 2  # sides x controllers x vehicles
    assert {r["side"] for r in rows} == {"left", "right"} and {r["vehicle"] for r in rows} == {"nominal", "moved-com"}
    assert all(float(r["drift_m"]) >= 0 and "nan" not in r.values() for r in rows)
    assert (tmp_path / "drift.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| vehicle | u0 (mm) | controller |" in (tmp_path / "drift.md").read_text()
    assert (tmp_path / "versions.json").exists()
    assert str(tmp_path / "drift.md") in r.stdout


def test_drift_refuses_a_negative_distance(tmp_path, cli):
    r = cli("drift", "--out", str(tmp_path), "--distances", "-1", check=False)
    assert r.returncode == 2
    assert r.stderr == "flapmav drift: error: --distances: distance_m = -1 is outside the allowed range (0, 50] m\n"
    assert not (tmp_path / "drift.csv").exists()
