"""``flapmav sysid`` (flapmav_env.cli.sysid), run as a user runs it."""

import csv


def test_sysid_writes_the_estimates_the_models_and_the_bode_plots(tmp_path, cli):
    r = cli(
        "sysid", "--out", str(tmp_path), "--period-cycles", "200", "--periods", "2", "--lines", "6", "--f-min-hz", "0.5"
    )
    with (tmp_path / "sysid.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["channel"] for r in rows} == {"G_ZK", "G_XPsi", "dZ_Psi", "dX_K"} and {r["filter"] for r in rows} == {
        "on",
        "bypassed",
    }
    assert all(0.0 <= float(r["coherence"]) <= 1.0 + 1e-9 for r in rows)
    with (tmp_path / "sysid_models.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 8
    assert (tmp_path / "sysid_bode.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| G_ZK | on |" in r.stdout and (tmp_path / "sysid_models.md").exists()


def test_sysid_refuses_a_bad_amplitude(tmp_path, cli):
    r = cli("sysid", "--out", str(tmp_path), "--psi0-amplitude", "0.3", check=False)
    assert (
        r.returncode == 2
        and "psi0_amplitude = 0.3 rad (17.188734 deg) is outside the allowed range (0, 0.1) rad" in r.stderr
    )
