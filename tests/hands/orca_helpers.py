"""Rebuild an ORCA model directory from the facts a golden file records (never ORCA's own files)."""
from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "data" / "orca"


def golden(name: str) -> dict:
    return json.loads((GOLDEN / name).read_text(encoding="utf-8"))


def _signed(model: dict) -> dict[str, int]:
    return {j: int(m) for j, m in model["joint_to_motor_map"].items()}


def write_model_dir(path: Path, data: dict, calibrated: bool = True) -> Path:
    """config.yaml (+ calibration.yaml) in ORCA's layout from a golden file's model and calibration."""
    model = data["model"]
    path.mkdir(parents=True, exist_ok=True)
    lines = [f"type: {model['type']}", "motor_ids: [" + ", ".join(map(str, model["motor_ids"])) + "]",
             "joint_ids:"] + [f"  - {j}" for j in model["joint_ids"]]
    lines.append("joint_to_motor_map:")
    lines += [f"  {j}: {m}" for j, m in _signed(model).items()]
    lines.append("joint_roms:")
    lines += [f"  {j}: [{lo}, {hi}]" for j, (lo, hi) in model["joint_roms"].items()]
    (path / "config.yaml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if calibrated:
        cal = data["calibration"]
        out = ["calibrated: true", "motor_limits:"]
        out += [f"  {m}: [{lo!r}, {hi!r}]" for m, (lo, hi) in cal["motor_limits"].items()]
        out.append("joint_to_motor_ratios:")
        out += [f"  {m}: {r!r}" for m, r in cal["joint_to_motor_ratios"].items()]
        if "joint_roms_measured" in cal:   # an encoder hand's calibration (orca-core 0.12.0)
            out.append("joint_roms_measured:")
            out += [f"  {j}: [{lo!r}, {hi!r}]" for j, (lo, hi) in cal["joint_roms_measured"].items()]
            out.append(f"rom_frame: {cal['rom_frame']}")
        (path / "calibration.yaml").write_text("\n".join(out) + "\n", encoding="utf-8")
    return path
