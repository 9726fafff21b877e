"""Ties to one machine that the suite can check itself (tests/README.md lists the rest)."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files cannot be listed")
    return out.splitlines()


def test_no_two_files_differ_only_in_case() -> None:
    """A clone on a case-insensitive file system (macOS, Windows) would lose one of them."""
    seen: dict[str, str] = {}
    clashes = []
    for name in tracked_files():
        other = seen.setdefault(name.lower(), name)
        if other != name:
            clashes.append((other, name))
    assert not clashes, f"files that differ only in case: {clashes}"
