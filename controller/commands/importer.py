"""``handctl import orca MODEL_DIR --out HAND.yaml``: a hand config from another controller's files;
``handctl import lerobot CAL.json --hand HAND --out HAND.calibration.yaml``: a LeRobot calibration
as handctl's (``controller.transmission.lerobot_calibration``, docs/hands.md "LeRobot")."""
from __future__ import annotations

import argparse
import sys
from typing import Any

from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="make a hand config or calibration from another controller's files "
                                      "(ORCA, LeRobot)",
                       description="Write a handctl hand config and its calibration file from another "
                                   "controller's description of a hand, or a calibration from LeRobot's.")
    kinds = p.add_subparsers(dest="source_kind", metavar="KIND", required=True)
    orca = kinds.add_parser("orca", help="an ORCA model directory (orca-core's config.yaml, calibration.yaml)",
                            description="Read config.yaml (and calibration.yaml when present) of an ORCA model "
                                        "directory, such as orca_core/models/v2/orcahand-right/, and write a hand "
                                        "config that commands the same motor positions as ORCA for the same "
                                        "joint angles.")
    orca.add_argument("model_dir", metavar="MODEL_DIR")
    orca.add_argument("--out", metavar="HAND.yaml", required=True, help="the hand config to write (its "
                      "calibration goes beside it as HAND.calibration.yaml)")
    orca.add_argument("--hardware-version", type=int, choices=(20, 21), default=None,
                      help="use the model's joint_to_motor_map_v21 (21) where it has one (default: the v2.0 map, "
                           "as orca-core loads a model offline)")
    orca.add_argument("--force", action="store_true", help="replace HAND.yaml and its calibration if they exist")
    orca.set_defaults(func=run)
    lerobot = kinds.add_parser("lerobot", help="a LeRobot calibration file ({motor: {id, drive_mode, homing_offset, "
                                               "range_min, range_max}})",
                               description="Read a LeRobot calibration (such as ~/.cache/huggingface/lerobot/"
                                           "calibration/robots/hope_jr_hand/ID.json), check it against a hand "
                                           "config whose servos carry LeRobot's names, and write it as handctl's "
                                           "calibration; `handctl export lerobot` gives the same file back.")
    lerobot.add_argument("calibration", metavar="CAL.json")
    lerobot.add_argument("--hand", metavar="HAND.yaml", required=True,
                         help="the hand config it belongs to (configs/hopejr-right.yaml, configs/hopejr-left.yaml)")
    lerobot.add_argument("--out", metavar="HAND.calibration.yaml", required=True, help="the calibration to write")
    lerobot.add_argument("--force", action="store_true", help="replace the output file if it exists")
    lerobot.set_defaults(func=run_lerobot)


def run(args: argparse.Namespace) -> int:
    from controller.hands.orca import import_orca

    for line in import_orca(args.model_dir, args.out, args.hardware_version, args.force):
        print(f"handctl: {line}", file=sys.stderr)
    return 0


def run_lerobot(args: argparse.Namespace) -> int:
    from controller.formats.safe_write import Overwrite, check_destination
    from controller.formats.yamlio import load_file
    from controller.model.hand import load_hand
    from controller.transmission import lerobot_calibration as lc
    from controller.transmission.calibration_file import save_calibration
    from controller.transmission.mapping import TendonMapping

    check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    hand = load_hand(args.hand)
    specs = hand.config.servos
    data = load_file(args.calibration)
    if not lc.is_lerobot(data):
        raise UserError("not a LeRobot calibration; expected {motor: {id, drive_mode, homing_offset, range_min, "
                        "range_max}, ...} as LeRobot writes it", args.calibration)
    lr = lc.parse_lerobot(data, args.calibration)
    warnings = lc.check_against_hand(lr, specs, hand.source)
    cal = lc.to_calibration(lr, [s.id for s in specs], hand.name, falling={s.id for s in specs if s.direction < 0})
    mapping = TendonMapping(specs, cal, hand.channels)          # limits a servo cannot have fail here
    warnings += mapping.range_problems(list(hand.theta_min_deg), list(hand.theta_max_deg))
    for line in warnings:
        print(f"handctl: warning: {line}", file=sys.stderr)
    header = (f"Calibration of {hand.source} ({hand.name}) imported from LeRobot's {args.calibration} by `handctl "
              f"import lerobot`:\nlimits = LeRobot's range_min..range_max, zero = the open end; each servo's "
              f"`lerobot:` keeps its drive_mode\nand homing_offset, so `handctl export lerobot` gives the file back.")
    save_calibration(cal, args.out, comments=_comments(specs), header=header)
    print(f"handctl: wrote {args.out} ({len(cal.servos)} servos from {len(lr.motors)} LeRobot motors)", file=sys.stderr)
    return 0


def _comments(specs: Any) -> dict[int, str]:
    return {s.id: f"{s.channel} ({s.lerobot_name})" for s in specs}
