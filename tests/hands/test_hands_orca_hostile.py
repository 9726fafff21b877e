"""`handctl import orca` on hostile model directories: one line naming the file, exit 1, nothing written.

Every variant starts from a valid ORCA model directory (rebuilt from the golden facts, with a travel
table, a neutral pose and a calibration sequence added) and breaks one thing: a value of the wrong
type, NaN, infinity, a number too large, an empty or reversed range, limits beyond the servo's
ticks or out of step with the joint's range. None may end in a traceback, and none may leave a
hand config or calibration behind (whose limits would then stop bounding the clamp).
"""
from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from orca_helpers import golden

from controller.cli import main

Mutation = Callable[[dict[str, Any], dict[str, Any]], None]
TICK = 2 * math.pi / 4096


def _base() -> tuple[dict[str, Any], dict[str, Any]]:
    data = golden("golden-right.json")
    model, cal = data["model"], data["calibration"]
    joints = list(model["joint_ids"])
    motor_of = {j: abs(int(m)) for j, m in model["joint_to_motor_map"].items()}
    ticks = {int(m): (lo, hi) for m, (lo, hi) in cal["hardstop_ticks"].items()}
    config: dict[str, Any] = {
        "type": model["type"],
        "motor_ids": list(model["motor_ids"]),
        "joint_ids": joints,
        "joint_to_motor_map": {j: int(m) for j, m in model["joint_to_motor_map"].items()},
        "joint_to_motor_map_v21": {"thumb_mcp": -15},
        "joint_roms": {j: list(r) for j, r in model["joint_roms"].items()},
        "joint_motor_travel_v21": {j: (ticks[motor_of[j]][1] - ticks[motor_of[j]][0]) * 360 / 4096 for j in joints},
        "neutral_position": {j: 0.0 for j in joints},
        "calibration_sequence": [{"step": 1, "joints": {"thumb_cmc": "flex"}},
                                 {"step": 2, "joints": {"index_mcp": "flex", "middle_mcp": "flex"}}],
    }
    calibration: dict[str, Any] = {
        "calibrated": True,
        "motor_limits": {int(m): list(p) for m, p in cal["motor_limits"].items()},
        "joint_to_motor_ratios": {int(m): float(r) for m, r in cal["joint_to_motor_ratios"].items()},
    }
    return config, calibration


def _set(path: str, value: Any) -> Mutation:
    """Set ``file.key.sub...`` (file: config or cal) to ``value``."""
    where, *keys = path.split(".")

    def mutate(config: dict[str, Any], cal: dict[str, Any]) -> None:
        node: Any = config if where == "config" else cal
        for key in keys[:-1]:
            node = node[int(key) if isinstance(node, list) or (isinstance(node, dict) and int_keys(node)) else key]
        last: Any = keys[-1]
        if isinstance(node, list) or int_keys(node):
            last = int(last)
        node[last] = value
    return mutate


def int_keys(node: Any) -> bool:
    return isinstance(node, dict) and bool(node) and all(isinstance(k, int) for k in node)


def _drop(path: str) -> Mutation:
    where, *keys = path.split(".")

    def mutate(config: dict[str, Any], cal: dict[str, Any]) -> None:
        node: Any = config if where == "config" else cal
        for key in keys[:-1]:
            node = node[int(key) if int_keys(node) else key]
        last: Any = int(keys[-1]) if int_keys(node) else keys[-1]
        del node[last]
    return mutate


def _limits_x(factor: float) -> Mutation:
    """Every motor's limits and ratio scaled together (still ORCA-consistent): a wider travel."""
    def mutate(config: dict[str, Any], cal: dict[str, Any]) -> None:
        for m in cal["motor_limits"]:
            lo, hi = cal["motor_limits"][m]
            cal["motor_limits"][m] = [lo * factor, hi * factor]
            cal["joint_to_motor_ratios"][m] *= factor
    return mutate


def _inconsistent(config: dict[str, Any], cal: dict[str, Any]) -> None:
    """Limits of ±1000 rad on motor 3 with its measured ratio: the clamp would bound nothing."""
    cal["motor_limits"][3] = [-1000.0, 1000.0]


def _travel_too_long(config: dict[str, Any], cal: dict[str, Any]) -> None:
    """A wrist over 360 degrees at 0.5 rad/deg: ORCA-consistent, but 29 turns between its stops."""
    config["joint_roms"]["wrist"] = [-180, 180]
    cal["motor_limits"][1] = [0.0, 180.0]
    cal["joint_to_motor_ratios"][1] = 0.5


def _span_off_the_rom(config: dict[str, Any], cal: dict[str, Any]) -> None:
    """Motor 3's limits twice as far apart as its ratio over index_mcp's ROM: not ORCA's calibration."""
    lo, hi = cal["motor_limits"][3]
    cal["motor_limits"][3] = [lo, lo + 2 * (hi - lo)]


def _wrist_beyond_ticks(config: dict[str, Any], cal: dict[str, Any]) -> None:
    """The wrist's limits (and ratio, consistently) beyond what its servo's Goal Position takes."""
    lo = 1_100_000 * TICK
    cal["motor_limits"][1] = [lo, lo + 2.7]
    cal["joint_to_motor_ratios"][1] = 2.7 / 100


VARIANTS: dict[str, Mutation | str] = {
    # --- config.yaml as a whole
    "config-not-a-mapping": "config:- just\n- a list\n",
    "config-empty": "config:",
    "config-syntax-error": "config:type: [right\n",
    "config-scalar": "config:42\n",
    # --- type
    "type-number": _set("config.type", 5),
    "type-list": _set("config.type", ["right"]),
    "type-unknown": _set("config.type", "up"),
    # --- joint_ids
    "joint-ids-string": _set("config.joint_ids", "wrist"),
    "joint-ids-number": _set("config.joint_ids", 17),
    "joint-ids-null": _set("config.joint_ids", None),
    "joint-ids-mapping": _set("config.joint_ids", {"wrist": 1}),
    "joint-ids-numbers": _set("config.joint_ids", [1, 2, 3]),
    "joint-ids-empty": _set("config.joint_ids", []),
    "joint-ids-twice": _set("config.joint_ids.1", "wrist"),
    "joint-ids-nested": _set("config.joint_ids.0", ["wrist"]),
    # --- joint_to_motor_map
    "map-list": _set("config.joint_to_motor_map", [1, 2, 3]),
    "map-string": _set("config.joint_to_motor_map", "wrist: 1"),
    "map-float": _set("config.joint_to_motor_map.index_mcp", 3.5),
    "map-string-id": _set("config.joint_to_motor_map.index_mcp", "3"),
    "map-bool": _set("config.joint_to_motor_map.index_mcp", True),
    "map-zero": _set("config.joint_to_motor_map.index_mcp", 0),
    "map-id-too-large": _set("config.joint_to_motor_map.index_mcp", 300),
    "map-id-huge": _set("config.joint_to_motor_map.index_mcp", -10**20),
    "map-v21-list": _set("config.joint_to_motor_map_v21", [15]),
    "map-v21-string-id": _set("config.joint_to_motor_map_v21.thumb_mcp", "x"),
    # --- joint_roms
    "roms-list": _set("config.joint_roms", [[-25, 100]]),
    "rom-inf": _set("config.joint_roms.index_mcp", [-25, math.inf]),
    "rom-minus-inf": _set("config.joint_roms.index_mcp", [-math.inf, 100]),
    "rom-nan": _set("config.joint_roms.index_mcp", [math.nan, 100]),
    "rom-1e308": _set("config.joint_roms.index_mcp", [-25, 1e308]),
    "rom-huge-both": _set("config.joint_roms.index_mcp", [-1e308, 1e308]),
    "rom-string": _set("config.joint_roms.index_mcp", ["a", 100]),
    "rom-fraction-string": _set("config.joint_roms.index_mcp", ["-25", "100"]),
    "rom-bool": _set("config.joint_roms.index_mcp", [False, True]),
    "rom-null": _set("config.joint_roms.index_mcp", [None, 100]),
    "rom-one-number": _set("config.joint_roms.index_mcp", [100]),
    "rom-three-numbers": _set("config.joint_roms.index_mcp", [-25, 50, 100]),
    "rom-scalar": _set("config.joint_roms.index_mcp", 100),
    "rom-text": _set("config.joint_roms.index_mcp", "-25..100"),
    "rom-reversed": _set("config.joint_roms.index_mcp", [100, -25]),
    "rom-empty": _set("config.joint_roms.index_mcp", [10, 10]),
    "rom-beyond-a-turn": _set("config.joint_roms.index_mcp", [-1000, 1000]),
    # --- joint_motor_travel_v21, neutral_position, calibration_sequence
    "travel-list": _set("config.joint_motor_travel_v21", [100]),
    "travel-string": _set("config.joint_motor_travel_v21.index_mcp", "far"),
    "travel-inf": _set("config.joint_motor_travel_v21.index_mcp", math.inf),
    "travel-nan": _set("config.joint_motor_travel_v21.index_mcp", math.nan),
    "travel-negative": _set("config.joint_motor_travel_v21.index_mcp", -140.0),
    "travel-1e308": _set("config.joint_motor_travel_v21.index_mcp", 1e308),
    "travel-bool": _set("config.joint_motor_travel_v21.index_mcp", True),
    "neutral-string": _set("config.neutral_position.index_mcp", "open"),
    "neutral-inf": _set("config.neutral_position.index_mcp", math.inf),
    "neutral-list": _set("config.neutral_position", [0, 0]),
    "sequence-string": _set("config.calibration_sequence", "all"),
    "sequence-step-number": _set("config.calibration_sequence.0", 1),
    "sequence-joints-list": _set("config.calibration_sequence.0.joints", ["thumb_cmc"]),
    "sequence-unknown-joint": _set("config.calibration_sequence.0.joints", {"thumb_knuckle": "flex"}),
    # --- calibration.yaml
    "cal-not-a-mapping": "cal:- 1\n- 2\n",
    "cal-syntax-error": "cal:motor_limits: {1: [0, 1]\n",
    "limits-list": _set("cal.motor_limits", [[0, 1]]),
    "limits-scalar": _set("cal.motor_limits.3", 0.5),
    "limit-inf": _set("cal.motor_limits.3", [0.1, math.inf]),
    "limit-nan": _set("cal.motor_limits.3", [math.nan, 2.5]),
    "limit-string": _set("cal.motor_limits.3", ["low", 2.5]),
    "limit-bool": _set("cal.motor_limits.3", [True, 2.5]),
    "limit-1e308": _set("cal.motor_limits.3", [-1e308, 1e308]),
    "limit-reversed": _set("cal.motor_limits.3", [2.5, 0.1]),
    "limit-empty": _set("cal.motor_limits.3", [0.5, 0.5]),
    "limit-three": _set("cal.motor_limits.3", [0.1, 1.0, 2.5]),
    "limit-motor-key-string": lambda config, cal: cal["motor_limits"].update({"knuckle": [0.1, 2.5]}),
    "limits-pm-1000-rad": _inconsistent,
    "limits-travel-too-wide": _limits_x(300.0),
    "limits-beyond-servo-ticks": _wrist_beyond_ticks,
    "limits-29-turns": _travel_too_long,
    "limits-not-the-roms-span": _span_off_the_rom,
    "limits-missing-motor": _drop("cal.motor_limits.3"),
    "ratios-list": _set("cal.joint_to_motor_ratios", [0.02]),
    "ratio-inf": _set("cal.joint_to_motor_ratios.3", math.inf),
    "ratio-nan": _set("cal.joint_to_motor_ratios.3", math.nan),
    "ratio-string": _set("cal.joint_to_motor_ratios.3", "0.02"),
    "ratio-bool": _set("cal.joint_to_motor_ratios.3", True),
    "ratio-negative": _set("cal.joint_to_motor_ratios.3", -0.0194),
    "ratio-1e308": _set("cal.joint_to_motor_ratios.3", 1e308),
    "ratio-missing": _drop("cal.joint_to_motor_ratios.3"),
}


def _write(model_dir: Path, variant: Mutation | str) -> None:
    config, cal = _base()
    config, cal = copy.deepcopy(config), copy.deepcopy(cal)
    raw: dict[str, str] = {}
    if isinstance(variant, str):
        which, _, text = variant.partition(":")
        raw[which] = text
    else:
        variant(config, cal)
    model_dir.mkdir(parents=True)
    (model_dir / "config.yaml").write_text(raw.get("config", yaml.safe_dump(config, sort_keys=False)),
                                           encoding="utf-8")
    (model_dir / "calibration.yaml").write_text(raw.get("cal", yaml.safe_dump(cal, sort_keys=False)),
                                                encoding="utf-8")


def _import(tmp_path: Path, variant: Mutation | str, *flags: str) -> tuple[int, Path]:
    model_dir = tmp_path / "orcahand-right"
    _write(model_dir, variant)
    out = tmp_path / "out" / "hand.yaml"
    out.parent.mkdir()
    return main(["import", "orca", str(model_dir), "--out", str(out), *flags]), out


def test_the_base_model_imports(tmp_path: Path) -> None:
    """Every variant breaks a model that imports cleanly (so each refusal is the variant's)."""
    rc, out = _import(tmp_path, lambda config, cal: None, "--hardware-version", "21")
    assert rc == 0 and out.is_file() and out.with_name("hand.calibration.yaml").is_file()


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_a_hostile_model_is_one_line_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        name: str) -> None:
    rc, out = _import(tmp_path, VARIANTS[name], "--hardware-version", "21")
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 1, (name, err)
    assert len(lines) == 1 and "Traceback" not in err, (name, err)
    assert lines[0].startswith(str(tmp_path / "orcahand-right")), (name, lines[0])   # names the file
    assert list(out.parent.iterdir()) == [], (name, list(out.parent.iterdir()))


def test_hostile_travel_without_calibration_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without calibration.yaml the limits come from the travel table: a travel of 1e308 degrees
    must not become a nominal calibration that bounds nothing."""
    model_dir = tmp_path / "orcahand-right"
    _write(model_dir, _set("config.joint_motor_travel_v21.index_mcp", 1e6))
    (model_dir / "calibration.yaml").unlink()
    out = tmp_path / "out" / "hand.yaml"
    out.parent.mkdir()
    assert main(["import", "orca", str(model_dir), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "travel" in err, err
    assert list(out.parent.iterdir()) == []
