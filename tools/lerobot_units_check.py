"""Check handctl's LeRobot unit against LeRobot's own code and print the table.

For every named motor of a hand (default configs/hopejr-right.yaml with the HopeJr owner's file
tests/data/lerobot/hopejr_right.json) and every LeRobot norm mode, a grid of normalised values is
turned into ticks twice: by ``controller.transmission.lerobot_units`` here, and by LeRobot's
``FeetechMotorsBus._unnormalize`` in a Python that has LeRobot (its own venv: LeRobot needs torch,
which handctl does not); and a grid of ticks back into values (``_normalize``). Exit 0 when every
tick agrees within ``TOLERANCE_TICKS`` and every value within ``TOLERANCE_VALUE``, 1 otherwise, 2
when no LeRobot can be found.

    .venv/bin/python tools/lerobot_units_check.py --lerobot-python /path/to/lerobot-venv/bin/python

The LeRobot Python is ``--lerobot-python``, else ``$HANDCTL_LEROBOT_PYTHON``, else this interpreter
if it can import LeRobot. LeRobot's bus is built without opening its port (``/dev/null``).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.play.config import load_play_setup  # noqa: E402
from controller.transmission.lerobot_units import LeRobotUnits, MotorUnit, NormMode  # noqa: E402

TOLERANCE_TICKS = 1          # the contract (issue 24): LeRobot's ticks ±1
TOLERANCE_VALUE = 1e-9       # the same float formula on both sides
VALUES = {
    NormMode.RANGE_0_100: (-12.5, 0.0, 0.4, 12.3, 20.0, 33.333, 50.0, 66.7, 87.5, 99.99, 100.0, 130.0),
    NormMode.RANGE_M100_100: (-150.0, -100.0, -62.5, -0.01, 0.0, 12.3, 50.0, 99.9, 100.0, 101.0),
    NormMode.DEGREES: (-90.0, -12.3, 0.0, 0.5, 45.0, 91.7),
}
LEROBOT_MODEL = {"SCS0009": "scs0009", "STS3215": "sts3215"}

# Runs in LeRobot's Python: reads the motors and values (JSON, stdin), prints LeRobot's ticks and values.
LEROBOT_SIDE = r"""
import json, sys
from lerobot.motors import Motor, MotorCalibration, MotorNormMode
from lerobot.motors.feetech import FeetechMotorsBus
job = json.load(sys.stdin)
out = {}
for mode, values in job["values"].items():
    motors = {m["name"]: Motor(m["id"], m["model"], MotorNormMode(mode)) for m in job["motors"]}
    cal = {m["name"]: MotorCalibration(m["id"], m["drive_mode"], 0, m["range_min"], m["range_max"])
           for m in job["motors"]}
    bus = FeetechMotorsBus("/dev/null", motors, cal, protocol_version=job["protocol_version"])
    ticks = {m["name"]: [bus._unnormalize({m["id"]: v})[m["id"]] for v in values] for m in job["motors"]}
    back = {m["name"]: [bus._normalize({m["id"]: t})[m["id"]] for t in m["ticks"]] for m in job["motors"]}
    out[mode] = {"ticks": ticks, "values": back}
import lerobot
json.dump({"version": getattr(lerobot, "__version__", "?"), "modes": out}, sys.stdout)
"""


def lerobot_python(given: str | None) -> str | None:
    """The interpreter that has LeRobot, or None."""
    for candidate in (given, os.environ.get("HANDCTL_LEROBOT_PYTHON")):
        if candidate:
            return candidate
    try:
        import lerobot  # noqa: F401
    except ImportError:
        return None
    return sys.executable


def tick_grid(unit: MotorUnit) -> list[int]:
    lo, hi = unit.range_min, unit.range_max
    return [lo - 40, lo, lo + 1, (lo + hi) // 2, hi - 1, hi, hi + 40]


def run(hand: str, calibration: str | None, python: str) -> tuple[list[tuple], str]:
    """Rows (mode, motor, drive, what, input, LeRobot, handctl, diff) and LeRobot's version."""
    setup = load_play_setup(hand, calibration)
    units = LeRobotUnits.for_mapping(setup.mapping)
    models = {s.id: s.model for s in setup.specs}
    protocol = 1 if any(models[u.servo_id] == "SCS0009" for u in units.motors.values()) else 0
    job = {"protocol_version": protocol, "values": {m.value: list(v) for m, v in VALUES.items()},
           "motors": [{"name": u.name, "id": u.servo_id, "model": LEROBOT_MODEL.get(models[u.servo_id], "sts3215"),
                       "drive_mode": u.drive_mode, "range_min": u.range_min, "range_max": u.range_max,
                       "ticks": tick_grid(u)} for u in units.motors.values()]}
    done = subprocess.run([python, "-c", LEROBOT_SIDE], input=json.dumps(job), capture_output=True, text=True,
                          timeout=600, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"LeRobot's side failed ({python}): {done.stderr.strip().splitlines()[-1:]}")
    theirs = json.loads(done.stdout)
    rows = []
    for mode, values in VALUES.items():
        got = theirs["modes"][mode.value]
        for unit in units.motors.values():
            mine = dataclasses.replace(unit, norm=mode)
            for v, t in zip(values, got["ticks"][unit.name], strict=True):
                ours = mine.ticks(v)
                rows.append((mode.value, unit.name, unit.drive_mode, "value→ticks", v, t, ours, ours - t))
            for t, v in zip(tick_grid(unit), got["values"][unit.name], strict=True):
                ours_v = mine.value(t)
                rows.append((mode.value, unit.name, unit.drive_mode, "ticks→value", t, v, ours_v, ours_v - v))
    return rows, str(theirs["version"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hand", default=str(ROOT / "configs" / "hopejr-right.yaml"))
    p.add_argument("--calibration", default=str(ROOT / "tests" / "data" / "lerobot" / "hopejr_right.json"))
    p.add_argument("--lerobot-python", default=None, help="a Python that can import lerobot")
    args = p.parse_args(argv)
    python = lerobot_python(args.lerobot_python)
    if python is None:
        print("lerobot_units_check: no LeRobot: give --lerobot-python or $HANDCTL_LEROBOT_PYTHON", file=sys.stderr)
        return 2
    rows, version = run(args.hand, args.calibration, python)
    print(f"LeRobot {version} ({python}) against handctl, {args.hand} with {args.calibration}")
    print(f"{'mode':<15} {'motor':<21} {'drive':>5} {'check':<12} {'input':>9} {'LeRobot':>12} {'handctl':>12} {'diff':>9}")
    worst_ticks = worst_value = 0.0
    for mode, name, drive, what, x, theirs, ours, diff in rows:
        print(f"{mode:<15} {name:<21} {drive:>5} {what:<12} {x:>9g} {theirs:>12.6g} {ours:>12.6g} {diff:>9.3g}")
        if what == "value→ticks":
            worst_ticks = max(worst_ticks, abs(diff))
        else:
            worst_value = max(worst_value, abs(diff))
    ok = worst_ticks <= TOLERANCE_TICKS and worst_value <= TOLERANCE_VALUE
    print(f"{len(rows)} checks; largest difference {worst_ticks:g} ticks (allowed {TOLERANCE_TICKS}), "
          f"{worst_value:.3g} in values (allowed {TOLERANCE_VALUE:g}): {'ok' if ok else 'MISMATCH'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
