"""``--robot.trace=FILE``: every observation read and every action given and sent, one JSON line each.

What a recorded dataset is checked against: the dataset's ``observation.state`` rows are the
observations, its ``action`` rows the actions as given (LeRobot records the action it passed to
``send_action``). Images are left out. Lines are written as they come (line-buffered).
"""
from __future__ import annotations

import json
import math
import time
from typing import Any

from .features import as_number


class Trace:
    def __init__(self, path: str) -> None:
        self._fh = open(path, "w", buffering=1, encoding="utf-8")  # noqa: SIM115 (closed by close())

    def observation(self, t: float, obs: dict[str, Any]) -> None:
        values = {k: _json_number(v) for k, v in obs.items() if as_number(v) is not None}
        self._write({"kind": "observation", "at": time.perf_counter(), "t": t, "values": values})

    def action(self, given: dict[str, Any], sent: dict[str, float]) -> None:
        self._write({"kind": "action", "at": time.perf_counter(),
                     "given": {k: _json_number(v) for k, v in given.items()}, "sent": sent})

    def _write(self, row: dict[str, Any]) -> None:
        self._fh.write(json.dumps(row) + "\n")

    def close(self) -> None:
        self._fh.close()


def _json_number(value: Any) -> float | None:
    x = as_number(value)
    return None if x is None or not math.isfinite(x) else x
