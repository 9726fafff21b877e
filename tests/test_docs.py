"""The docs describe this repository and stay inside it.

- docs/architecture.md names every module of controller/ and firmware_sim/, each module once (a
  package's ``__init__.py`` may be named by the package's folder instead);
- no file points outside the repository (the old shared design notes, ``../shared``), and every
  ``docs/<page>.md`` a file names exists, every ``docs/design.md §N`` it cites is a section there;
- relative links in README.md, CHANGELOG.md and docs/*.md lead to files of the repository;
- README.md is a front page: at most 250 lines, the two quick-start commands first, the test
  command one line, and .ci/run runs that line as it is.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = ROOT / "docs" / "architecture.md"
DESIGN = ROOT / "docs" / "design.md"
README = ROOT / "README.md"
SKIP_DIRS = {".git", ".venv", ".venv-lerobot", "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache", "node_modules"}
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".cfg", ".ini", ".csv", ".json", ".sh", ""}
MAX_README_LINES = 250

# Built from pieces so that this file does not match its own patterns.
OLD_DESIGN = "DESIGN" + ".md"
OUTSIDE = [re.compile(p) for p in (r"\.\./shared\b", r"/work/shared\b", re.escape(OLD_DESIGN))]
DOC_REF = re.compile(r"(?<![\w/.-])docs/([\w.-]+\.md)")
DESIGN_SECTION = re.compile(r"docs/design\.md §(\d+)")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


def modules() -> list[Path]:
    return sorted(p.relative_to(ROOT) for base in ("controller", "firmware_sim")
                  for p in (ROOT / base).rglob("*.py") if "__pycache__" not in p.parts)


def repo_text_files() -> list[Path]:
    out = []
    for path in ROOT.rglob("*"):
        rel = path.relative_to(ROOT)
        if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel.parts):
            continue
        if path.is_file() and path.suffix in TEXT_SUFFIXES and path.stat().st_size < 2_000_000:
            out.append(rel)
    return sorted(out)


def read(rel: Path) -> str:
    return (ROOT / rel).read_text(encoding="utf-8", errors="replace")


def named(text: str, path: str) -> int:
    """How often ``path`` appears in ``text`` as a whole path (not as the tail of a longer one)."""
    return len(re.findall(r"(?<![\w/.])" + re.escape(path) + r"(?![\w/])", text))


@pytest.mark.parametrize("module", [str(m) for m in modules()])
def test_architecture_names_every_module_once(module: str) -> None:
    text = ARCHITECTURE.read_text(encoding="utf-8")
    if module.endswith("/__init__.py"):
        package = module[: -len("__init__.py")]
        assert named(text, module) + named(text, package) >= 1, \
            f"docs/architecture.md does not name {module} (or its package {package})"
    else:
        count = named(text, module)
        assert count == 1, f"docs/architecture.md names {module} {count} times; name every module exactly once"


def test_no_file_points_outside_the_repository() -> None:
    found = []
    for rel in repo_text_files():
        if rel == Path(__file__).relative_to(ROOT):
            continue
        for number, line in enumerate(read(rel).splitlines(), 1):
            if any(p.search(line) for p in OUTSIDE):
                found.append(f"{rel}:{number}: {line.strip()[:120]}")
    assert not found, "references outside the repository (use docs/design.md):\n" + "\n".join(found)


def test_every_docs_page_a_file_names_exists() -> None:
    sections = set(re.findall(r"^## §(\d+) ", DESIGN.read_text(encoding="utf-8"), flags=re.M))
    assert sections >= {str(n) for n in range(1, 9)}, "docs/design.md must keep its sections §1-§8"
    broken = []
    for rel in repo_text_files():
        if rel == Path(__file__).relative_to(ROOT):
            continue
        for number, line in enumerate(read(rel).splitlines(), 1):
            for page in DOC_REF.findall(line):
                if not (ROOT / "docs" / page).is_file():
                    broken.append(f"{rel}:{number}: docs/{page} does not exist")
            for section in DESIGN_SECTION.findall(line):
                if section not in sections:
                    broken.append(f"{rel}:{number}: docs/design.md has no §{section}")
    assert not broken, "\n".join(broken)


def markdown_pages() -> list[Path]:
    return [Path("README.md"), Path("CHANGELOG.md"), *sorted(p.relative_to(ROOT) for p in (ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", [str(p) for p in markdown_pages()])
def test_relative_links_lead_to_files_in_the_repository(page: str) -> None:
    text = re.sub(r"```.*?```", "", read(Path(page)), flags=re.S)   # links, not code
    broken = []
    for target in MD_LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue   # a URL or an anchor on the same page
        path = (ROOT / page).parent / target.split("#", 1)[0]
        resolved = path.resolve()
        if ROOT not in resolved.parents and resolved != ROOT:
            broken.append(f"{target}: outside the repository")
        elif not resolved.exists():
            broken.append(f"{target}: no such file")
    assert not broken, f"{page}: " + "; ".join(broken)


def readme_commands() -> list[str]:
    """The README's shell blocks, in order (each block's lines joined)."""
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    return [block.strip() for block in blocks]


def test_readme_is_a_front_page() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines (at most {MAX_README_LINES})"


def test_readme_starts_with_the_two_quick_start_commands() -> None:
    setup_and_play, run_tests = readme_commands()[:2]
    assert "python3 -m venv .venv" in setup_and_play and ".venv/bin/handctl play" in setup_and_play
    assert "\n" not in setup_and_play, "the quick start is one command"
    assert "\n" not in run_tests and "-m pytest" in run_tests, "the test command is one line"


def test_ci_runs_the_readme_test_command_as_written() -> None:
    run_tests = readme_commands()[1]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert run_tests in (line.strip() for line in ci), f".ci/run does not run the README's test command: {run_tests}"


def test_readme_commands_use_the_venv() -> None:
    """A clean shell has no `handctl` on PATH: every command line in the README says .venv/bin/."""
    text = README.read_text(encoding="utf-8")
    bare = [line for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S) for line in block.splitlines()
            if re.match(r"\s*(\$ )?(handctl|python|pip|pytest)\b", line)]
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    # a command written out in the text (a name such as `handctl plot` alone is not one)
    bare += [span for span in re.findall(r"`([^`\n]+)`", prose)
             if re.match(r"(handctl|python|pip|pytest) \S+ \S", span)]
    assert not bare, "commands without .venv/bin/: " + "; ".join(bare)
