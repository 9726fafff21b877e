"""``handctl export mjcf [--hand HAND] [--side left|right] [--object SPEC]... --out FILE.xml [--force]`` and
``handctl export lerobot --hand HAND [--calibration C] --out CAL.json [--force]``.

``lerobot``: the hand's calibration as LeRobot's file (``controller.transmission.lerobot_calibration``):
every servo by its LeRobot name, its limits as the range, drive_mode and homing_offset as an imported
file gave them (else from the config's direction, offset 0), written as LeRobot writes it.

``mjcf``:
Writes the hand as a MuJoCo model (MJCF): bodies from the finger geometry, hinge joints with the
config's ranges, one fixed tendon per servo with the config's moment arms, one actuator per servo
with its calibrated excursion range and stall force, the plant's joint springs, each joint damped
to its configured max speed, collision geoms (docs/physics.md; ``controller.physics.mjcf``). Needs
no MuJoCo to write; with the [sim] extra installed the file is loaded once to prove it compiles
without warnings.
"""
from __future__ import annotations

import argparse
import sys

from controller.commands._flags import add_force
from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export the hand as a MuJoCo model (MJCF) or its calibration as LeRobot's",
                       description="Write the hand config as an MJCF file for MuJoCo: bodies, joints, fixed "
                                   "tendons, one actuator per servo (docs/physics.md); or (lerobot) its "
                                   "calibration as a LeRobot calibration file (docs/hands.md).")
    p.add_argument("format", choices=("mjcf", "lerobot"), help="output format")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--calibration", metavar="FILE", help="calibration file (default: the one the hand names)")
    p.add_argument("--side", choices=("right", "left"), help="which hand (default: the config's side, else right)")
    p.add_argument("--gravity", action="store_true",
                   help="turn gravity on (the quasi-static plant and the default model have none)")
    p.add_argument("--object", metavar="SPEC", action="append", default=[],
                   help="an object fixed in the scene, e.g. cylinder:radius=0.03,height=0.12,pos=0,-0.04,0.12")
    p.add_argument("--out", metavar="FILE.xml", required=True, help="where to write the model")
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.format == "lerobot":
        return _lerobot(args)
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination
    from controller.physics.mjcf import check_loads, export_mjcf, hand_side, parse_objects
    from controller.play.config import load_play_setup

    check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    objects = parse_objects(args.object)
    setup = load_play_setup(args.hand, args.calibration)
    xml, desc = export_mjcf(setup, hand_side(setup, args.side), args.gravity, objects)
    checked = check_loads(xml)
    try:
        with AtomicFile(args.out, Overwrite.REFUSE, args.force, "--out") as out:
            out.text.write(xml)
    except OSError as err:
        raise UserError(f"cannot write {args.out}: {err.strerror}") from None
    print(f"wrote {args.out}: {desc.side.value} hand, {len(desc.joints())} joints, {len(desc.servos)} tendons and "
          f"actuators{', ' + str(len(objects)) + ' objects' if objects else ''}"
          f"{'; loads in MuJoCo ' + checked if checked else ''}", file=sys.stderr)
    return 0


def _lerobot(args: argparse.Namespace) -> int:
    from controller.formats.safe_write import Overwrite, check_destination, write_text
    from controller.play.config import load_play_setup
    from controller.transmission.lerobot_calibration import format_lerobot, from_calibration

    for flag, value in (("--side", args.side), ("--gravity", args.gravity), ("--object", args.object)):
        if value:
            raise UserError(f"{flag} is for export mjcf; a LeRobot calibration has no scene")
    check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    setup = load_play_setup(args.hand, args.calibration)
    lr = from_calibration(setup.calibration, setup.specs)
    try:
        write_text(args.out, format_lerobot(lr), Overwrite.REFUSE, args.force, "--out")
    except OSError as err:
        raise UserError(f"cannot write {args.out}: {err.strerror}") from None
    print(f"wrote {args.out}: LeRobot calibration of {setup.hand.name}, {len(lr.motors)} motors from "
          f"{setup.calibration_file}", file=sys.stderr)
    return 0

