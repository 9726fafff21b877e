"""Write a fitted spectrum as a gesture file, and check it by rendering it back.

The file is an ordinary gesture (docs/architecture.md "Gesture file format"), written in the end-point
form, with each family's keys (``controller.motion.families``): the first segment of each channel states
its start value (``from``, a hold's ``value``), every later one starts where the previous ended, so the
curve is continuous by construction. Comments record where it came from and how well it
fits: ε of eq. (9) per channel, the largest joint-angle difference after rendering the file through the
hand's pose pipeline (kinematics, dip rule, constraints), and which joints the recording lacked.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from controller.fit.segments import FAMILIES, RecordingFit, channel_index, epsilon
from controller.model.posture import UNCLASSIFIED, classify_hand
from controller.names import CHANNELS, FINGERS

if TYPE_CHECKING:
    from controller.fit.recording import Recording
    from controller.model.hand import HandModel


@dataclass
class RenderCheck:
    """The fitted file rendered at the recording's sample times, compared with the recording."""

    max_abs_deg: dict[str, float]      # per recorded channel
    eps_rendered: dict[str, float]     # eq. (9) of the rendered u against the measured u
    final: dict[str, str]              # posture letters of the rendered final posture


def _num(value: float, digits: int = 6) -> str:
    """``digits`` significant digits, always positional (YAML 1.1 reads ``1e-05`` as a string)."""
    return np.format_float_positional(float(value), precision=digits, unique=False, fractional=False, trim="-")


def _time(value: float) -> str:
    """Seconds to 0.1 ms, without trailing zeros."""
    text = f"{value:.4f}".rstrip("0").rstrip(".")
    return text or "0"


def _segment_lines(fit: RecordingFit, channel: str) -> list[str]:
    out = []
    segs = fit.channels[channel].segments
    # Round the breakpoints once, then take differences, so the durations add up exactly.
    bounds = [round(seg.start, 4) for seg in segs] + [round(segs[-1].start + segs[-1].duration, 4)]
    for k, seg in enumerate(segs):
        duration = max(bounds[k + 1] - bounds[k], 1e-4)
        form = FAMILIES[seg.family].form       # the keys of the family's end-point form
        parts = [f"shape: {seg.family}"]
        if k == 0:
            parts.append(f"{form.start_key}: {_num(min(max(seg.a, 0.0), 1.0))}")
        if form.end_key is not None:
            parts.append(f"{form.end_key}: {_num(min(max(seg.b, 0.0), 1.0))}")
        param = form.file_parameter(seg.q, duration)
        if param is not None:
            parts.append(f"{param[0]}: {_num(param[1])}")
        parts.append(f"duration: {_time(duration)}")
        out.append("    - {" + ", ".join(parts) + "}")
    return out


def gesture_text(fit: RecordingFit, name: str, description: str, hand_source: str,
                 check: RenderCheck | None = None) -> str:
    """The gesture file for ``fit``; with ``check``, also its final posture and render comparison."""
    lines = [
        f"# Fitted by `handctl fit` from {fit.source} ({fit.samples} samples over {fit.duration:.3f} s).",
        f"# Spectrum time 0 is the recording's first sample (t = {fit.t0:g} s). Hand: {hand_source}.",
        f"# Tolerance: mean joint-angle error ≤ {fit.tolerance:g}° per segment (raised where the recording's noise",
        "# needs it). ε is the paper's eq. (9) on u: mean |u_measured − u_fitted| / max(|u_measured|, 0.05).",
    ]
    for note in fit.missing_note():
        lines.append(f"# {note}")
    for channel, count in fit.clipped.items():
        lines.append(f"# {channel}: {count} sample(s) outside the hand's range were clipped to it before fitting.")
    lines.append(f"name: {name}")
    lines.append(f"description: {_yaml_string(description)}")
    if check is not None:
        final = {f: v for f, v in check.final.items() if v != UNCLASSIFIED}
        if final:
            lines.append("final: {" + ", ".join(f"{f}: {final[f]}" for f in FINGERS if f in final) + "}")
        unclassified = [f for f, v in check.final.items() if v == UNCLASSIFIED]
        if unclassified:
            lines.append(f"# final posture left out for {', '.join(unclassified)}: between extended and flexed")
    lines.append("channels:")
    for channel, cf in fit.channels.items():   # the hand's order
        families = ", ".join(seg.family for seg in cf.segments)
        n = len(cf.segments)
        comment = (f"  # {channel}: {n} segment{'s' if n != 1 else ''} ({families}); ε {100 * cf.eps:.2f}%, "
                   f"angle error mean {cf.mean_deg:.2f}° max {cf.max_deg:.2f}°")
        if check is not None:
            comment += f"; rendered back: max {check.max_abs_deg[channel]:.2f}°"
        lines.append(comment)
        for note in cf.notes:
            lines.append(f"  #   {note}")
        lines.append(f"  {channel}:")
        lines.extend(_segment_lines(fit, channel))
    return "\n".join(lines) + "\n"


def _yaml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def render_check(text: str, source: str, fit: RecordingFit, recording: Recording, hand: HandModel) -> RenderCheck:
    """Load the written gesture through the real loader and pose pipeline and compare it with the
    recording at the recording's own sample times."""
    from controller.formats.yamlio import loads
    from controller.model.pose import Pose
    from controller.motion.gesture import parse_gesture

    gesture = parse_gesture(loads(text, source), source, hand)
    pose = Pose(hand, gesture.given)
    times = recording.t - fit.t0
    u = gesture.sample_many(times)
    theta, _active = pose.theta_deg_many(u)
    rendered_u = np.asarray(hand.kinematics.u_from_theta(theta), dtype=float)
    index = channel_index(hand)
    max_abs: dict[str, float] = {}
    eps: dict[str, float] = {}
    for channel in fit.channels:
        i = index[channel]
        measured = np.clip(recording.theta_deg[channel], hand.theta_min_deg[i], hand.theta_max_deg[i])
        max_abs[channel] = float(np.max(np.abs(theta[:, i] - measured)))
        eps[channel] = epsilon(fit.u[channel], rendered_u[:, i])
    final_theta, _ = pose.theta_deg_tick(gesture.sample(gesture.duration))
    channels = hand.channels or CHANNELS
    return RenderCheck(max_abs, eps, classify_hand(final_theta, hand.theta_max_deg.tolist(), channels))


def default_name(out_path: str) -> str:
    return os.path.splitext(os.path.basename(out_path))[0] or "fitted"
