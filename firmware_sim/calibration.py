"""A calibration file as the emulator needs it: each servo's open-hand ticks and limits.

Two formats, told apart by their content: handctl's (``servos: {id: {zero_ticks, min_ticks,
max_ticks, ratio_rad_per_deg}}``, YAML) and LeRobot's (``{motor: {id, drive_mode, homing_offset,
range_min, range_max}}``, JSON). A LeRobot entry's open hand is the end of its range that LeRobot's
normalised value 0 stands for: ``range_min``, or ``range_max`` when ``drive_mode`` is 1 (the same
reading as the controller's, docs/hands.md "LeRobot"). Read with the emulator's own YAML reader
(JSON is YAML), never through ``controller``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from firmware_sim.yamlfile import SimConfigError, line_of, load_yaml

Entry = dict[str, float]
HANDCTL_KEYS = ("zero_ticks", "min_ticks", "max_ticks", "ratio_rad_per_deg")
LEROBOT_KEYS = ("id", "drive_mode", "homing_offset", "range_min", "range_max")


def is_lerobot(data: Any) -> bool:
    """Whether a loaded document is a LeRobot calibration (every value a motor's entry)."""
    return (isinstance(data, dict) and bool(data) and "servos" not in data
            and all(isinstance(v, dict) and "range_min" in v and "range_max" in v for v in data.values()))


def _number(spec: Any, key: str, source: str, what: str) -> float:
    value = spec.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SimConfigError(f"{what}: `{key}` is {value!r}, expected a number", source,
                             line_of(spec, key) or getattr(spec, "line", None))
    return float(value)


def _lerobot(data: dict, source: str) -> dict[int, Entry]:
    out: dict[int, Entry] = {}
    for motor, spec in data.items():
        what = f"LeRobot motor {motor}"
        values = {k: _number(spec, k, source, what) for k in LEROBOT_KEYS}
        sid = int(values["id"])
        if sid in out:
            raise SimConfigError(f"{what}: id {sid} is used twice", source, line_of(spec, "id"))
        lo, hi = values["range_min"], values["range_max"]
        out[sid] = {"zero_ticks": hi if values["drive_mode"] else lo, "min_ticks": lo, "max_ticks": hi}
    return out


def _handctl(data: Any, source: str) -> dict[int, Entry]:
    servos = data.get("servos") if isinstance(data, dict) else None
    out: dict[int, Entry] = {}
    if isinstance(servos, dict):
        for sid, spec in servos.items():
            if isinstance(spec, dict) and "zero_ticks" in spec:
                out[int(sid)] = {k: _number(spec, k, source, f"calibration servo {sid}")
                                 for k in HANDCTL_KEYS if k in spec}
    return out


def read_calibration(path: str | Path) -> dict[int, Entry]:
    """Servo id → ``zero_ticks``, ``min_ticks``, ``max_ticks`` (and ``ratio_rad_per_deg``)."""
    source = str(path)
    data = load_yaml(path)
    return _lerobot(data, source) if is_lerobot(data) else _handctl(data, source)
