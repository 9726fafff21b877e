"""The gestures a served hand plays: names within the served directories, never a way out of them."""
from __future__ import annotations

import shutil

import pytest
from live_helpers import ROOT

from controller.live.gestures import ServedGestures, UnknownGesture


@pytest.fixture
def served(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.yaml").write_text("name: secret\n")
    mine = tmp_path / "mine"
    (mine / "set").mkdir(parents=True)
    shutil.copy(ROOT / "gestures" / "one.yaml", mine / "wave.yaml")
    shutil.copy(ROOT / "gestures" / "one.yaml", mine / "set" / "curl.yaml")
    (mine / "link.yaml").symlink_to(outside / "secret.yaml")
    (mine / "away").symlink_to(outside, target_is_directory=True)
    (mine / "inside.yaml").symlink_to(mine / "wave.yaml")       # a link that stays inside is fine
    return ServedGestures([mine]), mine


def test_names_resolve_inside_the_directory_and_the_library(served):
    gestures, mine = served
    assert gestures.resolve("wave") == (mine / "wave.yaml").resolve()
    assert gestures.resolve("set/curl") == gestures.resolve("curl") == (mine / "set" / "curl.yaml").resolve()
    assert gestures.resolve("inside") == (mine / "wave.yaml").resolve()
    assert gestures.resolve("three") == (ROOT / "gestures" / "three.yaml").resolve()     # the project's library
    assert {"wave", "set/curl", "three"} <= set(gestures.names())


@pytest.mark.parametrize("name", ["link", "away/secret", "secret", "../outside/secret", "/etc/passwd", "mine/wave",
                                  "wave.yaml", "", "no-such"])
def test_every_other_name_is_unknown_and_says_only_so(served, name):
    gestures, _ = served
    with pytest.raises(UnknownGesture) as caught:
        gestures.resolve(name)
    assert str(caught.value) == f"unknown gesture {name!r}"
