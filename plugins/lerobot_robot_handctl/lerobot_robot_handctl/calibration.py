"""``HandctlRobot.calibrate()``: handctl's own calibration, run on the robot's hand and port.

``handctl calibrate`` measures one kind of servo per run (tendon servos reeled to their flexion
stops, 1:1 servos driven to their hard stops); a hand that mixes kinds (HopeJr: 1:1 thumb servos,
tendon flexors, coupled pip+dip servos) is measured kind by kind and the results merged into one
file. A coupled servo's stops are not something handctl can find: it keeps the hand's entry, and the
file's header says so. The file is handctl's calibration format (docs/play.md), written atomically.
"""
from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path
from typing import Any

MEASURED = ("linear", "tendon")       # the servo kinds handctl calibrate measures, one run each


def servo_kinds(setup: Any) -> dict[str, list[int]]:
    """Servo ids by transmission kind (linear, tendon, coupled), in the hand's order."""
    kinds: dict[str, list[int]] = {}
    for spec in setup.mapping.specs:
        kinds.setdefault(spec.transmission.value, []).append(int(spec.id))
    return kinds


def calibrate_hand(setup: Any, hand_path: str, port: str | None, out: Path) -> None:
    """Measure every servo handctl can measure and write ``out``; ``RuntimeError`` (one line) if a run fails."""
    kinds = servo_kinds(setup)
    runs = [(kind, kinds[kind]) for kind in MEASURED if kinds.get(kind)]
    if not runs:
        raise RuntimeError(f"{setup.hand.name}: no servo handctl calibrate can measure (coupled servos only)")
    if len(runs) == 1 and len(runs[0][1]) == len(setup.mapping.ids):
        _run(hand_path, port, None, out, out)
        return
    parts: dict[int, Any] = {}
    temps = []
    try:
        for kind, ids in runs:
            temp = out.with_name(f".{out.name}.{kind}.part.yaml")
            temps.append(temp)
            _run(hand_path, port, ids, temp, out)
            from controller.transmission.calibration_file import load_calibration

            measured = load_calibration(temp)
            parts.update({sid: measured.servos[sid] for sid in ids})
        _merge(setup, parts, kinds.get("coupled", []), out)
    finally:
        for temp in temps:
            with contextlib.suppress(OSError):
                temp.unlink()


def _run(hand_path: str, port: str | None, ids: list[int] | None, dest: Path, out: Path) -> None:
    cmd = [sys.executable, "-m", "controller", "calibrate", "--hand", hand_path, "--out", str(dest)]
    if ids is not None:
        cmd += ["--ids", ",".join(map(str, ids))]
    cmd += ["--port", port] if port is not None else ["--yes"]     # the emulator: nothing real moves
    code = subprocess.run(cmd, check=False).returncode
    if code != 0:
        which = "" if ids is None else f" --ids {','.join(map(str, ids))}"
        what = "its message above says what it wrote" if dest == out else f"{out} was not written"
        raise RuntimeError(f"handctl calibrate{which} exited {code} on {hand_path}; {what}")


def _merge(setup: Any, measured: dict[int, Any], kept: list[int], out: Path) -> None:
    from controller.transmission.calibration_file import Calibration, save_calibration

    servos = dict(setup.calibration.servos)
    servos.update(measured)
    header = (f"Calibration of {setup.hand.source} ({setup.hand.name}), written by LeRobot's handctl robot:\n"
              f"`handctl calibrate` measured servo(s) {', '.join(map(str, sorted(measured)))}, kind by kind.")
    if kept:
        header += (f"\nServo(s) {', '.join(map(str, kept))} are coupled (one servo, two joints): handctl cannot "
                   f"find their stops, so they keep {setup.calibration_file}'s values.")
    channels = {spec.id: spec.channel for spec in setup.mapping.specs}
    save_calibration(Calibration(servos=servos, method="auto", hand=setup.hand.name), out, comments=channels,
                     header=header)
