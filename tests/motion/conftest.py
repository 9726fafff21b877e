"""Shared fixtures of the motion tests: a hand whose feasible set is not convex (so straight
transitions can leave it). The repository root and the default hand are tests/conftest.py's."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from controller.formats.yamlio import load_file
from controller.model.hand import loads_hand

ROOT = Path(__file__).resolve().parents[2]


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


# A promotion zone (docs/design.md §2): the index pip may flex past 30° only once its own mcp is past 40°.
# hi is convex, so the region under it is not: the straight line from (mcp 0, pip 30) to
# (mcp 90, pip 110) passes (45, 70), above hi(45) = 38.
PROMOTION = {"joint": "index.pip", "by": "index.mcp", "hi": [[-20, 30], [40, 30], [90, 110]],
             "name": "index.pip<=promotion(index.mcp)"}


@pytest.fixture(scope="session")
def nonconvex_hand():
    data = _plain(load_file(ROOT / "configs" / "hand.yaml"))
    data["couplings"]["list"] = [PROMOTION]
    data.pop("calibration", None)
    return loads_hand(yaml.safe_dump(data, sort_keys=False), "nonconvex-hand.yaml")
