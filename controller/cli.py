"""The `handctl` command line: one dispatcher, one module per subcommand in controller/commands/.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func=run`` with ``run(args) -> int``. Errors map to exit codes here, once (docs/design.md §4):
a ``UserError`` prints one line and exits 1, a ``BusFault`` exits 3, argparse usage errors exit 2.
"""
from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
from collections.abc import Sequence

from controller import __version__
from controller.errors import EXIT_BUS_FAULT, EXIT_INVALID, EXIT_USAGE, BusFault, UserError

# Subcommands in the order `handctl --help` lists them. A module that is not there yet is skipped.
COMMANDS: tuple[str, ...] = (
    "render",
    "validate",
    "plot",
    "play",
    "sequence",
    "fit",
    "capture",
    "teleop",
    "retarget",
    "session",
    "report",
    "scan",
    "torque",
    "calibrate",
    "tension",
    "serve",
    "pose",
    "importer",
    "mirror",
    "export",
    "view",
    "clinic",
)


# The commands that take SIGINT, SIGTERM, SIGHUP and SIGQUIT themselves (a ramp to rest first).
HANDLES_STOP_SIGNALS = frozenset({"play", "pose", "session", "calibrate", "teleop", "serve", "tension"})
STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT})


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handctl",
        description="Drive tendon-driven robot hands from multi-curve spectra.",
    )
    parser.add_argument("--version", action="version", version=f"handctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"controller.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"controller.commands.{name}":
                continue
            raise
        module.register(sub)
    return parser


def fault_line(err: BusFault) -> str:
    """The one line for a bus fault: "stopped safely" only when the run did not fail to switch torque off."""
    action = str(getattr(getattr(err, "result", None), "exit_action", "") or "")
    if action.startswith("torque_off failed"):
        return (f"bus fault, torque off NOT confirmed ({action.removeprefix('torque_off failed: ')}): {err}; "
                f"switch the servos' power off")
    return f"bus fault, stopped safely: {err}"


def main(argv: Sequence[str] | None = None) -> int:
    # The stop signals wait, blocked, until a command that moves a hand installs its handlers
    # (controller/play/ending.py): loading the commands takes a few hundred ms, and a signal then
    # would kill the command without a word, or be lost if it was ignored at start (nohup); the
    # threads those imports start (numpy's) inherit the block, so the signals go to the main thread.
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        return _main(argv, mask)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def innermost(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The parser of the (sub)command the arguments chose: ``handctl import orca`` → import orca's."""
    while True:
        chosen = None
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                name = getattr(args, action.dest, None) if action.dest != argparse.SUPPRESS else None
                chosen = action.choices.get(name) if isinstance(name, str) else None
        if chosen is None:
            return parser
        parser = chosen


def _renamed_hint(args: argparse.Namespace, unknown: Sequence[str]) -> str:
    """A pointer for the one flag whose meaning moved: calibrate's tension limits were ``--force N,N``."""
    if getattr(args, "command", None) == "calibrate" and getattr(args, "force", False) and \
            re.fullmatch(r"[0-9.]+(,[0-9.]+)*", unknown[0]):
        return f" (tension limits are --tension {unknown[0]}; --force only lets the file be replaced)"
    return ""


def _main(argv: Sequence[str] | None, mask: set[int]) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:      # argparse leaves them to the top parser: say so with the subcommand's usage (exit 2)
        innermost(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}{_renamed_hint(args, unknown)}")
    if getattr(args, "command", None) not in HANDLES_STOP_SIGNALS:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except UserError as err:
        print(f"handctl: {err}" if err.file is None else str(err), file=sys.stderr)
        return EXIT_INVALID
    except BusFault as err:
        print(f"handctl: {fault_line(err)}", file=sys.stderr)
        return EXIT_BUS_FAULT
    except KeyboardInterrupt:
        print("handctl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
