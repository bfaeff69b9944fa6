"""The fuzz targets' regressions and a short campaign (tests/fuzz/campaign.py).

Every file of ``corpus/<target>/`` (seeds) and ``crashes/<target>/`` (inputs that once
crashed, now fixed) is replayed through its target in process and must pass. A crash file
named ``<issue id>-...`` is a known bug outside this folder's reach (``targets.KNOWN_ISSUES``:
in the Rust core or a module owned elsewhere): its replay is a strict xfail, so it turns
into a failure the day the bug is fixed and the file should be renamed. The campaign runs
every target for a few seconds under atheris and checks ``fuzz.csv``.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("atheris")
pytest.importorskip("dm_env_rpc")

from tests.fuzz import campaign, targets  # noqa: E402

HERE = Path(__file__).resolve().parent
ISSUES = {issue["id"]: issue for issue in targets.KNOWN_ISSUES}


def _inputs(folder: str) -> list[object]:
    params = []
    for path in sorted((HERE / folder).glob("*/*")):
        if not path.is_file():
            continue
        target = path.parent.name
        issue = next((ISSUES[i] for i in ISSUES if path.name.startswith(f"{i}-")), None)
        marks = [pytest.mark.xfail(strict=True, reason=f"known issue {issue['id']}: {issue['where']}")] if issue else []
        params.append(pytest.param(target, path, marks=marks, id=f"{target}/{path.name}"))
    return params


def test_every_target_has_a_seed_corpus_and_is_named_in_the_campaign():
    assert tuple(targets.TARGETS) == campaign.TARGET_NAMES
    for name in targets.TARGETS:
        assert any((HERE / "corpus" / name).iterdir()), name


@pytest.mark.parametrize(("target", "path"), _inputs("corpus"))
def test_seed_corpus_replays(target, path):
    targets.TARGETS[target](path.read_bytes())


@pytest.mark.parametrize(("target", "path"), _inputs("crashes"))
def test_crash_replays(target, path):
    targets.TARGETS[target](path.read_bytes())


def test_known_issue_files_name_an_issue_of_their_target():
    for path in (HERE / "crashes").glob("*/*"):
        for issue in ISSUES.values():
            if path.name.startswith(f"{issue['id']}-"):
                assert path.parent.name in issue["targets"], path


def test_parse_output_reads_the_last_count_and_coverage():
    text = "#2\tINITED cov: 10 ft: 11 corp: 1/1b exec/s: 0 rss: 60Mb\n#17\tNEW    cov: 12 ft: 14\n#64\tpulse  cov: 12 ft: 14\nDone 80 runs in 3 second(s)\n"
    assert campaign.parse_output(text) == (80, 12)
    assert campaign.parse_output("") == (0, 0)


def test_a_short_campaign_writes_the_table_and_finds_no_new_crash(tmp_path):
    seconds_per_target = 3
    names = list(targets.TARGETS)
    before = {p for p in (HERE / "crashes").glob("*/*")}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "tests.fuzz.campaign",
            "--seconds",
            str(seconds_per_target * len(names)),
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        cwd=campaign.ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    new = {p for p in (HERE / "crashes").glob("*/*")} - before
    assert not new, f"new crashes (triage and commit them): {sorted(map(str, new))}\n{proc.stdout}{proc.stderr[-2000:]}"
    with open(tmp_path / "fuzz.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["target"] for r in rows] == names
    assert list(rows[0]) == list(campaign.COLUMNS)
    for r in rows:
        assert r["engine"] == "atheris"
        assert int(r["inputs"]) > 0, r
        assert "nan" not in ",".join(r.values()).lower()
        # Open crashes are the known issues' files only (strict xfails above).
        known = (
            sum(
                1 for p in (HERE / "crashes" / r["target"]).glob("*") if any(p.name.startswith(f"{i}-") for i in ISSUES)
            )
            if (HERE / "crashes" / r["target"]).is_dir()
            else 0
        )
        assert int(r["crashes_open"]) == known, r
    assert (tmp_path / "fuzz.md").read_text().startswith("| target |")
    assert proc.returncode == (1 if any(int(r["crashes_open"]) for r in rows) else 0)
