"""Human joint angles → a hand's channels: the ``retarget:`` section of a hand config.

Per channel of the hand (its joints, ``hand.channels``)::

    command = clamp(scale · human[from] + offset_deg, min_deg, max_deg)

then the hand's constraints (static limits and coupling bounds, controller/model/constraints.py) make
the posture feasible: an impossible human pose becomes the nearest feasible one in the constraints'
own sense. ``from`` names the human angle (controller/teleop/layout.py ``ANGLES``; default: the
channel's own name) or ``none`` for a joint a camera cannot see (a wrist): that channel holds
``rest_deg``. Defaults: scale 1, offset 0 (``thumb.abd``: +40°, ``DEFAULT_OFFSET_DEG``), the clamp is
the joint's static range — the human angle is the robot angle, right for configs/hand.yaml (same
joints, 0 = straight, flexion positive) and for hands with abduction (ORCA v2).

The section is inline or a file name relative to the hand config (``retarget: hand.retarget.yaml``,
what ``handctl retarget`` writes)::

    retarget:
      filter: {min_cutoff_hz: 1.5, beta: 0.03, d_cutoff_hz: 1.0}   # One Euro (controller/teleop/filter.py)
      min_score: 0.5                # frames the detector is less sure of are dropped as outliers
      channels:
        index.mcp: {scale: 1.1, offset_deg: -3, max_deg: 80}
        wrist.flex: {from: none, rest_deg: 0}
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from controller.formats.fields import Fields
from controller.formats.yamlio import load_file
from controller.teleop.filter import FilterParams
from controller.teleop.layout import ANGLE_INDEX, ANGLES

if TYPE_CHECKING:
    from controller.model.hand import HandModel

DEFAULT_MIN_SCORE = 0.5
# A relaxed thumb's metacarpal lies about 40° from the palm's long axis, on the thumb side, which the
# abduction convention (positive toward the little finger) reads as about −40°; a hand's thumb.abd
# is 0 there (an estimate from typical hand proportions, not measured).
DEFAULT_OFFSET_DEG = {"thumb.abd": 40.0}
MAX_SCALE = 10.0
_CHANNEL_FIELDS = ("from", "scale", "offset_deg", "min_deg", "max_deg", "rest_deg")


def hand_channels(hand: HandModel) -> tuple[str, ...]:
    """The hand's channels (its joints in the config's order)."""
    return hand.channels


@dataclass(frozen=True)
class ChannelMap:
    channel: str
    source: str | None          # a name of ANGLES, or None: held at rest_deg
    scale: float
    offset_deg: float
    min_deg: float
    max_deg: float
    rest_deg: float


@dataclass(frozen=True)
class Retarget:
    """The retargeting of one hand, as arrays over its channels."""

    channels: tuple[ChannelMap, ...]
    filter: FilterParams
    min_score: float
    source: str
    _src: np.ndarray = field(init=False, repr=False, compare=False)
    _seen: np.ndarray = field(init=False, repr=False, compare=False)
    _k: np.ndarray = field(init=False, repr=False, compare=False)
    _off: np.ndarray = field(init=False, repr=False, compare=False)
    _lo: np.ndarray = field(init=False, repr=False, compare=False)
    _hi: np.ndarray = field(init=False, repr=False, compare=False)
    _rest: np.ndarray = field(init=False, repr=False, compare=False)
    _tick: list[tuple[int, float, float, float, float, float]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        chans = self.channels
        arrays = {
            "_src": np.array([ANGLE_INDEX[c.source] if c.source is not None else 0 for c in chans], dtype=int),
            "_seen": np.array([c.source is not None for c in chans], dtype=bool),
            "_k": np.array([c.scale for c in chans], dtype=float),
            "_off": np.array([c.offset_deg for c in chans], dtype=float),
            "_lo": np.array([c.min_deg for c in chans], dtype=float),
            "_hi": np.array([c.max_deg for c in chans], dtype=float),
            "_rest": np.array([c.rest_deg for c in chans], dtype=float),
        }
        for name, value in arrays.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_tick", [(ANGLE_INDEX[c.source] if c.source is not None else -1, c.scale,
                                            c.offset_deg, c.min_deg, c.max_deg, c.rest_deg) for c in chans])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.channel for c in self.channels)

    def apply(self, human: np.ndarray) -> np.ndarray:
        """``(N, len(ANGLES))`` human angles → ``(N, channels)`` commands before constraints."""
        h = np.asarray(human, dtype=float)
        out = np.where(self._seen, h[..., self._src] * self._k + self._off, self._rest)
        return np.clip(out, self._lo, self._hi)

    def apply_tick(self, human: list[float]) -> list[float]:
        """One frame of ``apply``, in plain floats."""
        out = []
        for src, k, off, lo, hi, rest in self._tick:
            v = rest if src < 0 else k * human[src] + off
            out.append(lo if v < lo else hi if v > hi else v)
        return out

    def with_scales(self, fitted: dict[str, tuple[float, float]]) -> Retarget:
        """A copy with ``{channel: (scale, offset_deg)}`` replaced (what the calibration fits)."""
        chans = tuple(replace(c, scale=fitted[c.channel][0], offset_deg=fitted[c.channel][1])
                      if c.channel in fitted else c for c in self.channels)
        return replace(self, channels=chans)


def load_retarget(hand: HandModel, path: str | os.PathLike[str] | None = None) -> Retarget:
    """The hand's retargeting: ``path`` if given, else its config's ``retarget:`` section (inline or a
    file), else the defaults."""
    if path is not None:
        name = os.fspath(path)
        return parse_retarget(load_file(name), name, hand)
    section = hand.config.retarget
    return parse_retarget(section.data, section.source, hand)


def parse_retarget(data: Any, source: str, hand: HandModel) -> Retarget:
    """Check a ``retarget:`` mapping against the hand's channels and limits."""
    f = Fields(data if data is not None else {}, source, "retarget section")
    f.reject_unknown(("filter", "min_score", "channels"))
    params = FilterParams()
    if f.has("filter"):
        ff = f.mapping("filter", what="retarget filter")
        ff.reject_unknown(("min_cutoff_hz", "beta", "d_cutoff_hz", "enabled"))
        params = FilterParams(ff.number("min_cutoff_hz", params.min_cutoff_hz, lo=0.0, lo_open=True, hi=1000.0),
                              ff.number("beta", params.beta, lo=0.0, hi=100.0),
                              ff.number("d_cutoff_hz", params.d_cutoff_hz, lo=0.0, lo_open=True, hi=1000.0),
                              ff.boolean("enabled", True))
    min_score = f.number("min_score", DEFAULT_MIN_SCORE, lo=0.0, hi=1.0)
    names = hand_channels(hand)
    lo_all = [float(v) for v in hand.theta_min_deg]
    hi_all = [float(v) for v in hand.theta_max_deg]
    given = f.mapping("channels", {}, what="retarget channels") if f.has("channels") else None
    if given is not None:
        for key in given.data:
            if key not in names:
                raise given.error(f"unknown channel {key!r}; this hand's channels are: {', '.join(names)}", key)
    maps = []
    for i, ch in enumerate(names):
        lo, hi = lo_all[i], hi_all[i]
        default_from = ch if ch in ANGLE_INDEX else None
        default_offset = DEFAULT_OFFSET_DEG.get(ch, 0.0)
        if given is None or not given.has(ch):
            maps.append(ChannelMap(ch, default_from, 1.0, default_offset, lo, hi, min(max(0.0, lo), hi)))
            continue
        cf = given.mapping(ch, what=f"retarget of {ch}")
        cf.reject_unknown(_CHANNEL_FIELDS)
        src: str | None = default_from
        if cf.has("from"):
            name = cf.string("from")
            if name == "none":
                src = None
            elif name not in ANGLE_INDEX:
                raise cf.error(f"from: {name!r} is not a measured angle; expected none or one of: {', '.join(ANGLES)}",
                               "from")
            else:
                src = name
        scale = cf.number("scale", 1.0, lo=-MAX_SCALE, hi=MAX_SCALE)
        offset = cf.number("offset_deg", default_offset, lo=-180.0, hi=180.0)
        cmin = cf.number("min_deg", lo)
        cmax = cf.number("max_deg", hi)
        if cmin < lo or cmax > hi or cmin > cmax:
            raise cf.error(f"clamp [{cmin:g}, {cmax:g}] must lie within {ch}'s static range [{lo:g}, {hi:g}] and "
                           f"not be empty", "min_deg" if cf.has("min_deg") else "max_deg")
        rest = cf.number("rest_deg", min(max(0.0, cmin), cmax))
        if not cmin <= rest <= cmax:
            raise cf.error(f"rest_deg {rest:g} is outside the clamp [{cmin:g}, {cmax:g}]", "rest_deg")
        if src is None and cf.has("scale"):
            raise cf.error("scale has no effect on a channel with from: none (it holds rest_deg)", "scale")
        maps.append(ChannelMap(ch, src, scale, offset, cmin, cmax, rest))
    return Retarget(tuple(maps), params, min_score, source)


# ---------------------------------------------------------------------------------------- calibration
MIN_SPAN_DEG = 10.0     # a human angle that moves less between the open hand and the fist cannot set a scale


@dataclass(frozen=True)
class ScaleFit:
    """What the open-hand / fist calibration found per channel."""

    fitted: dict[str, tuple[float, float]]     # channel -> (scale, offset_deg)
    human_open: dict[str, float]
    human_fist: dict[str, float]
    robot_open: dict[str, float]
    robot_fist: dict[str, float]
    skipped: dict[str, str]                     # channel -> why it kept its scale


def fit_scales(open_angles: np.ndarray, fist_angles: np.ndarray, retarget: Retarget, hand: HandModel) -> ScaleFit:
    """Per flexion channel, the scale and offset that map the human open hand to the robot's open hand
    (every joint at its rest) and the human fist to the robot's fist (every flexion joint at its static
    maximum, made feasible by the hand's constraints). Medians over each clip's frames."""
    h_open = np.nanmedian(open_angles, axis=0)
    h_fist = np.nanmedian(fist_angles, axis=0)
    names = retarget.names
    is_flex = [not ch.endswith(".abd") and c.source is not None and not c.source.endswith(".abd")
               for ch, c in zip(names, retarget.channels, strict=True)]
    rest = [c.rest_deg for c in retarget.channels]
    fist = [c.max_deg if flex else c.rest_deg for c, flex in zip(retarget.channels, is_flex, strict=True)]
    rest = list(hand.constraints.apply_tick(rest)[0])
    fist = list(hand.constraints.apply_tick(fist)[0])
    fitted: dict[str, tuple[float, float]] = {}
    skipped: dict[str, str] = {}
    out_open: dict[str, float] = {}
    out_fist: dict[str, float] = {}
    for i, c in enumerate(retarget.channels):
        if not is_flex[i] or c.source is None:
            skipped[c.channel] = "not a flexion joint seen by the camera"
            continue
        src = ANGLE_INDEX[c.source]
        a, b = float(h_open[src]), float(h_fist[src])
        out_open[c.channel], out_fist[c.channel] = a, b
        if not (math.isfinite(a) and math.isfinite(b)):
            skipped[c.channel] = "no frame with a hand in a clip"
            continue
        if b - a < MIN_SPAN_DEG:
            skipped[c.channel] = (f"the human {c.source} moved {b - a:.1f}° from the open hand to the fist "
                                  f"(< {MIN_SPAN_DEG:g}°)")
            continue
        scale = (fist[i] - rest[i]) / (b - a)
        scale = max(-MAX_SCALE, min(MAX_SCALE, scale))
        fitted[c.channel] = (scale, rest[i] - scale * a)
    return ScaleFit(fitted, out_open, out_fist, dict(zip(names, rest, strict=True)),
                    dict(zip(names, fist, strict=True)), skipped)


def retarget_yaml(retarget: Retarget, header: str) -> str:
    """A retarget file (the section's contents) holding every channel's mapping."""
    p = retarget.filter
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"filter: {{min_cutoff_hz: {p.min_cutoff_hz:g}, beta: {p.beta:g}, d_cutoff_hz: {p.d_cutoff_hz:g}"
              f"{'' if p.enabled else ', enabled: false'}}}",
              f"min_score: {retarget.min_score:g}", "channels:"]
    for c in retarget.channels:
        if c.source is None:
            lines.append(f"  {c.channel}: {{from: none, min_deg: {c.min_deg:g}, max_deg: {c.max_deg:g}, "
                         f"rest_deg: {c.rest_deg:g}}}")
            continue
        lines.append(f"  {c.channel}: {{from: {c.source}, scale: {c.scale:.4f}, offset_deg: {c.offset_deg:.3f}, "
                     f"min_deg: {c.min_deg:g}, max_deg: {c.max_deg:g}, rest_deg: {c.rest_deg:g}}}")
    return "\n".join(lines) + "\n"

