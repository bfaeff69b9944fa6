"""``flapmav coupling`` (flapmav_env.cli.coupling), run as a user runs it."""

import csv


def test_coupling_writes_the_surfaces_the_table_and_the_plot(tmp_path, cli):
    r = cli("coupling", "--out", str(tmp_path), "--n", "2", "--f-max-hz", "4", "--duration-s", "0.5", "--quiet")
    with (tmp_path / "coupling.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8 and set(rows[0]) >= {"f_k_hz", "f_psi_hz", "r_lift_ideal", "r_thrust_disturbance"}
    assert (tmp_path / "coupling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| averaging | decoupled below (Hz) |" in r.stdout


def test_coupling_refuses_a_bad_grid(tmp_path, cli):
    r = cli("coupling", "--out", str(tmp_path), "--n", "1", check=False)
    assert r.returncode == 2 and "n = 1.0 is outside the allowed range whole numbers in [2, 200]" in r.stderr
