"""``handctl plot GESTURE|RECORDING.csv --out FIG.png [--hand HAND]``: the paper-style figure of a motion, or a
recording over time.

A ``.csv``, ``.npz`` or ``.parquet`` file is a recording: the CSV `fit` reads, a `render` or `play --record`
CSV, a `capture` or `teleop --record` one (``t`` and ``<channel>.deg`` columns; others are ignored).
It is drawn as its joint angles over time and, above them, the contraction u each channel needs for
them (the hand model's u of the angles).
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from controller.commands._flags import add_force, add_ignore_missing
from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="draw a gesture's spectrum, joint angles and stick fingers, or a recording, "
                                    "to an image",
                       description="Draw the multi-curve spectrum, the joint angles with active-constraint spans, "
                                   "and side views of the fingers at a few instants; or a recording's joint angles "
                                   "and contractions over time (needs the [plot] extra).")
    p.add_argument("gesture", metavar="GESTURE|RECORDING",
                   help="gesture or sequence file (YAML), or a recording (.csv, .npz, .parquet: t and "
                        "<channel>.deg columns, as render, play --record, capture and fit write and read)")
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
    if args.gesture.lower().endswith(RECORDING_SUFFIXES):
        return _plot_recording(args, hand)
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


RECORDING_SUFFIXES = (".csv", ".npz", ".parquet")


def _plot_recording(args: argparse.Namespace, hand: Any) -> int:
    """A recording's angles (and the u they need) over time."""
    import os

    import numpy as np

    from controller.fit.binary import is_binary_recording, load_binary_recording
    from controller.fit.recording import load_recording
    from controller.formats.safe_write import AtomicFile, Overwrite
    from controller.motion.plot import plot_recording

    load = load_binary_recording if is_binary_recording(args.gesture) else load_recording
    rec = load(args.gesture, tuple(hand.channels))
    kin = hand.kinematics
    rest = kin.theta_deg(np.asarray(hand.u0, dtype=float))          # channels not recorded: at rest
    theta = np.tile(rest, (len(rec.t), 1))
    for c in rec.channels:
        theta[:, hand.channel_index[c]] = rec.theta_deg[c]
    u_all = kin.u_from_theta(theta)
    u = {c: u_all[:, hand.channel_index[c]] for c in rec.channels}
    title = f"{os.path.basename(args.gesture)}: {len(rec.channels)} channel(s), {rec.rows} rows, " \
            f"{float(rec.t[-1] - rec.t[0]):.2f} s"
    try:
        with AtomicFile(args.out, Overwrite.REFUSE, args.force, "--out", binary=True) as out:
            plot_recording(title, rec.t, {c: rec.theta_deg[c] for c in rec.channels}, u, out.binary,
                           fmt=args.out.rsplit(".", 1)[-1].lower())
    except OSError as err:
        raise UserError(f"cannot write {args.out}: {err.strerror}") from None
    print(f"wrote {args.out}" + (" (replaced the previous file: --force)" if out.replaced else "") +
          f": {title}", file=sys.stderr)
    return 0
