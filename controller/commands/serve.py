"""`handctl serve`: a hand on the network (Eclipse Zenoh), driven live by clients elsewhere.

The realtime loop of `play` runs in a process of its own (controller/live/process.py), so the
messages Zenoh delivers never compete with it for the GIL; this process checks them and takes
the state (controller/live/server.py; docs/live.md). Endings as
`play` (controller/play/ending.py): SIGINT/SIGTERM/SIGHUP/SIGQUIT ramp to rest and turn torque
off, then exit 130/143/129/131; a fault exits 3 once the hand is safe.

The Zenoh session opens before any servo moves, so a bad endpoint, a port in use or a TLS mistake
is one line and exit 1 with the hand untouched. An endpoint beyond loopback needs authentication
(--users or --mtls) and encryption (tls/), or --insecure (warned at start and in info).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
from typing import Any

from controller.commands._flags import add_view_flags, bounded
from controller.errors import EXIT_BUS_FAULT, BusFault, UserError
from controller.formats.bounds import CPU_INDEX, FEEDBACK_EVERY

SWITCH_INTERVAL_S = 0.0002   # the loop thread waits at most about this long for the GIL (Python's default: 5 ms)

DESCRIPTION = """\
Serve a hand on Eclipse Zenoh (peer mode, multicast scouting off unless --scout): clients send
postures on handctl/NAME/cmd/pose and gestures on handctl/NAME/cmd/play, read handctl/NAME/state
and query handctl/NAME/info. Without --port the built-in emulator plays. Needs the [net] extra."""

EPILOG = """\
examples:
  handctl serve --name h1 --listen tcp/127.0.0.1:7447                  # the built-in emulator
  handctl serve --name left --port /dev/ttyUSB0 --listen tls/0.0.0.0:7447 \
      --tls-ca ca.pem --tls-cert server.pem --tls-key server.key --mtls  # two machines (docs/live.md)
  python -c 'from controller import Hand; h = Hand.connect("tcp/127.0.0.1:7447", name="h1")'
exit codes: 0 done, 1 bad input, 2 usage, 3 bus/servo fault, 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP,
131 SIGQUIT; every signal ramps to rest and turns torque off first"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("serve", help="serve a hand on the network (Zenoh) for live control",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--port", help="serial port of the servo bus (default: the built-in emulator)")
    p.add_argument("--protocol", choices=("dynamixel", "feetech"), help="servo protocol (default: the hand's bus)")
    p.add_argument("--calibration", help="calibration file (default: the one the hand config names)")
    p.add_argument("--rate", type=float, help="loop rate in Hz (default: the hand's bus.rate_hz)")
    p.add_argument("--feedback-every", type=int, metavar="K",
                   help="sync-read feedback on every K-th tick (default: the hand's bus.feedback_every)")
    p.add_argument("--name", default="hand", help="the hand's name in the key expressions (default: hand)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (repeatable)")
    p.add_argument("--scout", action="store_true", help="turn multicast scouting on (off by default)")
    p.add_argument("--gestures", action="append", default=[], metavar="DIR",
                   help="a directory of gesture files cmd/play may name, beside the project's library (repeatable)")
    sec = p.add_argument_group("security (docs/live.md, 'Security')")
    sec.add_argument("--tls-cert", metavar="FILE.pem", help="this server's TLS certificate (for tls/ endpoints)")
    sec.add_argument("--tls-key", metavar="FILE.key", help="its private key")
    sec.add_argument("--tls-ca", metavar="FILE.pem", help="the CA certificate that checks clients (--mtls) and routers")
    sec.add_argument("--mtls", action="store_true", help="only clients with a certificate the CA signed get in")
    sec.add_argument("--users", metavar="FILE", help="user:password lines; only those users get in")
    sec.add_argument("--user", help="with --connect: the user this server logs in as")
    sec.add_argument("--password-file", metavar="FILE", help="with --user: a file whose first line is the password")
    sec.add_argument("--zenoh-config", metavar="FILE.json5",
                     help="a Zenoh config file under handctl's settings (its access_control, if enabled, is kept)")
    sec.add_argument("--insecure", action="store_true",
                     help="allow an endpoint beyond loopback without authentication and encryption (warned)")
    p.add_argument("--state-hz", type=float, default=50.0, help="state publishing rate (default 50)")
    p.add_argument("--watchdog", type=float, default=0.5, metavar="S",
                   help="no command for S seconds: hold, then ramp to rest (default 0.5; 0 = off)")
    p.add_argument("--max-age", type=float, default=0.1, metavar="S",
                   help="drop commands whose sender time is older than S seconds (default 0.1)")
    p.add_argument("--takeover", action="store_true",
                   help="a new client's commands take over from the current writer (default: refused)")
    p.add_argument("--rt", action="store_true",
                   help="ask for realtime priority and CPU pinning for the loop (noted if refused)")
    p.add_argument("--cpu", type=int, help="with --rt: the CPU to pin the loop to (default: the last one)")
    p.add_argument("--record", metavar="FILE.csv", help="write every tick, as play --record (.csv, .npz, .parquet)")
    p.add_argument("--stats", metavar="FILE.json", help="write the loop's timing and error statistics at the end")
    p.add_argument("--force", action="store_true", help="replace --record/--stats files that exist")
    p.add_argument("--sim-faults", metavar="SPEC", help="built-in emulator only: inject faults (docs/firmware_sim.md)")
    add_view_flags(p)
    p.set_defaults(func=run)


def _check_flags(args: argparse.Namespace) -> Any:
    """Every flag checked before anything starts; returns the ``Security`` settings."""
    from controller.live import wire
    from controller.live.net import check_endpoint

    if args.rate is not None and not 0 < args.rate <= 10_000:
        raise UserError(f"--rate must be in (0, 10000] Hz, got {args.rate:g}")
    if not 0 < args.state_hz <= 1000:
        raise UserError(f"--state-hz must be in (0, 1000], got {args.state_hz:g}")
    if not 0 <= args.watchdog <= 3600:
        raise UserError(f"--watchdog must be in [0, 3600] s (0 = off), got {args.watchdog:g}")
    if args.feedback_every is not None and args.feedback_every < 1:
        raise UserError(f"--feedback-every must be >= 1, got {args.feedback_every}")
    bounded(args.feedback_every, FEEDBACK_EVERY, "--feedback-every", " ticks")
    bounded(args.cpu, CPU_INDEX, "--cpu")
    if args.cpu is not None and not args.rt:
        raise UserError("--cpu only applies with --rt")
    if not 0 < args.max_age <= 3600:
        raise UserError(f"--max-age must be in (0, 3600] s, got {args.max_age:g}")
    try:
        wire.check_name(args.name)
        for flag, endpoints in (("--listen", args.listen), ("--connect", args.connect)):
            for e in endpoints:
                check_endpoint(e, flag)
    except ValueError as err:
        raise UserError(str(err)) from None
    if not args.listen and not args.connect:
        raise UserError("serve needs --listen ENDPOINT or --connect ENDPOINT (e.g. --listen tcp/127.0.0.1:7447); "
                        "multicast scouting alone is not enough to be found reliably")
    for d in args.gestures:
        if not os.path.isdir(d):
            raise UserError(f"--gestures {d}: not a directory")
    security = _security(args)
    from controller.formats.safe_write import Overwrite, check_destination

    for flag, path in (("--record", args.record), ("--stats", args.stats)):
        if path:
            check_destination(path, Overwrite.REFUSE, args.force, flag)
    return security


def _security(args: argparse.Namespace) -> Any:
    from controller.live.security import Security, check, exposure

    password = None
    if args.password_file is not None:
        try:
            with open(args.password_file, encoding="utf-8") as fh:
                password = fh.readline().rstrip("\r\n")
        except OSError as err:
            raise UserError(f"--password-file {args.password_file}: {err.strerror or err}") from None
    sec = Security(tls_ca=args.tls_ca, tls_cert=args.tls_cert, tls_key=args.tls_key, mtls=args.mtls,
                   user=args.user, password=password, users_file=args.users, config_file=args.zenoh_config,
                   insecure=args.insecure)
    try:
        check(sec, args.listen, args.connect, serving=True)
    except ValueError as err:
        raise UserError(str(err)) from None
    open_to = exposure(sec, args.listen, args.connect)
    if open_to and not args.insecure:
        raise UserError(f"{open_to[0]}: refused, anyone on that network could drive the hand; serve on "
                        f"loopback, or secure it (docs/live.md, 'Security'), or say --insecure")
    return sec


def run(args: argparse.Namespace) -> int:
    security = _check_flags(args)
    from controller.live.net import zenoh_module
    from controller.play.ending import Stopped, before_motion, signal_endings

    zenoh_module()     # the one-line hint now, before any servo moves
    with signal_endings() as endings:
        try:
            return _serve(args, security, endings)
        except Stopped as stop:
            print(f"handctl: {before_motion(stop.ending)}", file=sys.stderr)
            return stop.ending.exit_code


def _serve(args: argparse.Namespace, security: Any, endings: Any) -> int:
    from controller.live.net import open_session
    from controller.live.security import exposure
    from controller.live.server import ServeOptions
    from controller.live.wire import Keys

    open_to = exposure(security, args.listen, args.connect)
    options = ServeOptions(name=args.name, listen=tuple(args.listen), connect=tuple(args.connect),
                           state_hz=args.state_hz, watchdog_s=args.watchdog, max_age_s=args.max_age,
                           takeover=args.takeover, scouting=args.scout, gestures=tuple(args.gestures),
                           insecure=bool(open_to))
    try:   # first: a bad endpoint, a port in use or a TLS mistake moves nothing
        session: Any = open_session(options.listen, options.connect, options.scouting, security=security,
                                    serve_keys=Keys(options.name))
    except ValueError as err:
        raise UserError(str(err)) from None
    try:
        return _run_hand(args, options, session, endings, open_to)
    finally:
        with contextlib.suppress(Exception):
            session.close()


def _run_hand(args: argparse.Namespace, options: Any, session: Any, endings: Any, open_to: list[str]) -> int:
    from controller.live.process import HandProcess
    from controller.live.server import Server
    from controller.play.ending import Ending

    sys.setswitchinterval(SWITCH_INTERVAL_S)
    endings.settle()   # from here a stop signal ends the run through the hand's own ramp to rest
    hand = HandProcess({"hand": args.hand, "port": args.port, "protocol": args.protocol, "rate_hz": args.rate,
                        "calibration": args.calibration, "feedback_every": args.feedback_every,
                        "record": args.record, "force": args.force,
                        "sim_faults": args.sim_faults, "rt": args.rt, "cpu": args.cpu,
                        "min_reads_hz": options.state_hz}, options.state_hz)
    view = _open_view(args, hand)     # before the hand starts: a bad --view-port moves nothing
    try:
        hand.start()    # with --rt this process then runs below the loop, off its CPU (HandProcess.start)
    except BaseException:
        if view is not None:
            view.close()
        raise
    for note in hand.notes:
        print(f"handctl: note: {note}", file=sys.stderr)
    ending: list[Ending] = []
    server = None
    try:
        server = Server(hand, options, session)
        server.start()
        where = ", ".join([f"listening on {e}" for e in options.listen]
                          + [f"connected to {e}" for e in options.connect])
        print(f"handctl: serving {options.name} ({hand.what}, {hand.rate_hz:g} Hz) {where}; "
              f"state on {server.keys.state}", file=sys.stderr, flush=True)
        for line in open_to:
            print(f"handctl: warning: {line}: --insecure, anyone who reaches it can drive the hand",
                  file=sys.stderr, flush=True)

        def on_signal(e: Ending) -> None:
            ending.append(e)
            server.close()

        with endings.listen(on_signal):
            while not server.wait(0.5):
                pass
    finally:
        if server is not None:
            server.close()
        if view is not None:
            view.close()
        reason = ending[0].value if ending else "stopped"
        try:
            with endings.quiet():
                hand.close(reason)
        except BusFault:
            pass   # reported below from the result
    return _report(hand, args.stats, args.force, server)


def _open_view(args: argparse.Namespace, hand: Any) -> Any:
    """``--view``: the served hand's states (commanded and measured angles) on the live 3D view."""
    from controller.commands._flags import open_live_view

    if not args.view:
        return None
    from controller.play.config import load_play_setup

    view = open_live_view(args, load_play_setup(args.hand, args.calibration), f"handctl serve: {args.name}")
    if view is not None:
        view.follow(hand.last_state)
        view.label = lambda: _state_label(args.name, hand.last_state())
    return view


def _state_label(name: str, state: Any) -> str:
    if state is None:
        return f"serving {name}"
    return f"serving {name}: {state.phase}, command {state.seq}"


def _report(hand: Any, stats_path: str | None, force: bool, server: Any) -> int:
    import json

    from controller.live.process import summary_line

    result = hand.result
    if result is None:
        code = hand.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        print(f"handctl: the hand's loop process ended without a result ({how}); the servos were not "
              f"ramped to rest and may still hold their last goals", file=sys.stderr)
        return EXIT_BUS_FAULT
    if stats_path:
        from controller.formats.safe_write import Overwrite, write_text

        stats = dict(result.stats)
        if server is not None:
            stats["serve"] = {**server.counts.as_json(), "forwarded": hand.forwarded}
        write_text(stats_path, json.dumps(stats, indent=2) + "\n", Overwrite.REFUSE, force, "--stats")
    for note in result.notes:
        print(f"handctl: note: {note}", file=sys.stderr)
    print(summary_line(result), file=sys.stderr)
    if result.fault is not None and result.exit_code == EXIT_BUS_FAULT:
        fault = BusFault(result.fault, result.fault_servo)
        fault.result = result   # as the loop attaches it: the CLI's one line says
        raise fault                                          # whether torque off was confirmed, and exits 3
    return result.exit_code
