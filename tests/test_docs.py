"""The documentation site (``make docs``): it builds with warnings as errors, every internal
link and image of every page resolves, and the environment pages hold the core's tables."""

from __future__ import annotations

import html
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx", reason="the docs extra (make test installs it)")

from flapmav_env import _core  # noqa: E402
from flapmav_env.cli import build_parser  # noqa: E402
from flapmav_env.envs.config import EnvConfig  # noqa: E402
from flapmav_env.envs.registry import ENV_VERSION, env_id_of  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REF = re.compile(r"""(?:href|src)="([^"]+)\"""")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run(
        [sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html", str(ROOT / "docs"), str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    return out


def _text(page: Path) -> str:
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", "", page.read_text())))


def test_every_internal_link_and_image_resolves(site):
    pages = sorted(site.rglob("*.html"))
    assert len(pages) > 20
    ids: dict[Path, set[str]] = {}
    broken = []
    for page in pages:
        for ref in REF.findall(page.read_text()):
            ref = html.unescape(ref)
            if re.match(r"[a-z]+:", ref) or ref.startswith("#") and len(ref) == 1:
                continue
            path, _, frag = ref.partition("#")
            target = (page.parent / path.split("?")[0]).resolve() if path else page
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {ref}")
            elif frag and target.suffix == ".html":
                if target not in ids:
                    ids[target] = set(re.findall(r"""\bid="([^"]+)\"""", target.read_text()))
                if frag not in ids[target]:
                    broken.append(f"{page.relative_to(site)}: {ref} (no such anchor)")
    assert not broken, "\n".join(broken[:20])


def test_the_site_loads_nothing_from_the_network(site):
    remote = [
        f"{page.relative_to(site)}: {ref}"
        for page in sorted(site.rglob("*.html"))
        for ref in re.findall(r'<(?:script|img|link)[^>]*(?:src|href)="(https?://[^"]+)"', page.read_text())
    ]
    assert not remote, remote[:10]
    assert (site / "_static" / "mathjax" / "tex-chtml.js").exists()  # the model's equations render offline


def test_every_task_has_a_page_holding_the_cores_tables(site):
    names = [f["name"] for f in EnvConfig.fields()]
    for row in _core.TASK_TABLE:
        text = _text(site / "_generated" / "envs" / f"{row['name']}.html")
        assert env_id_of(row["name"]) in text and row["doc"] in text
        for f in _core.OBS_FIELDS:
            assert f["name"] in text and f["doc"] in text, (row["name"], f["name"])
        for actuation in ("impedance", "scfm"):
            batch = _core.BatchEnv(1, EnvConfig(actuation=actuation), params=None, flight=None, autoreset="disabled")
            for f in batch.action_fields():
                assert f["name"] in text and f"{f['high']:.6g}" in text, (row["name"], actuation, f["name"])
        assert all(t["name"] in text for t in _core.REWARD_TERMS)
        assert all(n in text for n in names)
        assert f"This page is of v{ENV_VERSION}" in text


def test_the_cli_reference_has_every_command_and_the_changelog_the_current_version(site):
    text = _text(site / "_generated" / "cli.html")
    sub = next(a for a in build_parser()._actions if hasattr(a, "choices") and isinstance(a.choices, dict))
    assert all(f"flapmav {name}" in text for name in sub.choices)
    assert f"v{ENV_VERSION} (current)" in _text(site / "changelog.html")


def test_the_model_page_has_every_section_the_code_cites(site):
    text = _text(site / "MODEL.html")
    cited = set(
        re.findall(r"MODEL\.md §(\d+(?:\.\d+)?)", (ROOT / "rust" / "flapmav-core" / "src" / "env.rs").read_text())
    )
    assert cited and all(re.search(rf"\b{re.escape(c)}\.?\s", text) for c in cited)
