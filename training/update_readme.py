"""Copy generated tables into README.md, between their markers.

A block ``<!-- generated: PATH -->`` ... ``<!-- end generated -->`` in the README is
replaced by the text of PATH (relative to the repo root). The tables themselves are
written by the commands the README names (e.g. ``flapmav bench``); this only copies them,
so the README never holds a typed-in number. ``--check`` fails if a block is stale (the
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


def main(argv: list[str]) -> int:
    path = ROOT / "README.md"
    text = path.read_text()
    new = render(text)
    if "--check" in argv:
        if new != text:
            print("README.md holds stale generated blocks; run python training/update_readme.py", file=sys.stderr)
            return 1
        return 0
    path.write_text(new)
    print(f"updated {len(BLOCK.findall(text))} generated block(s) in {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
