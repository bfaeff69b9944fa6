"""Copy generated tables into README.md and the documentation's pages, between their markers.

A block ``<!-- generated: PATH -->`` ... ``<!-- end generated -->`` in the README or in a
page of ``docs/`` is
replaced by the text of PATH (relative to the repo root). The tables themselves are
written by the commands the pages name (e.g. ``flapmav bench``); this only copies them,
so no page holds a typed-in number. ``--check`` fails if a block is stale (the
test suite runs that).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"(<!-- generated: (?P<path>\S+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)


def render(readme: str) -> str:
    def fill(m: re.Match[str]) -> str:
        return m.group(1) + (ROOT / m.group("path")).read_text() + m.group(4)

    return BLOCK.sub(fill, readme)


def pages() -> list[Path]:
    """The README and the documentation's own pages (not the site's build or its
    generated pages)."""
    docs = sorted(p for p in (ROOT / "docs").rglob("*.md") if not {"_build", "_generated"} & set(p.parts))
    return [ROOT / "README.md", *docs]


def main(argv: list[str]) -> int:
    stale, count = [], 0
    for path in pages():
        text = path.read_text()
        new = render(text)
        count += len(BLOCK.findall(text))
        if new != text:
            stale.append(path)
            if "--check" not in argv:
                path.write_text(new)
    if "--check" in argv:
        if stale:
            names = ", ".join(str(p.relative_to(ROOT)) for p in stale)
            print(f"{names}: stale generated blocks; run python training/update_readme.py", file=sys.stderr)
            return 1
        return 0
    print(f"updated {len(stale)} file(s), {count} generated block(s) in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
