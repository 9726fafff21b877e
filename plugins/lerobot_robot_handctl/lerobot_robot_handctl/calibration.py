"""``HandctlRobot.calibrate()``: handctl's own calibration, run on the robot's hand and port.

A Feetech hand whose servos carry LeRobot names (HopeJr) is calibrated in one `handctl calibrate`
run, every servo included (the SCS0009 routine: small goal steps to each end, coupled pip+dip
servos too), and stored as LeRobot's own calibration JSON (``{motor: {id, drive_mode,
homing_offset, range_min, range_max}}``, ``controller.transmission.lerobot_calibration``) at
LeRobot's ``<calibration_dir>/<id>.json``. LeRobot's format keeps no open-hand position, which a
tendon servo's mapping needs: handctl's own file of the same run is kept beside it
(``<id>.handctl.yaml``) and used only while its limits are the JSON's (``companion_of``).

Any other hand is stored in handctl's calibration format. ``handctl calibrate`` measures one kind of
Dynamixel servo per run (tendon servos reeled to their flexion stops, 1:1 servos driven to their
hard stops); such a hand that mixes kinds is measured kind by kind and the results merged into one
file; a coupled servo there keeps the hand's entry, and the file's header says so. Every file is
written atomically.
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


def stores_lerobot_json(setup: Any) -> bool:
    """Whether this hand's calibration is stored as LeRobot's JSON: a Feetech hand naming every motor."""
    return setup.bus.protocol == "feetech" and all(getattr(s, "lerobot_name", None) for s in setup.mapping.specs)


def calibrate_to_lerobot(setup: Any, hand_path: str, port: str | None, out_json: Path, companion: Path) -> None:
    """One `handctl calibrate` run on every servo into ``companion`` (handctl's file), then LeRobot's
    JSON of it at ``out_json``; ``RuntimeError`` (one line) if the run fails."""
    from controller.formats import safe_write
    from controller.formats.safe_write import Overwrite
    from controller.transmission.calibration_file import load_calibration
    from controller.transmission.lerobot_calibration import format_lerobot, from_calibration

    _run(hand_path, port, None, companion, companion)
    measured = load_calibration(companion, setup.mapping.ids)
    safe_write.write_text(out_json, format_lerobot(from_calibration(measured, setup.mapping.specs)),
                          Overwrite.REPLACE)


def companion_of(json_path: Path, companion: Path) -> bool:
    """Whether handctl's file ``companion`` is the measurement LeRobot's ``json_path`` was written from
    (every servo's limits the same): then its open-hand zeros and 1:1 ratios apply. A JSON edited or
    re-made by LeRobot's own tools since is used alone."""
    if not (json_path.is_file() and companion.is_file()):
        return False
    from controller.errors import UserError
    from controller.transmission.calibration_file import load_calibration

    try:
        ours, theirs = load_calibration(companion), load_calibration(json_path)
    except UserError:
        return False
    return set(ours.servos) == set(theirs.servos) and all(
        (c.min_ticks, c.max_ticks) == (theirs.servos[sid].min_ticks, theirs.servos[sid].max_ticks)
        for sid, c in ours.servos.items())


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
