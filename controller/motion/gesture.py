"""Gesture (spectrum) files → :class:`Gesture` (docs/architecture.md "Gesture (spectrum) file format").

A gesture is one curve track per channel it writes; every other channel holds the hand's open-hand
contraction u0. This module only reads and checks the file and samples the curves: turning u into
joint angles (kinematics, the dip rule, constraints) is ``controller.model.pose``. Which shapes a
segment may name, their keys and defaults, come from ``controller.motion.families``.

Every problem in the file is a ``UserError`` naming the file and line. A curve whose parameters take it
outside [0, 1] part-way is clamped and reported in ``Gesture.warnings`` (never silently); a segment
that does not start where the previous one ended is also reported there (the hand would jump).
"""
from __future__ import annotations

import contextlib
import contextvars
import difflib
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from controller.errors import UserError
from controller.formats.fields import Fields, to_number
from controller.formats.yamlio import load_file
from controller.model.posture import POSTURES
from controller.model.tickcode import GENERATE_AFTER
from controller.motion import curves
from controller.motion.families import BASE_KEYS, FAMILIES, EndpointForm, PaperForm, Param, ParamKind, PointsForm
from controller.names import CHANNELS, FINGERS, joints_of

if TYPE_CHECKING:
    from controller.model.hand import HandModel

GESTURE_FIELDS = frozenset({"name", "description", "final", "duration", "repeat", "loop", "speed", "channels"})
TIME_TOLERANCE = 1e-9   # s: how closely an explicit `start:` must meet the previous segment's end
JUMP_TOLERANCE = 1e-6   # u: a start this far from the previous end is reported as a jump
MAX_SEGMENT_S = 1e6     # a segment longer than ~11 days is a typo, not a gesture


@dataclass
class Gesture:
    """A loaded gesture: sampling of every channel's u over time (one pass; ``repeat`` says how many)."""

    name: str
    description: str
    source: str
    duration: float                      # seconds of one pass, after `speed`
    speed: float
    repeat: int
    loop: bool
    final: dict[str, str]
    final_line: int | None
    given: frozenset[str]
    tracks: dict[str, curves.Track]
    channel_lines: dict[str, int]
    base_u: tuple[float, ...]            # the value of each channel the file does not write (hand u0)
    warnings: list[str] = field(default_factory=list)
    channels: tuple[str, ...] = CHANNELS  # the hand's channels, the order of sample()'s values
    skipped: tuple[str, ...] = ()        # channels the file writes that the hand lacks (--ignore-missing)

    def __post_init__(self) -> None:
        self._base = list(self.base_u)
        self._base_arr = np.array(self.base_u, dtype=float)
        index = {c: i for i, c in enumerate(self.channels)}
        self._indexed = [(index[c], t) for c, t in self.tracks.items()]
        written = {i for i, _ in self._indexed}
        self._unwritten = [i for i in range(len(self.channels)) if i not in written]   # rows that hold base_u
        self._sample = self._first_sample          # the loop until the sampler is written
        self._sample_calls = 0

    def prepare_tick(self) -> None:
        """Write the sampler now (else after ``tickcode.GENERATE_AFTER`` samples)."""
        self._sample = _sampler(self._indexed, self.base_u, self.speed)

    def _first_sample(self, t: float) -> list[float]:
        self._sample_calls += 1
        if self._sample_calls >= GENERATE_AFTER:
            self.prepare_tick()
        return self.sample_loop(t)

    def sample(self, t: float) -> list[float]:
        """u of every channel of the hand (its order) at gesture time ``t`` s; holds the ends outside [0, duration].

        ``sample_loop`` written out channel by channel (``_sampler``): the same steps, without the loop."""
        return self._sample(t)

    def sample_loop(self, t: float) -> list[float]:
        """``sample`` as a loop over the written channels (the reference ``_sampler`` follows)."""
        local = t * self.speed
        out = self._base[:]
        for i, track in self._indexed:
            lo, hi, raw, duration, _ = track.span     # Track.at's common case inlined: one call per channel
            if lo < local < hi:
                x = local - lo
                v = raw(x if x < duration else duration)
                out[i] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
            else:
                out[i] = track.at(local)
        return out

    def sample_many(self, ts: ArrayLike) -> np.ndarray:
        """``(N, channels)`` array; row ``k`` equals ``sample(ts[k])``."""
        return np.ascontiguousarray(self.sample_rows(ts).T)

    def sample_rows(self, ts: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
        """``(channels, N)`` array, one row per channel (the render's layout); column ``k`` equals
        ``sample(ts[k])``. ``out``: a ``(channels, N)`` float array to write into."""
        local = np.asarray(ts, dtype=float).reshape(-1) * self.speed
        if out is None:
            out = np.empty((len(self.channels), local.shape[0]))
        for i in self._unwritten:
            out[i] = self._base_arr[i]
        ascending = bool(local.shape[0] < 2 or np.all(local[1:] >= local[:-1]))
        for i, track in self._indexed:
            track.many(local, ascending, out=out[i])
        return out


def _sampler(indexed: list[tuple[int, curves.Track]], base: tuple[float, ...], speed: float) -> Any:
    """``Gesture.sample_loop`` as a function written out channel by channel, the tracks bound as closure
    variables and the unwritten channels' u as literals: the same arithmetic per channel, without the
    loop's iteration and unpacking (a tick samples every channel). Only numbers reach the text."""
    written = dict(indexed)
    lines = [f"def make({''.join(f'tr{i}, ' for i in written)}):", "    def sample(t):",
             f"        local = t * {float(speed)!r}"]
    for i in written:
        lines += [f"        lo, hi, raw, duration, _ = tr{i}.span",
                  "        if lo < local < hi:",
                  "            x = local - lo",
                  "            v = raw(x if x < duration else duration)",
                  f"            u{i} = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)",
                  "        else:",
                  f"            u{i} = tr{i}.at(local)"]
    cells = [f"u{i}" if i in written else repr(float(v)) for i, v in enumerate(base)]
    lines += [f"        return [{', '.join(cells)}]", "    return sample"]
    namespace: dict[str, Any] = {}
    exec(compile("\n".join(lines), "<gesture sampler>", "exec"), namespace)
    return namespace["make"](*written.values())


# --------------------------------------------------------------------------------------------------

# --ignore-missing for every gesture loaded inside ``ignoring_missing()`` (a sequence's steps too)
_IGNORE_MISSING: contextvars.ContextVar[bool] = contextvars.ContextVar("ignore_missing", default=False)


def ignoring_missing_now() -> bool:
    """Whether the gestures loaded here skip the channels the hand lacks."""
    return _IGNORE_MISSING.get()


@contextlib.contextmanager
def ignoring_missing(on: bool = True) -> Iterator[None]:
    """Within the block, gestures skip the channels the hand lacks (with a warning) instead of failing."""
    token = _IGNORE_MISSING.set(on)
    try:
        yield
    finally:
        _IGNORE_MISSING.reset(token)


def load_gesture(path: str | os.PathLike[str], hand: HandModel, ignore_missing: bool = False) -> Gesture:
    """Read a gesture file; ``hand`` supplies the channels and the open-hand u0 (``hand.u0``)."""
    source = os.fspath(path)
    return parse_gesture(load_file(source), source, hand, ignore_missing)


def hand_channels(hand: HandModel) -> tuple[str, ...]:
    """The hand's channels (a ``HandModel``; a bare stand-in with only ``u0`` has the default 15)."""
    return tuple(getattr(hand, "channels", ()) or CHANNELS)


def parse_gesture(data: Any, source: str, hand: HandModel, ignore_missing: bool = False) -> Gesture:
    """Build a :class:`Gesture` from loaded YAML (a ``LineDict``).

    A channel the hand lacks: if the hand has a rule for it (a passive joint), the track is dropped
    with a warning (the rule drives that joint); otherwise one ``FILE:LINE`` error naming it, or a
    warning and the track skipped with ``ignore_missing``."""
    top = Fields(data, source, "gesture")
    top.reject_unknown(GESTURE_FIELDS)
    warnings: list[str] = []

    default_name = os.path.splitext(os.path.basename(source))[0]
    name = top.string("name", default_name)
    description = top.string("description", "")
    speed = top.number("speed", 1.0, lo=0.0, lo_open=True)
    loop = top.boolean("loop", False)
    if loop and top.has("repeat"):
        raise top.error("give either repeat: N or loop: true, not both", "repeat")
    repeat = top.integer("repeat", 1, lo=1)
    final, final_line = _read_final(top)

    channels = hand_channels(hand)
    u0 = [float(x) for x in np.asarray(hand.u0, dtype=float).reshape(-1)]
    if len(u0) != len(channels):
        raise UserError(f"hand has {len(u0)} open-hand values, expected {len(channels)}", source)
    reader = _ChannelReader(source, hand, {c: i for i, c in enumerate(channels)}, u0, _passive_channels(hand),
                            ignore_missing or _IGNORE_MISSING.get(), warnings)
    if top.has("channels"):
        reader.read(top.mapping("channels", what="channels"))
    raw_duration = _raw_duration(top, reader)
    if repeat > 1 or loop:
        _warn_repeat_jumps(reader, warnings)
    tracks = reader.tracks
    return Gesture(
        name=name, description=description, source=source, duration=raw_duration / speed, speed=speed,
        repeat=repeat, loop=loop, final=final, final_line=final_line, given=frozenset(tracks),
        tracks=tracks, channel_lines=reader.lines, base_u=tuple(u0), warnings=warnings,
        channels=channels, skipped=tuple(reader.skipped),
    )


@dataclass
class _ChannelReader:
    """Reads a gesture's ``channels:`` for one hand: the tracks it plays, and the channels it skips."""

    source: str
    hand: HandModel
    index: dict[str, int]              # the hand's channels → position
    u0: list[float]                    # where each channel's first segment starts by default
    passive: dict[str, str]            # passive channel → its rule (``_passive_channels``)
    ignore_missing: bool
    warnings: list[str]
    tracks: dict[str, curves.Track] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    skipped_end: float = 0.0           # the longest skipped track: its length still counts

    def read(self, chans: Fields) -> None:
        """Every channel of the section, in the file's order."""
        for key, value in chans.data.items():
            line = chans.line(key)
            channel = _check_channel_name(key, self.source, line)
            if channel in self.passive or channel not in self.index:
                self._skip(channel, value, line)
                continue
            if not isinstance(value, list):
                raise UserError(f"channel {channel} must be a list of segments (- {{shape: ..., duration: ...}})",
                                self.source, line)
            if not value:
                raise UserError(f"channel {channel} has no segments", self.source, line)
            self.tracks[channel] = _read_track(channel, value, self.source, self.u0[self.index[channel]],
                                               self.warnings)
            self.lines[channel] = line or 0

    def _skip(self, channel: str, value: object, line: int | None) -> None:
        """A channel the hand does not play: a passive joint's (warned), or missing (an error unless
        ``ignore_missing``); its track is still checked."""
        hand_name = f"the hand {self.hand.name}" if getattr(self.hand, "name", None) else "this hand"
        if channel in self.passive:
            self.warnings.append(f"{self.source}:{line or 0}: {channel} is a passive joint on this hand "
                                 f"({self.passive[channel]}); its track is ignored")
        elif not self.ignore_missing:
            raise UserError(f"channel {channel}: {hand_name} has no such joint; "
                            f"--ignore-missing plays the gesture without it", self.source, line)
        else:
            self.warnings.append(f"{self.source}:{line or 0}: {channel} skipped: {hand_name} has no such joint")
        self.skipped.append(channel)
        if isinstance(value, list) and value:     # still checked, and its length still counts
            self.skipped_end = max(self.skipped_end, _read_track(channel, value, self.source, 0.5, []).end)


def _raw_duration(top: Fields, reader: _ChannelReader) -> float:
    """One pass's length before ``speed``: the file's ``duration:`` (no shorter than a track), else the
    longest track."""
    tracks = reader.tracks
    longest = max([t.end for t in tracks.values()] + [reader.skipped_end])
    if top.has("duration"):
        raw_duration = top.number("duration", lo=0.0, lo_open=True, hi=MAX_SEGMENT_S * 100)
        for channel, track in tracks.items():
            if track.end > raw_duration * (1 + 1e-12) + TIME_TOLERANCE:
                raise top.error(f"duration {raw_duration:g} s is shorter than channel {channel} "
                                f"({track.end:g} s); lengthen it or drop it to use the longest channel", "duration")
        return raw_duration
    if tracks or reader.skipped_end > 0.0:
        return longest
    raise top.error("a gesture needs channels: (or at least a duration: to hold the open hand)")


def _warn_repeat_jumps(reader: _ChannelReader, warnings: list[str]) -> None:
    """A repeated gesture whose track ends away from where it starts jumps back each pass: say so."""
    for channel, track in reader.tracks.items():
        if abs(track.end_value - track.start_value) > JUMP_TOLERANCE:
            warnings.append(f"{reader.source}:{reader.lines[channel]}: {channel} ends at {track.end_value:.4g} but "
                            f"starts at {track.start_value:.4g}; each repeat jumps back")


def _passive_channels(hand: HandModel) -> dict[str, str]:
    """Passive channels of the hand → a description of their rule."""
    out = {}
    joints = getattr(hand, "joints", {})
    for channel, spec in joints.items():
        kind = getattr(getattr(spec, "kind", None), "value", "")
        if kind == "passive" and spec.follows is not None:
            out[channel] = f"θ = {spec.follows[1]:.4g}·θ {spec.follows[0]}"
    return out


def _read_final(top: Fields) -> tuple[dict[str, str], int | None]:
    if not top.has("final"):
        return {}, None
    fin = top.mapping("final", what="final posture")
    out: dict[str, str] = {}
    letters = ", ".join(f"{k} ({v})" for k, v in POSTURES.items())
    for finger, letter in fin.data.items():
        if finger not in FINGERS:
            raise fin.error(f"final: unknown finger {finger!r}; expected one of: {', '.join(FINGERS)}", finger)
        if not isinstance(letter, str) or letter not in POSTURES:
            raise fin.error(f"final posture of {finger} must be one of {letters}; got {letter!r}", finger)
        out[finger] = letter
    return out, top.line("final")


def _check_channel_name(key: Any, source: str, line: int | None) -> str:
    """A well-formed channel name (any finger and joint the hand configs know), else an error."""
    from controller.names import is_channel_name, known_channel_names

    if isinstance(key, str) and is_channel_name(key):
        return key
    hint = ""
    if isinstance(key, str):
        close = difflib.get_close_matches(key, known_channel_names(), n=1)
        if close:
            hint = f" (did you mean {close[0]}?)"
    examples = "; ".join(f"{f}: {', '.join(joints_of(f))}" for f in ("thumb", "index"))
    raise UserError(f"unknown channel {key!r}{hint}; a channel is <finger>.<joint> ({examples}; middle, ring and "
                    f"little like index; any finger may also have cmc, abd, mcp, pip, dip, ip, and the wrist "
                    f"flex, dev)", source, line)


def _read_track(channel: str, items: list, source: str, u_start: float, warnings: list[str]) -> curves.Track:
    segments: list[curves.Segment] = []
    t_end = 0.0
    prev_end = u_start
    for index, item in enumerate(items):
        line = items.line_of(index) if hasattr(items, "line_of") else None
        if not isinstance(item, dict):
            raise UserError(f"segment {index + 1} of {channel} must be a mapping like "
                            f"{{shape: linear, to: 0.9, duration: 1.0}}, got {item!r}", source, line)
        seg_fields = Fields(item, source, f"segment of {channel}")
        if seg_fields.has("start"):
            start = seg_fields.number("start", lo=0.0)
            gap = start - t_end
            if abs(gap) > TIME_TOLERANCE * max(1.0, t_end):
                if gap > 0:
                    raise seg_fields.error(f"segment starts at {start:g} s but the previous one ends at {t_end:g} s: "
                                           f"a gap of {gap:g} s (segments follow one another; add a hold)", "start")
                raise seg_fields.error(f"segment starts at {start:g} s, inside the previous one (which ends at "
                                       f"{t_end:g} s): an overlap of {-gap:g} s", "start")
        seg = read_segment(seg_fields, prev_end)
        where = f"{source}:{seg_fields.line()}"
        lo, t_lo, hi, t_hi = seg.raw_range()
        if lo < 0.0 or hi > 1.0:
            reach = [f"{v:.4g} at {t:.4g} s" for v, t, out in ((lo, t_lo, lo < 0.0), (hi, t_hi, hi > 1.0)) if out]
            warnings.append(f"{where}: {channel} {seg.shape_name} segment leaves [0, 1] (reaches "
                            f"{' and '.join(reach)} into the segment); clamped to [0, 1]")
        if index > 0 and abs(seg.start_value - prev_end) > JUMP_TOLERANCE:
            warnings.append(f"{where}: {channel} jumps from {prev_end:.4g} to {seg.start_value:.4g} at "
                            f"{t_end:g} s (this segment does not start where the previous one ended)")
        segments.append(seg)
        t_end += seg.duration
        prev_end = seg.end_value
    return curves.Track(segments)


# --------------------------------------------------------------------------------------------------

def _unit_value(f: Fields, key: str, default: Any = None) -> float:
    """A written contraction: a number (or fraction) in [0, 1]."""
    if default is not None and not f.has(key):
        return float(default)
    value = f.number(key)
    if not 0.0 <= value <= 1.0:
        raise f.error(f"{key} must be a contraction in [0, 1], got {value:g}", key)
    return value


def read_segment(f: Fields, prev_end: float) -> curves.Segment:
    """One segment from its fields; ``prev_end`` is the default start value (the previous segment's end value).

    The shape's family (``controller.motion.families``) says which forms it has and their keys."""
    shape_raw = f.raw("shape")
    if not isinstance(shape_raw, str) or shape_raw not in FAMILIES:
        close = difflib.get_close_matches(str(shape_raw), list(FAMILIES), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise f.error(f"unknown curve shape {shape_raw!r}{hint}; expected one of: {', '.join(FAMILIES)}", "shape")
    shape = shape_raw
    family = FAMILIES[shape]
    form, paper = family.form, family.paper
    if isinstance(form, PointsForm):
        return _read_points(f, form, prev_end)
    in_paper = paper is not None and any(f.has(k) for k in family.paper_only)
    if paper is None or any(f.has(k) for k in form.value_keys):
        if in_paper:
            mixed = sorted(k for k in f.data if k in family.paper_only)
            raise f.error(f"{shape} segment mixes the end-point form (from/to) with the paper form "
                          f"({', '.join(mixed)}); use one", mixed[0])
        f.reject_unknown(form.keys | BASE_KEYS)
        return _read_endpoint(f, shape, form, prev_end, _duration(f))
    if not in_paper:
        raise f.error(f"{shape} segment needs `to:` (end-point form: from, to, duration) or the paper's "
                      f"parameters ({', '.join(sorted(paper.keys))})")
    f.reject_unknown(paper.keys | BASE_KEYS)
    return _read_paper(f, shape, paper, _duration(f))


def _duration(f: Fields) -> float:
    value = f.number("duration")
    if value <= 0.0:
        raise f.error(f"duration must be > 0 s, got {value:g}", "duration")
    if value > MAX_SEGMENT_S:
        raise f.error(f"duration {value:g} s is longer than {MAX_SEGMENT_S:g} s; split the motion up", "duration")
    return value


def _positive(f: Fields, key: str, default: float | None = None) -> float:
    if default is not None and not f.has(key):
        return default
    value = f.number(key)
    if value <= 0.0:
        raise f.error(f"{key} must be > 0, got {value:g}", key)
    return value


def _read_param(f: Fields, param: Param, duration: float) -> float:
    """One parameter's value, checked by its kind (its default when the file leaves it out)."""
    default = param.default_value(duration)
    if param.kind is ParamKind.UNIT:
        return _unit_value(f, param.key, default)
    if param.kind is ParamKind.NUMBER:
        return f.number(param.key) if default is None else f.number(param.key, default)
    if param.refusal is None or (default is not None and not f.has(param.key)):
        return _positive(f, param.key, default)
    value = f.number(param.key)
    if value <= 0.0:
        raise f.error(param.refusal.format(value=value, duration=duration), param.key)
    return value


def _read_endpoint(f: Fields, shape: str, form: EndpointForm, prev_end: float, duration: float) -> curves.Segment:
    a = _unit_value(f, form.start_key, prev_end)
    b = a
    if form.end_key is not None:
        if not f.has(form.end_key):
            raise f.error(f"{shape} segment needs `{form.end_key}:` (its end value)")
        b = _unit_value(f, form.end_key)
    if form.param is None:
        return form.segment(a, b, duration)
    return form.segment(a, b, duration, _read_param(f, form.param, duration))


def _read_paper(f: Fields, shape: str, paper: PaperForm, duration: float) -> curves.Segment:
    for key in paper.required:
        if not f.has(key):
            raise f.error(f"{shape} segment in the paper's form needs {', '.join(paper.required)}; {key} is missing")
    return paper.build(*(_read_param(f, p, duration) for p in paper.params), duration)


def _read_points(f: Fields, form: PointsForm, prev_end: float) -> curves.Segment:
    """Keyframes: the knots ``[t, u]`` in order, a first one at t = 0 from ``from`` (the previous end)."""
    f.reject_unknown(form.keys | BASE_KEYS)
    points = f.sequence(form.points_key)
    xs: list[float] = []
    ys: list[float] = []
    for i, point in enumerate(points):
        line = points.line_of(i) if hasattr(points, "line_of") else f.line(form.points_key)
        if not isinstance(point, list) or len(point) != 2:
            raise UserError(f"keyframe {i + 1} must be a pair [t, u] (seconds, contraction), got {point!r}",
                            f.source, line)
        t, u = to_number(point[0]), to_number(point[1])
        if t is None or u is None:
            raise UserError(f"keyframe {i + 1} must hold two finite numbers [t, u], got {point!r}", f.source, line)
        if t < 0.0:
            raise UserError(f"keyframe {i + 1}: time must be >= 0 s (time since the segment started), got {t:g}",
                            f.source, line)
        if xs and t <= xs[-1]:
            raise UserError(f"keyframe {i + 1}: times must increase, but {t:g} s comes after {xs[-1]:g} s",
                            f.source, line)
        if not 0.0 <= u <= 1.0:
            raise UserError(f"keyframe {i + 1}: contraction must be in [0, 1], got {u:g}", f.source, line)
        xs.append(t)
        ys.append(u)
    if not xs:
        raise f.error("keyframes need at least one point", form.points_key)
    if xs[0] == 0.0:
        if f.has(form.start_key):
            raise f.error(f"give either {form.start_key}: or a keyframe at t = 0, not both", form.start_key)
    else:
        xs.insert(0, 0.0)
        ys.insert(0, _unit_value(f, form.start_key, prev_end))
    if len(xs) < 2:
        raise f.error("keyframes need a point after t = 0 (the segment's duration is its last point's time)",
                      form.points_key)
    if f.has("duration"):
        duration = _duration(f)
        if abs(duration - xs[-1]) > TIME_TOLERANCE * max(1.0, duration):
            raise f.error(f"duration {duration:g} s does not match the last keyframe's time {xs[-1]:g} s "
                          f"(leave duration out; keyframes define it)", "duration")
    return form.build(xs, ys)
