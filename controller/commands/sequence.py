"""``handctl sequence "one two three" [--hold S] [--hand HAND] [--out FILE.yaml] [--render FILE.csv]``.

Chains library gestures by name: each is reached by a planned transition (minimum-jerk by default,
timed by the hand's max joint speeds, feasible at every instant) and held. Prints the timeline; with
``--out`` writes it as a sequence file (which ``render``, ``plot``, ``play`` and ``validate`` take like
a gesture), with ``--render`` writes the render CSV. ``--list`` shows the library.
"""
from __future__ import annotations

import argparse
import math
import os

from controller.commands._flags import add_force, add_ignore_missing
from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    from controller.motion.transitions import DEFAULT_SHAPE, DEFAULT_SPEED, SHAPES

    p = sub.add_parser("sequence", help="chain library gestures by name with smooth, feasible transitions",
                       description="Chain gestures from the library by name (e.g. \"one two three\" or asl/b): each "
                                   "is reached by a transition planned in joint space (timed by the hand's max "
                                   "joint speeds, feasible at every instant) and held.")
    p.add_argument("names", nargs="*", metavar="NAMES", help="gesture names (or .yaml paths), space or comma separated")
    p.add_argument("--hold", metavar="S", type=float, default=1.0, help="hold each gesture this long (default 1 s)")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--shape", choices=SHAPES, default=DEFAULT_SHAPE, help=f"transition shape (default {DEFAULT_SHAPE})")
    p.add_argument("--speed", metavar="F", type=float, default=DEFAULT_SPEED,
                   help=f"transition peak speed as a fraction of each joint's max speed (default {DEFAULT_SPEED:g})")
    p.add_argument("--end", choices=("stay", "open"), default="stay", help="end on the last gesture or open the hand")
    p.add_argument("--library", metavar="DIR", help="gesture library directory (default: the project's gestures/)")
    p.add_argument("--out", metavar="FILE.yaml", help="write the sequence file")
    p.add_argument("--render", metavar="FILE.csv", help="write the render CSV (t, <channel>.u, <channel>.deg)")
    p.add_argument("--rate", metavar="HZ", type=float, default=100.0, help="render rate for --render (default 100)")
    p.add_argument("--list", action="store_true", help="list the gesture library and exit")
    add_ignore_missing(p)
    add_force(p)
    p.set_defaults(func=run)


def _list_library(library: str | None) -> int:
    from controller.formats.yamlio import load_file
    from controller.motion import library as gesture_library

    lib = library or gesture_library.default_library()
    rows = []
    for name, path in gesture_library.library_files(lib):
        try:
            data = load_file(path)
        except UserError as err:
            rows.append((name, f"(unreadable: {err})"))
            continue
        description = data.get("description", "") if isinstance(data, dict) else ""
        rows.append((name, str(description)))
    width = max((len(n) for n, _ in rows), default=4)
    print(f"gesture library {lib} ({len(rows)} files):")
    for name, description in rows:
        print(f"  {name:<{width}}  {description}")
    return 0


def run(args: argparse.Namespace) -> int:
    from controller.commands._validation import print_warnings
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination, write_text
    from controller.model.handfile import load_hand_arg
    from controller.motion.gesture import ignoring_missing
    from controller.motion.sequence import sequence_from_names, sequence_yaml, split_names
    from controller.motion.transitions import TimeScaling, TransitionSettings

    if args.library and not os.path.isdir(args.library):
        raise UserError(f"--library {args.library} is not a directory")
    if args.list:
        return _list_library(args.library)
    names = split_names(args.names)
    if not names:
        raise UserError("no gesture names given (e.g. handctl sequence \"one two three\"; --list shows the library)")
    if not (math.isfinite(args.speed) and 0.0 < args.speed <= 1.0):
        raise UserError(f"--speed must be a fraction of the max joint speed in (0, 1], got {args.speed:g}")
    if not math.isfinite(args.hold) or args.hold < 0.0:
        raise UserError(f"--hold must be a number of seconds >= 0, got {args.hold:g}")
    settings = TransitionSettings(TimeScaling(args.shape), args.speed)
    if args.out:
        check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    if args.render:
        check_destination(args.render, Overwrite.REFUSE, args.force, "--render")
    hand = load_hand_arg(args.hand)
    library = os.path.abspath(args.library) if args.library else None
    with ignoring_missing(args.ignore_missing):
        motion = sequence_from_names(names, hand, hold=args.hold, transition=settings, library=library, end=args.end)

    print_warnings(motion.warnings)
    print(f"sequence {motion.name}: {len(names)} gesture(s), {motion.duration:.2f} s")
    for start, duration, kind, label in motion.timeline():
        print(f"  {start:7.2f} s  {kind:<10} {label:<24} {duration:6.2f} s")
    if args.out:
        command = "handctl sequence " + " ".join(names) + f" --hold {args.hold:g}"
        text = sequence_yaml(names, args.hold, settings, end=args.end,
                             library=os.path.relpath(library, os.path.dirname(os.path.abspath(args.out)))
                             if library else None, command=command)
        if write_text(args.out, text, Overwrite.REFUSE, args.force, "--out"):
            print(f"wrote {args.out} (replaced the previous file: --force)")
        else:
            print(f"wrote {args.out}")
    if args.render:
        from controller.model.pose import Pose
        from controller.motion.render import check_rate, render, write_csv

        check_rate(args.rate)
        rendered = render(motion, Pose(hand, motion.given), rate=args.rate)
        try:
            with AtomicFile(args.render, Overwrite.REFUSE, args.force, "--render") as out:
                write_csv(rendered, out.text)
        except OSError as err:
            raise UserError(f"cannot write {args.render}: {err.strerror}") from None
        replaced = " (replaced the previous file: --force)" if out.replaced else ""
        print(f"wrote {args.render}{replaced}: {len(rendered.t)} rows at {args.rate:g} Hz")
    return 0
