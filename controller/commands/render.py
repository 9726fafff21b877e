"""``handctl render GESTURE [--hand HAND] [--rate HZ] [--out FILE.csv|.npz|.parquet] [--video FILE.mp4|.gif]``:
the motion as a CSV (or the same columns as .npz or .parquet, by the suffix), offline; or as a video of
the hand (docs/physics.md)."""
from __future__ import annotations

import argparse
import sys

from controller.commands._flags import add_force, add_ignore_missing
from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("render", help="render a gesture or sequence to CSV (u and joint angles over time)",
                       description="Sample a gesture or sequence through the hand model (kinematics, dip rule, "
                                   "constraints) and write t, <channel>.u, <channel>.deg for every channel.")
    p.add_argument("gesture", metavar="GESTURE", help="gesture or sequence file (YAML)")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--rate", metavar="HZ", type=float, default=100.0, help="samples per second (default 100)")
    p.add_argument("--out", metavar="FILE.csv|.npz|.parquet",
                   help="write here instead of standard output (CSV); .npz or .parquet: the same columns, "
                        "unrounded, in numpy's or Parquet's format (.parquet needs the [parquet] extra)")
    add_ignore_missing(p)
    add_force(p)
    p.add_argument("--video", metavar="FILE.mp4|.gif",
                   help="draw the hand instead, offscreen, into a video (the [video] extra; --rate is its fps)")
    p.add_argument("--size", metavar="WxH", default="640x480", help="with --video: frame size (default 640x480)")
    p.add_argument("--renderer", choices=("auto", "mujoco", "matplotlib"), default="auto",
                   help="with --video: MuJoCo offscreen (EGL/OSMesa), matplotlib 3-D, or auto (MuJoCo if it can)")
    p.add_argument("--side", choices=("right", "left"), help="with --video: which hand (default: the config's)")
    p.add_argument("--object", metavar="SPEC", action="append", default=[],
                   help="with --video: an object in the scene, e.g. cylinder:radius=0.02,height=0.1,pos=0,-0.035,0.115")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.commands._validation import print_warnings
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination
    from controller.formats.tables import TableFormat, table_format
    from controller.model.handfile import load_hand_arg
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.motion.render import check_rate, render, write_csv, write_output

    check_rate(args.rate)
    if args.video:
        return _video(args)
    fmt = TableFormat.CSV
    if args.out:
        fmt = table_format(args.out, "--out")
        check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    hand = load_hand_arg(args.hand)
    motion = load_motion(args.gesture, hand, ignore_missing=args.ignore_missing)
    print_warnings(motion.warnings)
    rendered = render(motion, Pose(hand, motion.given), rate=args.rate)
    if args.out:
        try:
            with AtomicFile(args.out, Overwrite.REFUSE, args.force, "--out", binary=True) as out:
                write_output(rendered, out.binary, fmt)
        except OSError as err:
            raise UserError(f"cannot write {args.out}: {err.strerror}") from None
        replaced = " (replaced the previous file: --force)" if out.replaced else ""
        print(f"wrote {args.out}{replaced}: {len(rendered.t)} rows, {rendered.t[-1]:g} s at {args.rate:g} Hz",
              file=sys.stderr)
    else:
        write_csv(rendered, sys.stdout)
    return 0


def _video(args: argparse.Namespace) -> int:
    import os
    import tempfile

    from controller.commands._progress import Stage
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination
    from controller.model.handfile import load_hand_arg
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.motion.render import render
    from controller.physics.mjcf import Side, describe_hand, hand_channels, parse_objects
    from controller.physics.video import Renderer, choose_gl, frames, write_video

    suffix = os.path.splitext(args.video)[1].lower()
    if suffix not in (".mp4", ".gif"):
        raise UserError(f"--video {args.video}: expected a .mp4 or .gif file name")
    if args.out:
        raise UserError("--video and --out: give one (a video or the CSV)")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {args.size!r}: expected WxH, e.g. 640x480") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096) or width % 2 or height % 2:
        raise UserError(f"--size {args.size}: width and height must be even, 16..4096")
    if args.rate > 120:
        raise UserError(f"--rate {args.rate:g}: a video's frame rate must be at most 120")
    check_destination(args.video, Overwrite.REFUSE, args.force, "--video")
    objects = parse_objects(args.object)
    renderer = Renderer(args.renderer)
    choose_gl()
    from controller.physics.scene import HandScene

    hand = load_hand_arg(args.hand)
    motion = load_motion(args.gesture, hand, ignore_missing=getattr(args, "ignore_missing", False))
    rendered = render(motion, Pose(hand, motion.given), rate=args.rate)
    side = Side(args.side) if args.side else Side(getattr(getattr(hand, "side", None), "value", "right"))
    scene = HandScene(describe_hand(hand, (), side), hand_channels(hand), objects, what="render --video",
                      extra="video")
    what, images = frames(scene, rendered.theta.tolist(), width, height, renderer)
    with tempfile.TemporaryDirectory() as tmp:
        temp = os.path.join(tmp, "video" + suffix)
        with Stage(f"drawing {os.path.basename(args.video)} with {what}", total=len(rendered.t), unit="frame") as stage:
            count = write_video(temp, stage.wrap(images), args.rate)
        try:
            with AtomicFile(args.video, Overwrite.REFUSE, args.force, "--video", binary=True) as out, open(temp, "rb") as src:
                out.binary.write(src.read())
        except OSError as err:
            raise UserError(f"cannot write {args.video}: {err.strerror}") from None
    print(f"wrote {args.video}: {count} frames, {width}x{height} at {args.rate:g} fps, drawn by {what}",
          file=sys.stderr)
    return 0
