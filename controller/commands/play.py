"""`handctl play GESTURE`: play a gesture or sequence on a hand, in real time.

Without ``--port`` it drives the built-in emulator (firmware_sim with the hand config, in its own
process); ``--dry-run`` prints the goals instead of sending them. Every ending goes one way
(controller/play/ending.py): exit 0 done, 1 bad input, 2 usage, 3 a bus or servo fault stopped the
hand (or the port vanished), 130/143/129/131 SIGINT/SIGTERM/SIGHUP/SIGQUIT, after the ramp to rest.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from controller.commands._flags import add_view_flags, bounded, open_live_view
from controller.errors import UserError
from controller.formats.bounds import CPU_INDEX, FEEDBACK_EVERY, REPEATS

SPEED_MIN, SPEED_MAX = 0.01, 100.0   # --speed: slower makes a run last days, faster outruns every servo

DESCRIPTION = """\
Play a gesture (or sequence) file on a tendon hand: sample the spectrum, apply the hand's
constraints, map joint angles to servo ticks through the tendon routing and calibration, and
sync-write them at a fixed rate. Without --port the built-in emulator plays it."""

EPILOG = """\
examples:
  handctl play gestures/three.yaml                       # on the built-in emulator
  handctl play gestures/three.yaml --port /dev/ttyUSB0   # on a real hand
  handctl play gestures/three.yaml --dry-run | head      # print the goals, send nothing
  handctl play gestures/three.yaml --rate 200 --record run.csv --stats run.json
  handctl play gestures/three.yaml --port /dev/ttyUSB0 --bench   # servos not strung: no slack check
exit codes: 0 done, 1 bad input, 2 usage, 3 bus/servo fault or vanished port, 130 Ctrl-C, 143 SIGTERM,
129 SIGHUP (terminal closed), 131 SIGQUIT; every signal ramps to rest and turns torque off first"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("play", help="play a gesture on a hand (or the built-in emulator)",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("gesture", metavar="GESTURE", help="gesture or sequence file (YAML)")
    p.add_argument("--port", help="serial port of the servo bus (default: the built-in emulator)")
    p.add_argument("--protocol", choices=("dynamixel", "feetech"), help="servo protocol (default: the hand's bus)")
    p.add_argument("--baud", type=int, help="baud rate (default: the hand's bus)")
    p.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--calibration", help="calibration file (default: the one the hand config names)")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: the hand's bus.rate_hz)")
    p.add_argument("--feedback-every", type=int, metavar="K",
                   help="sync-read feedback on every K-th tick (default: the hand's bus.feedback_every)")
    p.add_argument("--speed", type=float, default=1.0,
                   help=f"time scale (2 = twice as fast; default 1; {SPEED_MIN:g} to {SPEED_MAX:g})")
    p.add_argument("--loop", type=int, metavar="N", help="play N times (0 = until stopped; default: the file's repeat)")
    p.add_argument("--record", metavar="FILE.csv", help="write every tick: render columns, servo goals and presents "
                   "(.npz or .parquet by the suffix: the same columns, binary)")
    p.add_argument("--stats", metavar="FILE.json", help="write timing and error statistics")
    p.add_argument("--force", action="store_true", help="replace --record/--stats files that exist (refused otherwise)")
    p.add_argument("--dry-run", action="store_true", help="send nothing; print the goals that would be sent")
    p.add_argument("--bench", action="store_true",
                   help="servos on a bench, not strung with tendons: turn the slack (broken tendon) check off")
    p.add_argument("--rt", action="store_true", help="ask for realtime priority and CPU pinning (noted if refused)")
    p.add_argument("--cpu", type=int, help="with --rt: the CPU to pin to (default: the last one)")
    p.add_argument("--sim-faults", metavar="SPEC",
                   help="built-in emulator only: inject faults, e.g. 'snap:id=6,at=1.0' (docs/firmware_sim.md)")
    p.add_argument("--ignore-missing", action="store_true",
                   help="skip the channels the hand does not have (default: one error naming the channel)")
    add_view_flags(p)
    p.set_defaults(func=run)


def check_speed(speed: float | None) -> None:
    """``--speed`` (play, session): a time scale that keeps a run finite and the hand followable."""
    if speed is not None and not SPEED_MIN <= speed <= SPEED_MAX:
        raise UserError(f"--speed must be within {SPEED_MIN:g}..{SPEED_MAX:g} (a time scale; 1 = as written), "
                        f"got {speed:g}")


def _check_flags(args: argparse.Namespace) -> None:
    if args.rate is not None and not 0 < args.rate <= 10_000:
        raise UserError(f"--rate must be in (0, 10000] Hz, got {args.rate:g}")
    check_speed(args.speed)
    if args.loop is not None and args.loop < 0:
        raise UserError(f"--loop must be >= 0 (0 = until stopped), got {args.loop}")
    if args.feedback_every is not None and args.feedback_every < 1:
        raise UserError(f"--feedback-every must be >= 1, got {args.feedback_every}")
    bounded(args.loop, REPEATS, "--loop")
    bounded(args.feedback_every, FEEDBACK_EVERY, "--feedback-every", " ticks")
    bounded(args.cpu, CPU_INDEX, "--cpu")
    if args.baud is not None and args.baud <= 0:
        raise UserError(f"--baud must be > 0, got {args.baud}")
    if args.cpu is not None and not args.rt:
        raise UserError("--cpu only applies with --rt")
    from controller.formats.safe_write import Overwrite, check_destination

    for flag, path in (("--record", args.record), ("--stats", args.stats)):
        if path:
            check_destination(path, Overwrite.REFUSE, args.force, flag)
    if args.record:
        from controller.play.recorder import events_path

        check_destination(events_path(args.record), Overwrite.REFUSE, args.force, "--record (its events file)")


def run(args: argparse.Namespace) -> int:
    _check_flags(args)
    from controller.play.ending import run_command

    return run_command(lambda endings: _play(args, endings), sys.stderr)


def _play(args: argparse.Namespace, endings: Any) -> int:
    """The run inside ``signal_endings``: the loop gets the stop signals once it runs."""
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.play.config import load_play_setup
    from controller.play.ending import RunOutcome, run_loop
    from controller.play.loop import LoopConfig, MotionSource, RealtimeLoop, VirtualClock
    from controller.play.status import StatusLine
    from controller.play.target import target_bus

    setup = load_play_setup(args.hand, args.calibration)
    hand = setup.hand
    for problem in setup.warnings:
        print(f"handctl: warning: {problem}", file=sys.stderr)
    for note in [*setup.notes, setup.bench() if args.bench else None]:
        if note:
            print(f"handctl: note: {note}", file=sys.stderr)
    motion = load_motion(args.gesture, hand, ignore_missing=args.ignore_missing)
    for warning in motion.warnings:
        print(f"handctl: warning: {warning}", file=sys.stderr)
    source: Any = MotionSource(motion, Pose(hand, motion.given), repeat=args.loop, speed=args.speed)
    view = open_live_view(args, setup, f"handctl play: {motion.name}")
    if view is not None:
        source = view.wrap(source)
    config = LoopConfig(rate_hz=args.rate or setup.bus.rate_hz,
                        feedback_every=args.feedback_every or setup.bus.feedback_every,
                        rt=args.rt, cpu=args.cpu, handle_signals=False)   # signals: `endings` below
    clock = VirtualClock() if args.dry_run else None
    recorder = _open_recorder(args.record, setup, args.force) if args.record else None
    policy = setup.safety_policy()
    if recorder is not None:
        recorder.watch(policy.backoff_log, args.force)
    status = None if args.dry_run else StatusLine.for_stream(sys.stderr)
    outcome = RunOutcome()
    try:
        with target_bus(hand, setup.mapping, args.port, args.protocol, args.baud, dry_run=args.dry_run,
                        sim_faults=args.sim_faults, clock=clock) as (bus, what):
            loop = RealtimeLoop(hand, bus, setup.mapping, config, safety=policy,
                                recorder=recorder, status=status, clock=clock)
            setup.say_nominal(args.port, sys.stderr)
            run_loop(loop, source, endings, outcome,
                     start_line=f"handctl: playing {motion.name} ({source.total:g} s) at {config.rate_hz:g} Hz on {what}")
    finally:
        if recorder is not None:
            recorder.close()
        if view is not None:
            view.close()
        result = outcome.result
        if result is not None:
            _report(result, args.stats, args.force, policy.backoff_log.summary())
    assert outcome.result is not None   # run_loop returned or raised
    return outcome.result.exit_code


def _open_recorder(path: str, setup: Any, force: bool) -> Any:
    from controller.play.recorder import Recorder

    try:
        return Recorder(path, setup.mapping.ids, setup.hand.kinematics.u_from_theta_tick, force,
                        channels=setup.hand.channels)
    except OSError as err:
        raise UserError(f"--record: cannot write {path}: {err.strerror}") from None


def _report(result: Any, stats_path: str | None, force: bool = False, backoff: str | None = None) -> None:
    """The notes and the end line; ``backoff``: the load back-off's summary, said as one more note
    (and added to the stats' notes) when it released during the run."""
    s = result.stats
    extra = [backoff] if backoff else []
    for note in [*result.notes, *extra]:
        print(f"handctl: note: {note}", file=sys.stderr)
    line = (f"handctl: {result.stop_reason}: {s['ticks']} ticks at {s['achieved_hz']:.1f} Hz "
            f"(target {s['target_hz']:g}), {s['missed_deadlines']} missed deadlines, "
            f"period p99 {s['period_us']['p99']:.0f} µs, {s['bus_errors']} bus errors; {result.exit_action or 'no exit action'}")
    print(line, file=sys.stderr)
    if stats_path:
        from controller.formats.safe_write import Overwrite, write_text

        doc = {**s, "notes": [*s.get("notes", []), *extra]}
        write_text(stats_path, json.dumps(doc, indent=2) + "\n", Overwrite.REFUSE, force, "--stats")
