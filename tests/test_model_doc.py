"""docs/MODEL.md, the model document: every "MODEL.md §N" that the tracked sources cite names one of
its headings, its display math is closed, and no heading number appears twice."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "MODEL.md"
SUFFIXES = {".rs", ".py", ".pyi", ".md", ".toml"}

# "MODEL.md §2.4", and the sections listed after it: "MODEL.md §2.4 and §6", "§2-§4", "§6, §7".
CITATION = re.compile(r"MODEL\.md §(\d+(?:\.\d+)?)((?:(?:\s*[,\-–]\s*|\s+and\s+|\s+or\s+)§\d+(?:\.\d+)?)*)")
SECTION = re.compile(r"§(\d+(?:\.\d+)?)")
# "## 2. One wing: ..." and "### 2.4 Passive pitch: ...".
HEADING = re.compile(r"^(?:## (\d+)\.|### (\d+\.\d+) )", re.MULTILINE)


def tracked_sources() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [
        ROOT / name
        for name in out.splitlines()
        if Path(name).suffix in SUFFIXES and Path(name) != Path("docs/MODEL.md") and (ROOT / name).is_file()
    ]


def citations() -> dict[str, list[str]]:
    """Each cited section, with the files that cite it."""
    cited: dict[str, list[str]] = {}
    for path in tracked_sources():
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in CITATION.finditer(text):
            for section in [m.group(1), *SECTION.findall(m.group(2))]:
                cited.setdefault(section, []).append(str(path.relative_to(ROOT)))
    return cited


def headings(text: str) -> list[str]:
    return [m.group(1) or m.group(2) for m in HEADING.finditer(text)]


def test_the_sources_cite_sections():
    # Guards the scan itself: the code is known to cite these.
    assert {"1", "2.4", "2.5", "3", "4", "6", "7"} <= set(citations())


def test_every_cited_section_is_a_heading_of_the_model_document():
    have = set(headings(DOC.read_text(encoding="utf-8")))
    missing = {s: sorted(set(files)) for s, files in citations().items() if s not in have}
    assert not missing, f"cited in the sources but not a heading of docs/MODEL.md: {missing}"


def test_display_math_is_closed():
    text = DOC.read_text(encoding="utf-8")
    assert text.count("$$") % 2 == 0, "an odd number of $$: a display block is not closed"


def test_no_heading_number_is_repeated():
    numbers = headings(DOC.read_text(encoding="utf-8"))
    repeated = sorted({n for n in numbers if numbers.count(n) > 1})
    assert not repeated, f"repeated heading numbers: {repeated}"


def test_the_numbering_is_the_specifications():
    numbers = headings(DOC.read_text(encoding="utf-8"))
    expected = ["1", "2", "2.1", "2.2", "2.3", "2.4", "2.5", "3", "3.1", "3.2", "3.3", "3.4", "4", "5", "6", "7"]
    assert numbers == expected
