"""``handctl validate FILE...``: check gestures, sequences, hand configs, rehab sessions and profiles."""
from __future__ import annotations

import argparse

from controller.commands._flags import add_ignore_missing
from controller.errors import EXIT_INVALID, EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check gesture, sequence, hand, session and profile files",
                       description="Check each file (its kind is found from its content). Every problem is "
                                   "printed as FILE:LINE: message; exit 0 if all files are valid, 1 otherwise.")
    p.add_argument("files", metavar="FILE", nargs="+", help="files to check")
    p.add_argument("--hand", metavar="HAND", help="hand config for gestures and sequences "
                                                  "(default: configs/hand.yaml)")
    p.add_argument("--profile", metavar="PROFILE", action="append", default=[],
                   help="rehab profile to check session scripts against (repeatable; profiles given as FILE "
                        "are paired with the sessions too)")
    p.add_argument("-q", "--quiet", action="store_true", help="print problems only (no warnings, no ok lines)")
    add_ignore_missing(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.commands._validation import print_warnings, validate_paths
    from controller.motion.gesture import ignoring_missing

    with ignoring_missing(args.ignore_missing):
        reports = validate_paths(args.files, args.hand, args.profile)
    for report in reports:
        for problem in report.problems:
            print(problem)
        if not args.quiet:
            print_warnings(report.warnings, stream="stdout")
            if report.ok:
                print(f"{report.path}: ok ({report.kind})")
    return EXIT_OK if all(r.ok for r in reports) else EXIT_INVALID
