"""``handctl teleop SOURCE [--hand H] [--port P] [--record CSV]``: drive a hand from a filmed hand, live.

A landmark clip replays in real time; ``--camera N`` or a video file goes through MediaPipe (the
``[camera]`` extra, which installs its model; ``--model`` names another). Each frame: angles → One Euro → retarget → the
hand's constraints, then play's realtime loop (slew limit, safety policy, calibrated clamp, startup
ramp and ramp to rest) with a streaming source (controller/teleop/stream.py). Without ``--port`` the
built-in emulator is the hand. The status line shows the frame → goal-on-wire latency and the
filter's delay; the same numbers end the run. Exit codes as `play`.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any, Protocol

from controller.commands._flags import add_view_flags, bounded, open_live_view
from controller.commands._teleop import add_chain_flags, add_source_flags, camera_spec, settings_of, source_of
from controller.errors import UserError
from controller.formats.bounds import CAMERA_INDEX, RUN_S
from controller.play.status import StatusLine, StatusSnapshot

EPILOG = """\
examples:
  handctl teleop clip.jsonl                                   # replay a landmark clip on the built-in emulator
  handctl teleop clip.jsonl --port /dev/ttyUSB0 --record run.csv
  handctl teleop --camera 0 --model hand_landmarker.task --port /dev/ttyUSB0
exit codes: 0 done, 1 bad input, 2 usage, 3 bus/servo fault, 130 Ctrl-C, 143 SIGTERM (after the ramp to rest)"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("teleop", help="drive a hand live from hand landmarks (clip, video, camera)",
                       description="Teleoperate a tendon hand from hand landmarks: measure joint angles, filter, "
                                   "retarget to the hand's channels and constraints, and stream them through the "
                                   "realtime loop. Without --port the built-in emulator is the hand.",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_source_flags(p, "follow")
    p.add_argument("--port", help="serial port of the servo bus (default: the built-in emulator)")
    p.add_argument("--protocol", choices=("dynamixel", "feetech"), help="servo protocol (default: the hand's bus)")
    p.add_argument("--baud", type=int, help="baud rate (default: the hand's bus)")
    p.add_argument("--calibration", help="calibration file (default: the one the hand config names)")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: the hand's bus.rate_hz)")
    p.add_argument("--record", metavar="FILE.csv", help="write every tick (what `handctl fit` reads; .npz/.parquet by suffix)")
    p.add_argument("--force", action="store_true", help="replace --record if it exists (refused otherwise)")
    p.add_argument("--duration", type=float, metavar="S", help="with --camera: stop after S seconds (else Ctrl-C)")
    p.add_argument("--rt", action="store_true", help="ask for realtime priority and CPU pinning (noted if refused)")
    add_chain_flags(p)
    add_view_flags(p)
    p.set_defaults(func=run)


class TeleopNumbers(Protocol):
    """What the status line reads from the streaming source."""

    latencies_s: list[float]
    used: int
    frames: int
    holding: bool

    @property
    def filter_delay_s(self) -> float: ...


class TeleopStatus(StatusLine):
    """play's status line with the teleop numbers after it."""

    source: TeleopNumbers | None = None

    def show(self, now: float, snapshot: StatusSnapshot) -> None:
        self._last = now
        extra = "" if self.source is None else "  " + teleop_numbers(self.source)
        self.stream.write("\r" + snapshot.text() + extra + "\x1b[K")
        self.stream.flush()
        self._shown = True


def teleop_numbers(source: TeleopNumbers) -> str:
    """``latency p50 .. ms (p99 ..)  filter .. ms  frames used/seen`` for the status line and the end."""
    lat = sorted(source.latencies_s)
    if lat:
        p50, p99 = lat[len(lat) // 2], lat[min(len(lat) - 1, int(0.99 * len(lat)))]
        latency = f"frame→wire p50 {1e3 * p50:.1f} ms (p99 {1e3 * p99:.1f})"
    else:
        latency = "frame→wire —"
    held = "  HOLDING (no hand)" if source.holding else ""
    return (f"{latency}  filter {1e3 * source.filter_delay_s:.0f} ms  frames {source.used}/{source.frames}{held}")


def stamp_writes(bus: Any, on_wire: Callable[[], None]) -> None:
    """Call ``on_wire()`` right after each sync write of goals goes out on ``bus`` (both write paths)."""
    for name in ("write_goals", "write_prepared"):
        original = getattr(bus, name, None)
        if original is None:
            continue

        def stamped(*args: Any, _original: Any = original, **kwargs: Any) -> Any:
            result = _original(*args, **kwargs)
            on_wire()
            return result

        setattr(bus, name, stamped)


def _check_flags(args: argparse.Namespace) -> None:
    if args.rate is not None and not 0 < args.rate <= 10_000:
        raise UserError(f"--rate must be in (0, 10000] Hz, got {args.rate:g}")
    bounded(args.duration, RUN_S, "--duration", " s")
    bounded(args.camera, CAMERA_INDEX, "--camera")
    if args.baud is not None and args.baud <= 0:
        raise UserError(f"--baud must be > 0, got {args.baud}")
    if args.record:
        from controller.formats.safe_write import Overwrite, check_destination

        check_destination(args.record, Overwrite.REFUSE, args.force, "--record")


def run(args: argparse.Namespace) -> int:
    _check_flags(args)
    kind, where = source_of(args)
    from controller.play.ending import Stopped, before_motion, signal_endings

    with signal_endings() as endings:
        try:
            return _teleop(args, kind, where, endings)
        except Stopped as stop:
            print(f"handctl: {before_motion(stop.ending)}", file=sys.stderr)
            return stop.ending.exit_code


def _feed(kind: str, where: Any, args: argparse.Namespace) -> tuple[Any, Any]:
    """The frame feed and (a replay) its first frame."""
    from controller.teleop.stream import ReplayFeed, ThreadFeed

    if kind == "clip":
        from controller.teleop.frames import load_clip

        feed = ReplayFeed(load_clip(where))
        return feed, feed.first()
    from controller.teleop.camera import camera_frames

    spec = camera_spec(kind, where, args, args.duration)
    return ThreadFeed(lambda stop: camera_frames(spec, stop)), None


def _teleop(args: argparse.Namespace, kind: str, where: Any, endings: Any) -> int:
    from controller.commands.play import _open_recorder, _report
    from controller.play.config import load_play_setup
    from controller.play.ending import RunOutcome, run_loop
    from controller.play.loop import LoopConfig, RealtimeLoop
    from controller.play.target import target_bus
    from controller.teleop.pipeline import Pipeline
    from controller.teleop.stream import StreamSource

    setup = load_play_setup(args.hand, args.calibration)
    hand = setup.hand
    for problem in setup.warnings:
        print(f"handctl: warning: {problem}", file=sys.stderr)
    for note in setup.notes:
        print(f"handctl: note: {note}", file=sys.stderr)
    settings = settings_of(args, hand)
    feed, first = _feed(kind, where, args)
    pipeline = Pipeline(hand, settings.retarget, settings.params, settings.min_score, settings.hold_s)
    rest = _rest_pose(setup, settings.retarget)
    source = StreamSource(pipeline, feed, rest, settings.hold_s, setup.safety.stop_ramp_s, time.perf_counter, first)
    view = open_live_view(args, setup, f"handctl teleop: {where if kind == 'clip' else kind}")
    loop_source: Any = source
    if view is not None:      # shows the retargeted (constrained) angles the loop is given
        view.label = lambda: f"teleop: {teleop_numbers(source)}"
        loop_source = view.wrap(source)
    config = LoopConfig(rate_hz=args.rate or setup.bus.rate_hz, feedback_every=setup.bus.feedback_every,
                        rt=args.rt, handle_signals=False)
    recorder = _open_recorder(args.record, setup, args.force) if args.record else None
    status = TeleopStatus(sys.stderr) if sys.stderr.isatty() else None     # a terminal only, as play's
    if status is not None:
        status.source = source
    policy = setup.safety_policy()
    outcome = RunOutcome()
    what_in = f"camera {where}" if kind == "camera" else str(where)
    try:
        with target_bus(hand, setup.mapping, args.port, args.protocol, args.baud) as (bus, what):
            stamp_writes(bus, source.on_wire)
            p = settings.params
            filt = (f"One Euro min_cutoff {p.min_cutoff_hz:g} Hz, beta {p.beta:g}, d_cutoff {p.d_cutoff_hz:g} Hz"
                    if p.enabled else "no filter")
            loop = RealtimeLoop(hand, bus, setup.mapping, config, safety=policy, recorder=recorder, status=status)
            setup.say_nominal(args.port, sys.stderr)
            run_loop(loop, loop_source, endings, outcome,
                     start_line=f"handctl: teleop from {what_in} at {config.rate_hz:g} Hz on {what} ({filt}; hold "
                                f"{1e3 * settings.hold_s:g} ms)")
    finally:
        feed.close()
        if view is not None:
            view.close()
        if recorder is not None:
            recorder.close()
        result = outcome.result
        if result is not None:
            print(f"handctl: teleop: {teleop_numbers(source)}; {pipeline.dropouts} frame(s) without a hand, "
                  f"{pipeline.rejected} below score {settings.min_score:g}", file=sys.stderr)
            _report(result, None, backoff=policy.backoff_log.summary())
    assert outcome.result is not None   # run_loop returned or raised
    return outcome.result.exit_code


def _rest_pose(setup: Any, retarget: Any) -> list[float]:
    """Where a lost hand ramps to: the hand's safety rest pose, feasible."""
    rest = getattr(setup.safety, "rest_pose", None)
    names = retarget.names
    if isinstance(rest, dict):
        pose = [float(rest.get(ch, 0.0)) for ch in names]
    elif isinstance(rest, (list, tuple)) and len(rest) == len(names):
        pose = [float(v) for v in rest]
    else:
        pose = [c.rest_deg for c in retarget.channels]
    constraints = getattr(setup.hand, "constraints", None)
    return list(constraints.apply_tick(pose)[0]) if constraints is not None else pose
