"""A live 3D view of the hand in the browser (viser, the optional [view] extra).

The page is served by viser on 127.0.0.1, every request checked first (``controller.physics.access``).
The scene is the hand's visual geoms (and any objects), posed at each frame by `HandScene`; beside
it a panel shows the spectrum (every channel's contraction u as a bar, and its joint angle:
commanded, and measured when there is feedback) and the constraints acting now.
`show` may be called from any thread; `LiveView` (the `--view` of play, pose, session, teleop and
serve) lets the realtime loop hand frames over without ever waiting on the browser.
"""
from __future__ import annotations

import contextlib
import html
import io
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from controller.physics.access import ViewAccess, building, import_viser

if TYPE_CHECKING:     # the scene needs numpy and MuJoCo: imported only when a view opens
    from controller.physics.scene import HandScene

PANEL_PRE = ('<pre style="font-family: ui-monospace, monospace; font-size: 11px; line-height: 1.35; margin: 0; '
             'padding: 2px 10px 10px; '
             'white-space: pre">')
BAR = 8                        # the u bar's width in characters (panel lines of 34, 38 with the hand's)
PANEL_CHARS = 44               # what even a "medium" panel holds at 11 px (6.6 px a character, 320 px less
                               # padding): the page may draw it so before the theme's "large" arrives
HAND_RGB = (80, 130, 205)      # the hand's colour on the page (objects keep the model's)


@dataclass(frozen=True)
class Frame:
    t: float
    theta_deg: Sequence[float]                 # commanded (or rendered) joint angles, scene channel order
    u: Sequence[float] | None = None           # the spectrum at t
    active: Sequence[str] | None = ()          # constraints acting now (None: not known, e.g. serve's state)
    measured_deg: Sequence[float] | None = None   # from feedback, when playing on a hand
    label: str = ""


def _deg(value: float) -> float:
    """An angle as shown: to 0.1°, never "-0.0"."""
    return round(float(value), 1) + 0.0


def _cut(line: str) -> str:
    return line if len(line) <= PANEL_CHARS else line[: PANEL_CHARS - 3] + "..."


def panel_text(channels: Sequence[str], frame: Frame) -> str:
    """The spectrum panel: one line per channel, then the active constraints (monospace)."""
    lines = [f"t = {frame.t:7.2f} s", *([_cut(frame.label)] if frame.label else []), ""]
    for i, ch in enumerate(channels):
        u = frame.u[i] if frame.u is not None else None
        bar = "" if u is None else "#" * round(max(0.0, min(1.0, u)) * BAR)
        ustr = "      " if u is None else f"u {u:4.2f}"
        if frame.measured_deg is None:
            line = f"{ch:10s} {ustr} {bar:<{BAR}s} {_deg(frame.theta_deg[i]):6.1f}°"
        else:          # the hand's angle beside the commanded one instead of the bar (the hand shows it)
            line = f"{ch:10s} {ustr} {_deg(frame.theta_deg[i]):6.1f}° hand {_deg(frame.measured_deg[i]):6.1f}°"
        lines.append(line)
    if frame.active is not None:
        lines += ["", "active constraints:" if frame.active else "active constraints: none"]
        lines += [_cut(f"  {name}") for name in frame.active]
    return "\n".join(lines)


class HandViewer:
    """A viser server showing one hand; `url` to open, `show(frame)` to move it, `close()`."""

    def __init__(self, scene: HandScene, port: int = 8080, title: str = "handctl",
                 access: ViewAccess | None = None) -> None:
        viser = import_viser()
        import trimesh

        self.scene = scene
        self.access = access or ViewAccess()
        with building(self.access), contextlib.redirect_stdout(io.StringIO()):   # viser prints a banner; handctl the URL
            self.server = server = viser.ViserServer(host="127.0.0.1", port=port, label=title, verbose=False)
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
        # the title is the panel's label already; the panel is as wide as its longest line (with the hand's
        # angles too: "large"), nothing above the spectrum
        server.gui.configure_theme(control_width="large", show_share_button=False)
        self.panel = server.gui.add_html(self._code(panel_text(scene.channels, Frame(0.0, [0.0] * len(
            scene.channels)))))
        self._lock = threading.Lock()

    @staticmethod
    def _code(text: str) -> str:
        """The panel as preformatted HTML in a size that fits the panel's width (PANEL_CHARS)."""
        return PANEL_PRE + html.escape(text) + "</pre>"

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
        from controller.physics.mjcf import describe_setup, hand_channels, hand_side
        from controller.physics.scene import HandScene

        self.channels = hand_channels(setup.hand)
        self.viewer = HandViewer(HandScene(describe_setup(setup, hand_side(setup, None)), self.channels), port,
                                 title=title, access=access)
        self.label = label
        self._u = setup.hand.kinematics.u_from_theta_tick
        # until the first frame: the hand at rest, saying so (never an empty panel while a hand starts)
        u0 = [float(x) for x in setup.hand.u0]
        self.viewer.show(Frame(0.0, list(setup.hand.kinematics.theta_deg_tick(u0)), u0, None, None,
                               "starting the hand..."))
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
