"""The missing-extra hint: an editable install command in a clone, the package's extra when installed."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from controller import extras


def test_a_clone_gets_an_editable_install_of_itself() -> None:
    root = Path(extras.__file__).resolve().parents[1]
    assert extras.install_hint("fit") == f"{sys.executable} -m pip install -e '{root}[fit]'"


def test_an_installed_package_gets_the_extra_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(extras, "_REPO", tmp_path)  # site-packages: no pyproject beside the package
    assert extras.install_hint("plot") == f"{sys.executable} -m pip install 'handctl[plot]'"


def test_the_error_is_one_line() -> None:
    err = extras.missing_extra("fitting", "scipy", "fit")
    assert "\n" not in str(err) and str(err).startswith("fitting needs scipy, the optional [fit] extra: ")
