"""A live 3D view of the hand in the browser (viser, the optional [view] extra).

The page is served by viser from its own bundled client, bound to 127.0.0.1; nothing is fetched
from the internet. Every request, the page's and the websocket's, is checked before viser sees it
(``ViewAccess``): its ``Host`` must be a loopback name (localhost, 127.0.0.1, [::1]) with the
view's port, and its ``Origin``, when it has one, ``http://`` and the same; names given with
``--view-allow-host`` are accepted too. Anything else is HTTP 403: a page of another site cannot read
the hand's state through a cross-site websocket, nor through DNS rebinding.

The scene is the hand's visual geoms (and any objects), posed at each frame by `HandScene`; beside
it a panel shows the spectrum (every channel's contraction u as a bar, and its joint angle:
commanded, and measured when there is feedback) and the constraints acting now.
`show` may be called from any thread; `LiveView` (the `--view` of play, pose, session, teleop and
serve) lets the realtime loop hand frames over without ever waiting on the browser.
"""
from __future__ import annotations

import argparse
import contextlib
import http
import importlib
import io
import re
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from controller.errors import UserError
from controller.extras import missing_extra
from controller.formats.bounds import PORT

if TYPE_CHECKING:     # the scene needs numpy and MuJoCo: imported only when a view opens
    from controller.commands._scene import HandScene

BAR = 12
HAND_RGB = (80, 130, 205)      # the hand's colour on the page (objects keep the model's)


@dataclass(frozen=True)
class Frame:
    t: float
    theta_deg: Sequence[float]                 # commanded (or rendered) joint angles, scene channel order
    u: Sequence[float] | None = None           # the spectrum at t
    active: Sequence[str] | None = ()          # constraints acting now (None: not known, e.g. serve's state)
    measured_deg: Sequence[float] | None = None   # from feedback, when playing on a hand
    label: str = ""


def _import_viser() -> Any:
    try:
        import viser
    except ImportError:
        raise missing_extra("the 3D view", "viser", "view") from None
    _guard_viser()
    return viser


LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
_HOST_NAME = re.compile(r"^(?:[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?)(?:\.[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?)*$"
                        r"|^\[[0-9a-f:.]+\]$")


def host_name(text: str) -> str:
    """A name for ``--view-allow-host``: a DNS name, an IPv4 address or a bracketed IPv6 one,
    lower case; UserError for anything else (a port, a scheme, a wildcard)."""
    name = text.strip().lower()
    if len(name) > 253 or not _HOST_NAME.match(name):
        raise UserError(f"--view-allow-host: {text[:60]!r} is not a host name; expected a name such as "
                        f"myhost.local, an address such as 192.168.1.5 or [fe80::1] (no port, no scheme)")
    return name


@dataclass(frozen=True)
class ViewAccess:
    """Which names a browser may reach the view by: the loopback ones and ``extra``, each only with
    the port the request came in on. ``refusal`` says why a request is refused, or None."""

    extra: tuple[str, ...] = ()

    @property
    def names(self) -> frozenset[str]:
        return frozenset(LOOPBACK_NAMES) | frozenset(self.extra)

    def refusal(self, hosts: Sequence[str], origins: Sequence[str], port: int) -> str | None:
        """``hosts``/``origins``: every Host and Origin header of the request; ``port``: the view's."""
        if len(hosts) != 1 or not self._ours(hosts[0], port):
            return "Host"
        if len(origins) > 1:
            return "Origin"
        if origins:
            scheme, sep, rest = origins[0].partition("://")
            if scheme.lower() != "http" or not sep or not self._ours(rest, port):
                return "Origin"
        return None

    def _ours(self, authority: str, port: int) -> bool:
        name, sep, number = authority.strip().lower().rpartition(":")
        if not sep or (":" in name and not name.endswith("]")):    # no port (or a bare IPv6 address: refused)
            name, number = authority.strip().lower(), "80"
        return name in self.names and number.isdigit() and int(number) == port


_ACCESS_LOCK = threading.Lock()      # one view is built at a time: its rule is the one in _BUILDING
_BUILDING: list[ViewAccess] = []


class _Delegate:
    """A stand-in for a module that answers some names itself and hands every other to the module."""

    def __init__(self, inner: Any, **own: Any) -> None:
        self._inner = inner
        self.__dict__.update(own)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def _guard_viser() -> None:
    """Make viser's server (``viser.infra._infra``, viser 1.1) open its websocket server through
    ``_guarded_serve``, which checks every request first; done once. If viser is not built that way
    the view is refused: it is never served unchecked."""
    infra: Any = importlib.import_module("viser.infra._infra")
    current: Any = getattr(infra, "websockets", None)
    if isinstance(current, _Delegate):
        return
    package = getattr(current, "asyncio", None)
    module = getattr(package, "server", None)
    serve = getattr(module, "serve", None)
    if serve is None:
        raise UserError("the 3D view cannot check its requests' Host and Origin with this viser (expected viser "
                        "1.1); refusing to serve it")
    infra.websockets = _Delegate(current, asyncio=_Delegate(package, server=_Delegate(module, serve=_guarded(serve))))


def _guarded(serve: Callable[..., Any]) -> Callable[..., Any]:
    def guarded_serve(*args: Any, **kwargs: Any) -> Any:
        """``websockets.asyncio.server.serve`` with the rule of the view being built checked first on
        every request (HTTP and websocket alike), and no Server header."""
        access = _BUILDING[-1] if _BUILDING else ViewAccess()
        inner = kwargs.get("process_request")

        def process_request(connection: Any, request: Any) -> Any:
            port = int(connection.local_address[1])
            refused = access.refusal(request.headers.get_all("Host"), request.headers.get_all("Origin"), port)
            if refused is not None:
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"Forbidden: {refused} not allowed\n")
            return inner(connection, request) if inner is not None else None

        kwargs["process_request"] = process_request
        kwargs["server_header"] = None
        return serve(*args, **kwargs)
    return guarded_serve


def panel_text(channels: Sequence[str], frame: Frame) -> str:
    """The spectrum panel: one line per channel, then the active constraints (monospace)."""
    lines = [f"t = {frame.t:7.2f} s  {frame.label}".rstrip(), ""]
    for i, ch in enumerate(channels):
        u = frame.u[i] if frame.u is not None else None
        bar = "" if u is None else "#" * round(max(0.0, min(1.0, u)) * BAR)
        ustr = "      " if u is None else f"u {u:4.2f}"
        line = f"{ch:11s} {ustr} {bar:<{BAR}s} {frame.theta_deg[i]:7.1f}°"
        if frame.measured_deg is not None:
            line += f"  hand {frame.measured_deg[i]:7.1f}°"
        lines.append(line)
    if frame.active is not None:
        lines += ["", "active constraints:" if frame.active else "active constraints: none"]
        lines += [f"  {name}" for name in frame.active]
    return "\n".join(lines)


class HandViewer:
    """A viser server showing one hand; `url` to open, `show(frame)` to move it, `close()`."""

    def __init__(self, scene: HandScene, port: int = 8080, title: str = "handctl",
                 access: ViewAccess | None = None) -> None:
        viser = _import_viser()
        import trimesh

        self.scene = scene
        self.access = access or ViewAccess()
        with _ACCESS_LOCK, contextlib.redirect_stdout(io.StringIO()):   # viser prints a banner; handctl the URL
            _BUILDING.append(self.access)
            try:
                self.server = server = viser.ViserServer(host="127.0.0.1", port=port, label=title, verbose=False)
            finally:
                _BUILDING.pop()
        server.scene.set_up_direction("+z")
        server.initial_camera.position = (0.20, -0.27, 0.17)
        server.initial_camera.look_at = (0.0, 0.0, 0.09)
        self.handles = []
        for g in scene.geoms:
            color = HAND_RGB if g.name.endswith("_visual") else tuple(int(255 * c) for c in g.rgba[:3])
            if g.kind == "capsule":
                mesh = trimesh.creation.capsule(height=2 * g.size[1], radius=g.size[0], count=[12, 12])
            elif g.kind == "box":
                mesh = trimesh.creation.box(extents=[2 * s for s in g.size])
            elif g.kind == "cylinder":
                mesh = trimesh.creation.cylinder(radius=g.size[0], height=2 * g.size[1], sections=24)
            else:
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=g.size[0])
            self.handles.append(server.scene.add_mesh_simple(f"/hand/{g.name}", mesh.vertices, mesh.faces,
                                                             color=color))
        server.scene.add_grid("/floor", width=0.4, height=0.4, cell_size=0.02, position=(0.0, 0.0, -0.001))
        server.gui.add_markdown(f"**{title}**")
        self.panel = server.gui.add_markdown(self._code(panel_text(scene.channels, Frame(0.0, [0.0] * len(
            scene.channels)))))
        self._lock = threading.Lock()

    @staticmethod
    def _code(text: str) -> str:
        return "```\n" + text + "\n```"

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def where(self) -> str:
        """The URL, and the other names it answers to when ``--view-allow-host`` gave some."""
        also = ", ".join(f"http://{name}:{self.port}/" for name in self.access.extra)
        return self.url + (f" (also {also})" if also else "")

    def clients(self) -> int:
        return len(self.server.get_clients())

    def show(self, frame: Frame) -> None:
        shown = frame.measured_deg if frame.measured_deg is not None else frame.theta_deg
        poses = self.scene.pose(shown)
        with self._lock, self.server.atomic():
            for handle, (pos, quat) in zip(self.handles, poses, strict=True):
                handle.position = pos
                handle.wxyz = quat
            self.panel.content = self._code(panel_text(self.scene.channels, frame))

    def close(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()


class Feeder:
    """Draws the newest frame `poll()` gives, at most `fps` times a second, on a thread of its own:
    the realtime loop only stores a reference (or the frame comes from elsewhere, e.g. serve's state)."""

    def __init__(self, viewer: HandViewer, poll: Callable[[], Frame | None], fps: float = 20.0) -> None:
        self.viewer = viewer
        self.poll = poll
        self.period = 1.0 / fps
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="handctl-view", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            try:
                frame = self.poll()
                if frame is not None:
                    self.viewer.show(frame)
            except Exception:      # a browser going away (or a half-updated label) must never touch the run
                time.sleep(self.period)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


@dataclass(frozen=True)
class _Tick:
    """What the loop thread leaves for the viewer: references only, converted to a Frame off the loop."""

    t: float
    theta: list[float]
    active: tuple[str, ...]
    measured: list[float] | None


class LiveView:
    """`--view` of a command that drives a hand (play, pose, session, teleop, serve): the viewer, its
    feeder thread and what it shows. `wrap(source)` makes a loop source report to it; `follow(state)`
    shows the hand states of a loop that runs elsewhere (serve). `label()` (set by the command) names
    what runs."""

    def __init__(self, setup: Any, port: int, title: str, label: Callable[[], str] | None = None,
                 access: ViewAccess | None = None) -> None:
        from controller.commands._mjcf import describe_setup, hand_channels, hand_side
        from controller.commands._scene import HandScene

        self.channels = hand_channels(setup.hand)
        self.viewer = HandViewer(HandScene(describe_setup(setup, hand_side(setup, None)), self.channels), port,
                                 title=title, access=access)
        self.label = label
        self._u = setup.hand.kinematics.u_from_theta_tick
        self.latest: _Tick | None = None
        self._shown: _Tick | None = None
        self._poll: Callable[[], Frame | None] = self._frame
        self.feeder = Feeder(self.viewer, lambda: self._poll(), fps=10.0)

    @property
    def url(self) -> str:
        return self.viewer.url

    def spectrum(self, theta: Sequence[float]) -> list[float] | None:
        try:
            return list(self._u(theta))
        except (ValueError, ArithmeticError):
            return None

    def text(self, default: str) -> str:
        return self.label() if self.label is not None else default

    def _frame(self) -> Frame | None:
        tick = self.latest
        if tick is None or tick is self._shown:
            return None
        self._shown = tick
        return Frame(tick.t, tick.theta, self.spectrum(tick.theta), tick.active, tick.measured, self.text("playing"))

    def wrap(self, source: Any) -> ViewSource:
        return ViewSource(source, self)

    def follow(self, state: Callable[[], Any]) -> None:
        """Show `state()` (a controller.live.state.HandState: commanded and measured joints by channel)
        instead of a wrapped source; the constraints acting are not in a state, so none are listed."""
        shown: list[Any] = [None]

        def poll() -> Frame | None:
            s = state()
            if s is None or s is shown[0]:
                return None
            shown[0] = s
            theta = [float(s.commanded.get(c, 0.0)) for c in self.channels]
            measured = [float(s.joints.get(c, 0.0)) for c in self.channels] if s.joints else None
            return Frame(float(s.t), theta, self.spectrum(theta), None, measured, self.text(s.phase))

        self._poll = poll

    def close(self) -> None:
        self.feeder.close()
        self.viewer.close()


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
    return ViewAccess(tuple(dict.fromkeys(host_name(n) for n in names)))


def check_port(port: int, flag: str) -> int:
    if not PORT.contains(port):
        raise UserError(f"{flag} must be {PORT.lo:g}..{PORT.hi:g}, got {port}")
    return port


def open_live_view(args: argparse.Namespace, setup: Any, title: str) -> LiveView | None:
    """The live view when `--view` is given (None otherwise); says where it listens in one line."""
    if not getattr(args, "view", False):
        return None
    port = check_port(args.view_port, "--view-port")
    live = LiveView(setup, port, title, access=view_access(getattr(args, "view_allow_host", None) or ()))
    print(f"handctl: live view at {live.viewer.where()}", file=sys.stderr)
    return live


class ViewSource:
    """A loop source that shows what it plays: wraps another source and leaves each target (and the
    last feedback) for the live view; the loop sees the inner source unchanged."""

    def __init__(self, inner: Any, live: LiveView) -> None:
        self.inner = inner
        self.live = live
        self.reacts_to_feedback = bool(getattr(inner, "reacts_to_feedback", False))
        self.total = getattr(inner, "total", None)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def target(self, t: float, feedback: Any) -> Sequence[float] | None:
        theta = self.inner.target(t, feedback)
        if theta is not None:
            measured = list(feedback.theta_deg) if feedback is not None else None
            self.live.latest = _Tick(t, list(theta), tuple(getattr(self.inner, "last_active", ())), measured)
        return theta
