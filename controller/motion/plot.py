"""The paper-style figure of a motion: its multi-curve spectrum, joint angles, and stick-finger strip.

Three rows, as in the seed paper: (1) the spectrum, u of every channel the motion writes over time
(figs. 4, 5, 10a, 11a); (2) the joint angles after the dip rule and constraints, with the spans where
a constraint acted shaded (and the angle the curve asked for dashed where it was held back);
(3) side views of the moving fingers at a few instants (fig. 8), drawn with the bone ratios 5:3:2 of
each finger's length L. Channels are grouped by finger: one colour per finger, one line style per
joint. matplotlib is the optional ``[plot]`` extra and is imported only here, only when plotting.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from controller.errors import UserError
from controller.extras import missing_extra
from controller.motion.gesture import Gesture
from controller.motion.render import Rendered
from controller.names import CHANNEL_INDEX, CHANNELS, FINGERS, joints_of

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.gridspec import GridSpec

    from controller.model.hand import HandModel
    from controller.motion.load import Motion

FINGER_COLOURS = {"thumb": "#7b3294", "index": "#1f77b4", "middle": "#2ca02c", "ring": "#ff7f0e",
                  "little": "#d62728"}
JOINT_STYLES = ("-", "--", ":")                    # proximal, middle, distal joint of a finger
SHADE_COLOURS = ("#bdbdbd", "#fdd49e", "#c6dbef", "#d9f0a3", "#fcc5c0", "#dadaeb", "#c7e9c0", "#fee391")
SNAPSHOTS = 6
# Knuckle (mcp / thumb cmc) of each finger in the side views, in units of the longest finger.
KNUCKLES = {"thumb": (-0.42, -0.32), "index": (0.0, 0.0), "middle": (0.02, 0.2), "ring": (-0.02, 0.4),
            "little": (-0.1, 0.6)}
LABEL_GAP = 0.035   # minimum spacing in u between the end-value labels of the spectrum


def _matplotlib() -> Any:
    try:
        import matplotlib
    except ModuleNotFoundError:
        raise missing_extra("plotting", "matplotlib", "plot") from None
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    return Figure


def check_output_format(path: str) -> None:
    """Refuse an output file whose extension matplotlib cannot write, before any work is done."""
    Figure = _matplotlib()
    supported = Figure().canvas.get_supported_filetypes()
    ext = path.rsplit(".", 1)[-1].lower() if "." in path else ""
    if ext not in supported:
        raise UserError(f"--out {path}: unknown image format {ext!r}; use one of: {', '.join(sorted(supported))}")


def _style(channel: str) -> tuple[str, str]:
    finger, joint = channel.split(".")
    return FINGER_COLOURS[finger], JOINT_STYLES[joints_of(finger).index(joint)]


def _width(channel: str, base: float) -> float:
    """Line width by finger: earlier fingers wider, so a curve that another finger's covers still shows
    as a coloured rim around it (fingers moving alike, as in most gestures, draw identical curves)."""
    return base * (1.0 + 0.45 * (len(FINGERS) - 1 - FINGERS.index(channel.split(".")[0])) / (len(FINGERS) - 1))


def _finger_patch(finger: str) -> Any:
    from matplotlib.lines import Line2D
    return Line2D([], [], color=FINGER_COLOURS[finger], linewidth=2.4, marker="o", markersize=3, label=finger)


def spread(values: list[float], gap: float) -> list[float]:
    """Positions for labels at ``values``: same order, at least ``gap`` apart, as close as possible."""
    order = sorted(range(len(values)), key=values.__getitem__)
    pos = [values[i] for i in order]
    for k in range(1, len(pos)):
        pos[k] = max(pos[k], pos[k - 1] + gap)
    shift = (pos[-1] - values[order[-1]]) / 2 if pos else 0.0   # centre the pushed stack
    out = [0.0] * len(values)
    for k, i in enumerate(order):
        out[i] = pos[k] - shift
    return out


def _mark_segment_ends(ax: Any, motion: Motion, given: list[str], t_end: float) -> None:
    """A dot where one segment hands over to the next (first pass), labelled when it is a simple fraction."""
    if not isinstance(motion, Gesture):      # a sequence has no segments of its own to mark
        return
    tracks, speed = motion.tracks, motion.speed
    for c in given:
        track = tracks.get(c)
        if track is None:
            continue
        colour, _ = _style(c)
        shown: set[float] = set()
        for start, seg in zip(track.starts[1:], track.segments[1:], strict=False):
            x = start / speed
            y = seg.start_value
            if x >= t_end or (seg.shape == "hold" and y in shown):
                continue
            ax.plot([x], [y], marker="o", markersize=3.5, color=colour, zorder=3)
            label = _fraction_label(y)
            if "/" in label and y not in shown:
                ax.annotate(label, (x, y), xytext=(0, 6), textcoords="offset points", ha="center", fontsize=8,
                            color=colour)
            shown.add(y)


def _fraction_label(u: float) -> str:
    """``8/11`` if u is (to 1e-6) a fraction with a small denominator, else ``0.73``."""
    frac = Fraction(u).limit_denominator(24)
    if abs(float(frac) - u) < 1e-6 and frac.denominator > 1:
        return f"{frac.numerator}/{frac.denominator}"
    return f"{u:.2f}"


def finger_geometry(hand: HandModel, finger: str) -> tuple[float, tuple[float, float, float]]:
    """(L in mm, bone lengths in mm, proximal to distal) of a finger, from the hand model."""
    spec = hand.fingers[finger]
    bones = tuple(float(b) for b in spec.bones_mm)
    return float(spec.length_mm), (bones[0], bones[1], bones[2])


def finger_points(bones: tuple[float, float, float], angles_deg: tuple[float, float, float]) -> np.ndarray:
    """Side-view joint positions (4, 2): knuckle at the origin, pointing +x, flexion bends toward -y."""
    pts = [(0.0, 0.0)]
    heading = 0.0
    for bone, angle in zip(bones, angles_deg, strict=False):
        heading -= math.radians(angle)
        x, y = pts[-1]
        pts.append((x + bone * math.cos(heading), y + bone * math.sin(heading)))
    return np.array(pts)


def moving_fingers(motion: Motion) -> list[str]:
    fingers = [f for f in FINGERS if any(f"{f}.{j}" in motion.given for j in joints_of(f))]
    return fingers or ["index"]


def plot_motion(motion: Motion, rendered: Rendered, hand: HandModel, out_path: str | IO[bytes], snapshots: int = SNAPSHOTS,
                fmt: str | None = None) -> None:
    """Draw the figure and save it to ``out_path`` (a path or a binary file; PNG, or any format
    matplotlib knows, by ``fmt`` or the path's extension)."""
    new_figure = _matplotlib()
    t = rendered.t
    fingers = moving_fingers(motion)
    shown = [c for c in CHANNELS if c.split(".")[0] in fingers]
    given = [c for c in CHANNELS if c in motion.given]

    fig = new_figure(figsize=(12.0, 9.6), dpi=100, layout="constrained")
    grid = fig.add_gridspec(3, snapshots, height_ratios=[1.0, 1.15, 0.85])
    ax_u = fig.add_subplot(grid[0, :])
    ax_th = fig.add_subplot(grid[1, :], sharex=ax_u)
    title = motion.name + (f" — {motion.description}" if motion.description else "")
    fig.suptitle(title if len(title) < 120 else title[:117] + "...", fontsize=13)
    _spectrum_row(ax_u, motion, rendered, given)
    _constraint_spans(ax_th, rendered)
    _angles_row(ax_th, rendered, shown)
    instants = np.linspace(t[0], t[-1], snapshots)
    for x in instants:
        for ax in (ax_u, ax_th):
            ax.axvline(x, color="0.5", linewidth=0.6, linestyle=(0, (2, 3)))
    _stick_row(fig, grid, rendered, hand, fingers, instants)
    fig.legend(handles=[_finger_patch(f) for f in FINGERS], loc="lower right", ncol=5, fontsize=8,
               frameon=False)
    fig.savefig(out_path, format=fmt)


def _clipped(after: np.ndarray, asked: np.ndarray, tol: float) -> bool:
    """Whether a channel's curve after the constraints leaves the one asked for by more than ``tol``."""
    return bool(np.max(np.abs(after - asked)) > tol)


def _spectrum_row(ax_u: Axes, motion: Motion, rendered: Rendered, given: list[str]) -> None:
    """Row 1: u of every channel the motion writes, its end value labelled, thin where constraints clipped it."""
    t = rendered.t
    ends = [float(rendered.u_desired[-1, CHANNEL_INDEX[c]]) for c in given]
    for c, end, y in zip(given, ends, spread(ends, LABEL_GAP), strict=False):
        colour, style = _style(c)
        col = CHANNEL_INDEX[c]
        ax_u.plot(t, rendered.u_desired[:, col], color=colour, linestyle=style, linewidth=_width(c, 2.0), label=c)
        if _clipped(rendered.u[:, col], rendered.u_desired[:, col], 1e-4):
            ax_u.plot(t, rendered.u[:, col], color=colour, linestyle=style, linewidth=0.9, alpha=0.6)
        ax_u.annotate(_fraction_label(end), (t[-1], y), xytext=(4, 0), textcoords="offset points",
                      va="center", fontsize=8, color=colour)
    _mark_segment_ends(ax_u, motion, given, float(t[-1]))
    if not given:
        ax_u.text(0.5, 0.5, "every channel holds the open hand (u0)", transform=ax_u.transAxes, ha="center")
    ax_u.set_ylim(-0.02, 1.02)
    ax_u.set_ylabel("contraction u (normalized)")
    clipped_u = any(_clipped(rendered.u[:, CHANNEL_INDEX[c]], rendered.u_desired[:, CHANNEL_INDEX[c]], 1e-4)
                    for c in given)
    ax_u.set_title("multi-curve spectrum (channels the motion writes)"
                   + ("; thin: u after constraints" if clipped_u else ""), fontsize=10, loc="left")
    ax_u.grid(True, alpha=0.3)
    if given:
        ax_u.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)


def _constraint_spans(ax_th: Axes, rendered: Rendered) -> None:
    """Shade the time spans where each constraint acted (one colour per constraint, labelled once)."""
    if not rendered.names:
        return
    t = rendered.t
    acted = rendered.acted
    labelled = 0
    for k in np.flatnonzero(acted.any(axis=0))[: len(SHADE_COLOURS)]:
        colour = SHADE_COLOURS[labelled % len(SHADE_COLOURS)]
        active = acted[:, k].astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], active, [0]])))
        handle = None
        for a, b in zip(edges[::2], edges[1::2], strict=False):
            t0 = t[a]
            t1 = t[min(b, len(t) - 1)]
            handle = ax_th.axvspan(t0, t1 if t1 > t0 else t0 + 1e-3, color=colour, alpha=0.45, linewidth=0)
        if handle is not None:
            handle.set_label(f"active: {rendered.names[k]}")
            labelled += 1


def _angles_row(ax_th: Axes, rendered: Rendered, shown: list[str]) -> None:
    """Row 2: the joint angles of the moving fingers, thin where the curve asked for more than they got."""
    t = rendered.t
    for c in shown:
        colour, style = _style(c)
        col = CHANNEL_INDEX[c]
        ax_th.plot(t, rendered.theta[:, col], color=colour, linestyle=style, linewidth=_width(c, 1.8),
                   label=f"{c} θ")
        asked = rendered.theta_desired[:, col]
        if _clipped(asked, rendered.theta[:, col], 0.05):
            ax_th.plot(t, asked, color=colour, linestyle=style, linewidth=0.8, alpha=0.5)
    ax_th.set_xlabel("time t (s)")
    ax_th.set_ylabel("joint angle θ (degrees, flexion +)")
    held = any(_clipped(rendered.theta_desired[:, CHANNEL_INDEX[c]], rendered.theta[:, CHANNEL_INDEX[c]], 0.05)
               for c in shown)
    ax_th.set_title("joint angles after the dip rule (dip = 2/3 pip) and constraints"
                    + ("; thin: what the curve asked for" if held else ""), fontsize=10, loc="left")
    ax_th.grid(True, alpha=0.3)
    lines, labels = ax_th.get_legend_handles_labels()
    ax_th.legend(lines, labels, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False, ncol=1)


def _stick_row(fig: Figure, grid: GridSpec, rendered: Rendered, hand: HandModel, fingers: list[str],
               instants: np.ndarray) -> None:
    """Row 3: stick fingers at a few instants, all five, knuckles staggered so that none hides another."""
    t = rendered.t
    geometry = {f: finger_geometry(hand, f) for f in FINGERS}
    scale = max(length for length, _ in geometry.values())
    for k, when in enumerate(instants):
        ax = fig.add_subplot(grid[2, k])
        row = int(np.argmin(np.abs(t - when)))
        for f in reversed(FINGERS):                     # little at the back, thumb in front
            _, bones = geometry[f]
            a0, a1, a2 = (float(rendered.theta[row, CHANNEL_INDEX[f"{f}.{j}"]]) for j in joints_of(f))
            _draw_finger(ax, f, bones, (a0, a1, a2), scale, f in fingers)
        ax.set_xlim(-0.55 * scale, 1.1 * scale)
        ax.set_ylim(-0.95 * scale, 0.75 * scale)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"t = {t[row]:.2f} s", fontsize=9)
        if k == 0:
            ax.set_ylabel("side view, palm down\n(thumb front, little back)", fontsize=8)


def _draw_finger(ax: Axes, finger: str, bones: tuple[float, float, float], angles: tuple[float, float, float],
                 scale: float, moving: bool) -> None:
    """One side-view finger from its knuckle (with a grey palm line to it); a still finger drawn faint."""
    bx, by = KNUCKLES[finger]
    # shift the finger to its base (element-wise: finger_points is an array)
    pts = np.add(finger_points(bones, angles), (bx * scale, by * scale))
    ax.plot([-0.5 * scale, bx * scale], [by * scale, by * scale], color="0.8", linewidth=3,
            solid_capstyle="round", zorder=1)
    ax.plot(pts[:, 0], pts[:, 1], color=FINGER_COLOURS[finger], linewidth=2.4 if moving else 1.4,
            alpha=1.0 if moving else 0.55, marker="o", markersize=3.2 if moving else 2.0, zorder=2)


def plot_recording(title: str, t: np.ndarray, theta: dict[str, np.ndarray], u: dict[str, np.ndarray],
                   out_path: str | IO[bytes], fmt: str | None = None) -> None:
    """A recording (or a render or play CSV) over time: the contraction u of each recorded channel
    (what the hand needs for its angles) above its joint angle, one line per channel in the figure's
    colours; saved like ``plot_motion``."""
    new_figure = _matplotlib()
    fig = new_figure(figsize=(12.0, 7.2), dpi=100, layout="constrained")
    ax_u = fig.add_subplot(2, 1, 1)
    ax_th = fig.add_subplot(2, 1, 2, sharex=ax_u)
    fig.suptitle(title if len(title) < 120 else title[:117] + "...", fontsize=13)
    for c, values in u.items():
        colour, style = _style(c)
        ax_u.plot(t, values, color=colour, linestyle=style, linewidth=_width(c, 1.6), label=c)
    for c, values in theta.items():
        colour, style = _style(c)
        ax_th.plot(t, values, color=colour, linestyle=style, linewidth=_width(c, 1.6), label=f"{c} θ")
    ax_u.set_ylim(-0.02, 1.02)
    ax_u.set_ylabel("contraction u (normalized)")
    ax_u.set_title("contraction u of the recorded angles (through the hand model)", fontsize=10, loc="left")
    ax_th.set_xlabel("time t (s)")
    ax_th.set_ylabel("joint angle θ (degrees, flexion +)")
    ax_th.set_title("recorded joint angles", fontsize=10, loc="left")
    for ax in (ax_u, ax_th):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    fig.savefig(out_path, format=fmt)
