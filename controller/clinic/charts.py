"""Charts drawn on the server as SVG: nothing to fetch, nothing to run in the browser, the same in a PDF.

``rom_charts`` draws one chart per finger: the highest angle each session reached per joint (solid)
and the lowest (dashed), over the patient's sessions, titled with the change from the first session
to the last. ``bar_chart`` draws one bar per item (reversals per session, adherence per week).
"""
from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.names import CHANNELS, FINGERS

JOINT_COLOURS = {"mcp": "#1f4e9c", "pip": "#2a9d3c", "dip": "#c2571a", "cmc": "#6b3fa0", "ip": "#c2571a",
                 "abd": "#777777"}
WIDTH, HEIGHT = 420, 200
LEFT, RIGHT, TOP, BOTTOM = 42, 12, 38, 28


@dataclass(frozen=True)
class Chart:
    title: str
    svg: str


def _nice_range(lo: float, hi: float) -> tuple[float, float, float]:
    """Axis bounds and tick step around [lo, hi]."""
    if hi - lo < 1e-9:
        lo, hi = lo - 5, hi + 5
    span = hi - lo
    step = 10 ** math.floor(math.log10(span / 4))
    for m in (1, 2, 5, 10):
        if span / (step * m) <= 6:
            step *= m
            break
    return math.floor(lo / step) * step, math.ceil(hi / step) * step, step


def _frame(x_max: int, y_lo: float, y_hi: float, step: float, unit: str, title: str, xlabel: str = "") -> list[str]:
    w, h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" width="{WIDTH}" height="{HEIGHT}" '
           f'role="img" aria-label="{html.escape(title)}" font-family="sans-serif" font-size="11">',
           f'<text x="{LEFT}" y="16" font-size="13" font-weight="bold">{html.escape(title)}</text>',
           f'<rect x="{LEFT}" y="{TOP}" width="{w}" height="{h}" fill="#fafafa" stroke="#999"/>']
    v = y_lo
    while v <= y_hi + 1e-9:
        y = TOP + h - (v - y_lo) / (y_hi - y_lo) * h
        out.append(f'<line x1="{LEFT}" x2="{LEFT + w}" y1="{y:.1f}" y2="{y:.1f}" stroke="#e2e2e2"/>')
        out.append(f'<text x="{LEFT - 4}" y="{y + 4:.1f}" text-anchor="end">{v:g}{unit}</text>')
        v += step
    out.append(f'<text x="{LEFT + w / 2:.0f}" y="{HEIGHT - 6}" text-anchor="middle">'
               f'{html.escape(xlabel or f"sessions 1 to {x_max}")}</text>')
    return out


def _xy(n: int, v: float, x_max: int, y_lo: float, y_hi: float) -> tuple[float, float]:
    w, h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM
    x = LEFT + (w / 2 if x_max <= 1 else (n - 1) / (x_max - 1) * w)
    return x, TOP + h - (v - y_lo) / (y_hi - y_lo) * h


def rom_charts(trend: dict[str, list[tuple[int, float, float]]], sessions: int) -> list[Chart]:
    """One chart per finger with data; ``trend`` is ``history.trend``'s (session number, lo, hi) per joint."""
    charts = []
    by_finger: dict[str, list[str]] = {}
    for joint in trend:
        by_finger.setdefault(joint.split(".")[0], []).append(joint)
    order = [f for f in FINGERS if f in by_finger] + sorted(f for f in by_finger if f not in FINGERS)
    for finger in order:
        joints = sorted(by_finger[finger], key=lambda j: (CHANNELS.index(j) if j in CHANNELS else len(CHANNELS), j))
        values = [v for j in joints for _, lo, hi in trend[j] for v in (lo, hi)]
        y_lo, y_hi, step = _nice_range(min(values), max(values))
        changes = []
        for j in joints:
            pts = trend[j]
            first, last = pts[0][2], pts[-1][2]
            changes.append(f"{j.split('.', 1)[1]} {last:.0f}° ({last - first:+.0f}°)")
        title = f"{finger}: " + ", ".join(changes)
        out = _frame(max(1, sessions), y_lo, y_hi, step, "°", title)
        for k, j in enumerate(joints):
            colour = JOINT_COLOURS.get(j.split(".", 1)[1], "#333")
            hi_pts = " ".join("{:.1f},{:.1f}".format(*_xy(n, hi, sessions, y_lo, y_hi)) for n, _, hi in trend[j])
            lo_pts = " ".join("{:.1f},{:.1f}".format(*_xy(n, lo, sessions, y_lo, y_hi)) for n, lo, _ in trend[j])
            out.append(f'<polyline points="{hi_pts}" fill="none" stroke="{colour}" stroke-width="2"/>')
            out.append(f'<polyline points="{lo_pts}" fill="none" stroke="{colour}" stroke-width="1" '
                       f'stroke-dasharray="4 3"/>')
            if len(trend[j]) == 1:
                x, y = _xy(trend[j][0][0], trend[j][0][2], sessions, y_lo, y_hi)
                out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{colour}"/>')
            lx = LEFT + 70 * k
            out.append(f'<rect x="{lx}" y="22" width="18" height="3" fill="{colour}"/>'
                       f'<text x="{lx + 22}" y="27">{html.escape(j.split(".", 1)[1])}</text>')
        out.append(f'<text x="{WIDTH - RIGHT}" y="27" text-anchor="end" fill="#555">solid: highest, dashed: lowest</text>')
        out.append("</svg>")
        charts.append(Chart(title, "\n".join(out)))
    return charts


def bar_chart(values: Sequence[float], title: str, unit: str = "", colour: str = "#c2571a",
              targets: Sequence[float] | None = None, xlabel: str = "") -> Chart:
    """One bar per value (and a target tick per bar when given), e.g. reversals per session."""
    top = max([1.0, *values, *(targets or [])])
    y_lo, y_hi, step = _nice_range(0.0, top)
    y_lo = 0.0
    n = max(1, len(values))
    out = _frame(n, y_lo, y_hi, step, unit, title, xlabel)
    w, h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM
    slot = w / n
    bar = max(1.0, slot * 0.7)
    for i, v in enumerate(values):
        x = LEFT + i * slot + (slot - bar) / 2
        bh = v / (y_hi - y_lo) * h
        out.append(f'<rect x="{x:.1f}" y="{TOP + h - bh:.1f}" width="{bar:.1f}" height="{bh:.1f}" fill="{colour}"/>')
        if targets is not None and i < len(targets):
            ty = TOP + h - targets[i] / (y_hi - y_lo) * h
            out.append(f'<line x1="{x:.1f}" x2="{x + bar:.1f}" y1="{ty:.1f}" y2="{ty:.1f}" stroke="#111" '
                       f'stroke-width="2"/>')
    out.append("</svg>")
    return Chart(title, "\n".join(out))
