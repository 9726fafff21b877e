"""``handctl plot GESTURE --out FIG.png [--hand HAND]``: the paper-style figure of a motion."""
from __future__ import annotations

import argparse
import sys

from controller.commands._flags import add_force, add_ignore_missing
from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="draw a gesture's spectrum, joint angles and stick fingers to an image",
                       description="Draw the multi-curve spectrum, the joint angles with active-constraint spans, "
                                   "and side views of the fingers at a few instants (needs the [plot] extra).")
    p.add_argument("gesture", metavar="GESTURE", help="gesture or sequence file (YAML)")
    p.add_argument("--out", metavar="FIG.png", required=True, help="image file to write (PNG, SVG, PDF)")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--rate", metavar="HZ", type=float, default=200.0, help="samples per second (default 200)")
    add_ignore_missing(p)
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.commands._validation import print_warnings
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination
    from controller.model.handfile import load_hand_arg
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.motion.plot import check_output_format, plot_motion
    from controller.motion.render import check_rate, render

    check_rate(args.rate)
    check_output_format(args.out)
    check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    hand = load_hand_arg(args.hand)
    motion = load_motion(args.gesture, hand, ignore_missing=args.ignore_missing)
    print_warnings(motion.warnings)
    rendered = render(motion, Pose(hand, motion.given), rate=args.rate)
    try:
        with AtomicFile(args.out, Overwrite.REFUSE, args.force, "--out", binary=True) as out:
            plot_motion(motion, rendered, hand, out.binary, fmt=args.out.rsplit(".", 1)[-1].lower())
    except OSError as err:
        raise UserError(f"cannot write {args.out}: {err.strerror}") from None
    print(f"wrote {args.out}" + (" (replaced the previous file: --force)" if out.replaced else ""), file=sys.stderr)
    return 0
