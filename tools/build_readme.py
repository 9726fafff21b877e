"""Build README.md from its parts: docs/readme/head.md, the per-part docs, docs/readme/tail.md.

Each part of the project is documented in docs/<part>.md (headings from `#`); the README carries
them in a fixed order with headings shifted so each part starts at `##` (code fences untouched) and
links made relative to the repository root. tests/test_readme.py checks README.md is up to date.

    python tools/build_readme.py          # rewrite README.md
    python tools/build_readme.py --check  # exit 1 if README.md differs from what it would write
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PARTS = ["model", "spectra", "sequences", "play", "bus", "firmware_sim", "rehab"]
LINKS = {"](fig4.png)": "](docs/fig4.png)", "](rehab-report.png)": "](docs/rehab-report.png)",
         "](../gestures/": "](gestures/"}


def demote(text: str) -> str:
    """Shift headings so the part's first heading becomes `##`; lines in code fences stay as they are."""
    out, fence, first = [], False, None
    for line in text.splitlines():
        if line.startswith("```"):
            fence = not fence
        match = None if fence else re.match(r"^(#+) ", line)
        if match:
            level = len(match.group(1))
            first = level if first is None else first
            line = "#" * min(6, level + 2 - first) + line[level:]
        out.append(line)
    joined = "\n".join(out)
    for old, new in LINKS.items():
        joined = joined.replace(old, new)
    return joined


def build() -> str:
    docs = ROOT / "docs"
    parts = [(docs / "readme" / "head.md").read_text(encoding="utf-8").rstrip()]
    parts += [demote((docs / f"{name}.md").read_text(encoding="utf-8")).rstrip() for name in PARTS]
    parts.append((docs / "readme" / "tail.md").read_text(encoding="utf-8").rstrip())
    return "\n\n".join(parts) + "\n"


def main(argv: list[str]) -> int:
    text = build()
    readme = ROOT / "README.md"
    if "--check" in argv:
        if readme.read_text(encoding="utf-8") != text:
            print("README.md is out of date: run python tools/build_readme.py", file=sys.stderr)
            return 1
        return 0
    readme.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
