"""Flags that several commands share, defined once so that each means the same everywhere."""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from controller.errors import UserError
from controller.formats.bounds import PORT, Bound

if TYPE_CHECKING:
    from controller.physics.access import ViewAccess
    from controller.physics.viewer import LiveView

FORCE_HELP = "replace output files that exist (every command refuses to overwrite a file without it)"
IGNORE_MISSING_HELP = "skip the channels the hand does not have (default: one error naming the channel)"


def add_ignore_missing(p: Any) -> None:
    """``--ignore-missing``: a gesture's tracks for channels the hand lacks are dropped with a
    warning instead of failing (docs/hands.md); for every gesture the command loads, a
    sequence's steps and a session's gesture blocks too."""
    p.add_argument("--ignore-missing", action="store_true", help=IGNORE_MISSING_HELP)


def add_force(p: Any) -> None:
    """``--force``: the one rule of every command that writes a file, an existing file is refused
    without it (``Overwrite.REFUSE``; docs/cli.md)."""
    p.add_argument("--force", action="store_true", help=FORCE_HELP)


def bounded(value: float | None, bound: Bound, flag: str, unit: str = "") -> float | None:
    """A numeric flag's value within its stated maximum (``controller.formats.bounds``; None, the
    flag not given, stays None), else the one line of a bad flag (UserError: exit 1)."""
    if value is None:
        return None
    if not (math.isfinite(value) and bound.contains(value)):
        rel = "<" if bound.lo_open else "<="
        raise UserError(f"{flag} must be within {bound.lo:g} {rel} {flag} <= {bound.hi:g}{unit}, got {value:g}")
    return value


ALLOW_HOST_HELP = ("also answer browsers that reach the view by NAME (a name of this machine that resolves to "
                   "127.0.0.1); repeatable. Default: localhost, 127.0.0.1 and [::1] only")


def add_view_flags(p: argparse.ArgumentParser) -> None:
    """`--view`, `--view-port` and `--view-allow-host` (every command that drives a hand)."""
    p.add_argument("--view", action="store_true",
                   help="watch the hand live in the browser at http://127.0.0.1:PORT/ (the [view] extra)")
    p.add_argument("--view-port", type=int, default=8080, metavar="PORT", help="port of --view (default 8080)")
    p.add_argument("--view-allow-host", action="append", default=[], metavar="NAME", help=ALLOW_HOST_HELP)


def view_access(names: Sequence[str]) -> ViewAccess:
    """The access rule for the names of ``--view-allow-host`` / ``view --allow-host`` (checked)."""
    from controller.physics.access import ViewAccess, host_name

    return ViewAccess(tuple(dict.fromkeys(host_name(n) for n in names)))


def check_port(port: int, flag: str) -> int:
    if not PORT.contains(port):
        raise UserError(f"{flag} must be {PORT.lo:g}..{PORT.hi:g}, got {port}")
    return port


def open_live_view(args: argparse.Namespace, setup: Any, title: str) -> LiveView | None:
    """The live view when `--view` is given (None otherwise); says where it listens in one line."""
    if not getattr(args, "view", False):
        return None
    from controller.physics.viewer import LiveView

    port = check_port(args.view_port, "--view-port")
    live = LiveView(setup, port, title, access=view_access(getattr(args, "view_allow_host", None) or ()))
    print(f"handctl: live view at {live.viewer.where()}", file=sys.stderr)
    return live
