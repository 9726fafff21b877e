"""`handctl session SCRIPT --profile PROFILE`: run a rehab exercise session on a hand.

Without ``--port`` it runs on the built-in emulator. ``--check`` only loads, validates and plans
(prints what the profile limits and how long it takes). ``--resume LOG`` continues an interrupted
session where it stopped. Exit codes: 0 done (or stopped by 'q'), 1 bad input, 3 a bus or servo
fault stopped the hand safely (or the port vanished), 130/143/129/131 SIGINT/SIGTERM/SIGHUP/SIGQUIT
(after the ramp to rest; the log's ``session_end`` names the ending).
"""
from __future__ import annotations

import argparse
from typing import Any

from controller.commands._flags import add_ignore_missing, add_view_flags
from controller.errors import UserError

DESCRIPTION = """\
Run a scripted exercise session (sessions/*.yaml) for a patient profile (profiles/*.yaml): reps,
sets, holds, rests, warm-up and progression inside the profile's ROM and speed limits, with
reverse-on-load (anti-spasm) and a log of every rep. Without --port the built-in emulator runs it."""

EPILOG = """\
keys: p (or space) pause/resume, s skip the block, q stop (ramp to rest); Ctrl-C, SIGTERM, SIGHUP
(terminal closed) and SIGQUIT stop too, after the same ramp
signals: SIGUSR1 pause/resume, SIGUSR2 skip the block
examples:
  handctl session sessions/tendon-gliding.yaml --profile profiles/healthy.yaml
  handctl session sessions/cpm-fist.yaml --profile profiles/post-surgery.yaml --check
  handctl session sessions/cpm-fist.yaml --profile profiles/post-surgery.yaml --port /dev/ttyUSB0 --log logs/
  handctl session --resume logs/cpm-fist-20260101-100000.jsonl
  handctl report logs/cpm-fist-20260101-100000.jsonl --out report/
exit codes: 0 done or stopped, 1 bad input, 2 usage, 3 bus/servo fault or vanished port, 130 Ctrl-C,
143 SIGTERM, 129 SIGHUP, 131 SIGQUIT"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("session", help="run a rehab exercise session for a patient profile",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("script", metavar="SCRIPT", nargs="?", help="session script (YAML); optional with --resume")
    p.add_argument("--profile", metavar="PROFILE", help="patient profile (YAML); optional with --resume")
    p.add_argument("--port", help="serial port of the servo bus (default: the built-in emulator)")
    p.add_argument("--protocol", choices=("dynamixel", "feetech"), help="servo protocol (default: the hand's bus)")
    p.add_argument("--baud", type=int, help="baud rate (default: the hand's bus)")
    p.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--calibration", help="calibration file (default: the one the hand config names)")
    p.add_argument("--log", metavar="DIR", default="logs", help="folder for the session log (default: logs)")
    p.add_argument("--resume", metavar="LOG", help="continue the interrupted session of this log")
    p.add_argument("--speed", type=float,
                   help="time scale for trying a session out (2 = holds and rests halved, moves twice as fast, "
                        "never beyond the profile's max speed); default 1")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: the hand's bus.rate_hz)")
    p.add_argument("--check", action="store_true", help="validate and plan only: print the limits and the plan")
    p.add_argument("--no-keys", action="store_true", help="do not read keys from the terminal")
    p.add_argument("--bench", action="store_true",
                   help="servos on a bench, not strung with tendons: turn the slack (broken tendon) check off")
    p.add_argument("--sim-faults", metavar="SPEC",
                   help="built-in emulator only: inject faults, e.g. 'spasm:joint=index.pip,from=40,to=70,gain=20'")
    add_ignore_missing(p)
    add_view_flags(p)
    p.set_defaults(func=run)


def _view_opener(args: argparse.Namespace) -> Any:
    """``--view``: how the session opens its live view once the hand is loaded (None without it)."""
    if not args.view:
        return None
    from controller.commands._flags import open_live_view

    return lambda setup, title: open_live_view(args, setup, title)


def run(args: argparse.Namespace) -> int:
    from controller.commands.play import check_speed

    check_speed(args.speed)
    if args.rate is not None and not 0 < args.rate <= 10_000:
        raise UserError(f"--rate must be in (0, 10000] Hz, got {args.rate:g}")
    if args.baud is not None and args.baud <= 0:
        raise UserError(f"--baud must be > 0, got {args.baud}")
    from controller.rehab.runner import SessionOptions, run_session

    opts = SessionOptions(script=args.script, profile=args.profile, port=args.port, protocol=args.protocol,
                          baud=args.baud, hand=args.hand, calibration=args.calibration, log_dir=args.log,
                          resume=args.resume, speed=args.speed, rate=args.rate, check=args.check,
                          sim_faults=args.sim_faults, keys=not args.no_keys, bench=args.bench,
                          view=_view_opener(args))
    from controller.motion.gesture import ignoring_missing

    with ignoring_missing(args.ignore_missing):   # the gesture blocks are loaded as the session is planned
        return run_session(opts)
