"""Sequences: gestures chained with holds and automatic, constraint-respecting transitions → a Motion.

A sequence file is a YAML mapping with a ``sequence:`` list (``motion_from_data`` below tells it from a
gesture, for ``controller.motion.load.load_motion`` and for the steps of a sequence alike)::

    name: count-to-three
    description: Chinese numbers one, two, three, each held one second.
    hold: 1.0                                    # default hold after each step (s)
    transition: {shape: minjerk, speed: 0.5}     # default transition into each step
    sequence:
      - one                                      # a library gesture by name
      - {gesture: two, hold: 2.0}
      - {gesture: ../gestures/three.yaml, transition: {duration: 1.5}}
      - {gesture: wave, play: spectrum}          # play the gesture's own curves, not just its end posture

Each step moves from the current posture to the step's target and holds it. ``play: posture``
(default) targets the gesture's final posture (its pose at the end, after the dip rule and
constraints); ``play: spectrum`` moves to the gesture's first posture and then plays its curves (``speed:`` on such
a step scales their time, 2 = twice as fast).
Transitions are planned by ``controller.motion.transitions`` in joint-angle space: minimum-jerk (or one of
the paper's curve families) timed by the hand's max joint speeds, feasible at every instant.

Top-level fields besides ``sequence``: ``name``, ``description``, ``hold``, ``transition``,
``start`` (``open`` or a gesture whose final posture the sequence starts from; default open),
``end`` (``stay`` or ``open``: return to the open hand at the end; default stay), ``repeat``/``loop``
(a repeated sequence returns to its start posture at the end of each pass, so passes join smoothly),
``library`` (directory that gesture names are looked up in; default the project's ``gestures/``).

The result is a :class:`SequenceMotion`: it writes every channel (``given`` is all 15), so the pose
pipeline turns its u back into exactly the planned, feasible angles.
"""
from __future__ import annotations

import contextvars
import math
import os
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from controller.errors import UserError
from controller.formats.fields import Fields
from controller.formats.yamlio import load_file
from controller.motion import library as gesture_library
from controller.motion.gesture import parse_gesture
from controller.motion.transitions import (
    CURVED,
    SHAPES,
    TimeScaling,
    TooFast,
    Transition,
    TransitionSettings,
    plan_transition,
)
from controller.names import CHANNELS, FINGERS

if TYPE_CHECKING:
    from controller.model.hand import HandModel
    from controller.model.kinematics import Kinematics
    from controller.model.linear import MixedKinematics
    from controller.model.pose import Pose
    from controller.motion.protocol import Motion

SEQUENCE_FIELDS = frozenset({"name", "description", "sequence", "hold", "transition", "start", "end", "repeat",
                             "loop", "library"})
STEP_FIELDS = frozenset({"gesture", "hold", "transition", "play", "speed"})
TRANSITION_FIELDS = frozenset({"shape", "speed", "duration", "k"})
PLAY_MODES = ("posture", "spectrum")
END_MODES = ("stay", "open")
DEFAULT_HOLD_S = 1.0
MAX_HOLD_S = 3600.0
MAX_STEPS = 10_000
OPEN = "open"

# Sequence files being loaded in this context (to refuse a sequence that includes itself).
_LOADING: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("handctl_sequences_loading", default=())


@dataclass(frozen=True)
class Step:
    """One step as written: which gesture, how to reach it, how long to hold it."""

    ref: str
    hold: float
    transition: TransitionSettings
    play: str = "posture"
    line: int | None = None
    speed: float = 1.0                        # time scale of a `play: spectrum` step (2 = twice as fast)


@dataclass(frozen=True)
class Part:
    """A stretch of the timeline: a transition, a hold, or a gesture's own curves."""

    kind: str                                 # "transition" | "hold" | "gesture"
    label: str
    start: float
    duration: float
    theta_at: Callable[[float], list[float]]  # local time -> θ (deg, channel order), feasible
    theta_many: Callable[[np.ndarray], np.ndarray]
    transition: Transition | None = None


@dataclass
class SequenceMotion:
    """A planned sequence, sampled like a gesture (the ``controller.motion.protocol.Motion`` protocol)."""

    name: str
    description: str
    source: str
    parts: list[Part]
    kinematics: Kinematics | MixedKinematics
    final: dict[str, str] = field(default_factory=dict)
    final_line: int | None = None
    warnings: list[str] = field(default_factory=list)
    repeat: int = 1
    loop: bool = False
    steps: list[Step] = field(default_factory=list)
    channels: tuple[str, ...] = CHANNELS

    def __post_init__(self) -> None:
        self.given: frozenset[str] = frozenset(self.channels)
        self.duration: float = self.parts[-1].start + self.parts[-1].duration if self.parts else 0.0
        self._starts = [p.start for p in self.parts]
        self._starts_arr = np.array(self._starts)

    def _part(self, t: float) -> tuple[Part, float]:
        i = max(0, min(len(self.parts) - 1, bisect_right(self._starts, t) - 1))
        part = self.parts[i]
        return part, min(max(t - part.start, 0.0), part.duration)

    def theta_at(self, t: float) -> list[float]:
        """Planned joint angles (deg) at sequence time ``t``; the ends hold outside [0, duration]."""
        part, local = self._part(t)
        return part.theta_at(local)

    def theta_many(self, ts: ArrayLike) -> np.ndarray:
        ts = np.asarray(ts, dtype=float).reshape(-1)
        out = np.empty((ts.shape[0], len(self.channels)))
        idx = np.clip(np.searchsorted(self._starts_arr, ts, side="right") - 1, 0, len(self.parts) - 1)
        for i, part in enumerate(self.parts):
            mask = idx == i
            if mask.any():
                out[mask] = part.theta_many(np.clip(ts[mask] - part.start, 0.0, part.duration))
        return out

    def sample(self, t: float) -> list[float]:
        """u of every channel at time ``t`` (exact inverse of the planned angles)."""
        return list(self.kinematics.u_from_theta_tick(self.theta_at(t)))

    def sample_many(self, ts: ArrayLike) -> np.ndarray:
        return np.asarray(self.kinematics.u_from_theta(self.theta_many(ts)), dtype=float)

    def sample_rows(self, ts: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
        """``sample_many`` as ``(channels, N)`` rows (the render's layout), into ``out`` if given."""
        rows = self.kinematics.u_from_theta_rows(self.theta_many(ts).T)
        if out is None:
            return rows
        out[...] = rows
        return out

    def timeline(self) -> list[tuple[float, float, str, str]]:
        """``(start, duration, kind, label)`` of every part, for summaries."""
        return [(p.start, p.duration, p.kind, p.label) for p in self.parts]


# --------------------------------------------------------------------------------------------------
# Reading files

def read_transition(value: Any, source: str, base: TransitionSettings, line: int | None) -> TransitionSettings:
    """A ``transition:`` mapping on top of ``base`` (fields not given keep their base values)."""
    f = Fields(value, source, "transition")
    f.reject_unknown(TRANSITION_FIELDS)
    scaling = base.scaling
    if f.has("shape") or f.has("k"):
        shape = f.string("shape", scaling.shape, choices=SHAPES)
        k = f.number("k", scaling.k, lo=0.0, lo_open=True)
        if f.has("k") and shape not in CURVED:
            raise f.error(f"k (curvature) applies to the {' and '.join(CURVED)} transition shapes, not {shape}", "k")
        scaling = TimeScaling(shape, k)
    speed = f.number("speed", base.speed, lo=0.0, lo_open=True, hi=1.0)
    duration = f.number("duration", lo=0.0, lo_open=True) if f.has("duration") else None
    if duration is not None and f.has("speed"):
        raise f.error("give a transition either speed: (fraction of max joint speed) or duration: (s), not both",
                      "duration")
    return TransitionSettings(scaling, speed, duration if duration is not None else None)


def _read_hold(f: Fields, default: float) -> float:
    hold = f.number("hold", default, lo=0.0)
    if hold > MAX_HOLD_S:
        raise f.error(f"hold {hold:g} s is over {MAX_HOLD_S:g} s; holds are in seconds", "hold")
    return hold


def read_steps(items: Any, source: str, hold: float, transition: TransitionSettings, line: int | None
               ) -> list[Step]:
    if not isinstance(items, list):
        raise UserError("sequence: must be a list of steps (gesture names, or {gesture: NAME, hold: S})",
                        source, line)
    if not items:
        raise UserError("sequence: has no steps", source, line)
    if len(items) > MAX_STEPS:
        raise UserError(f"sequence: has {len(items)} steps; the limit is {MAX_STEPS}", source, line)
    steps: list[Step] = []
    for i, item in enumerate(items):
        item_line = items.line_of(i) if hasattr(items, "line_of") else line
        if isinstance(item, str):
            steps.append(Step(item, hold, transition, "posture", item_line))
            continue
        if not isinstance(item, dict):
            raise UserError(f"step {i + 1} must be a gesture name or a mapping like {{gesture: three, hold: 2}}, "
                            f"got {item!r}", source, item_line)
        f = Fields(item, source, f"step {i + 1}")
        f.reject_unknown(STEP_FIELDS)
        ref = f.string("gesture")
        step_transition = transition
        if f.has("transition"):
            step_transition = read_transition(f.raw("transition"), source, transition, f.line("transition"))
        play = f.string("play", "posture", choices=PLAY_MODES)
        speed = f.number("speed", 1.0, lo=0.0, lo_open=True)
        if f.has("speed") and play != "spectrum":
            raise f.error("speed: scales a gesture's own curves, so it needs play: spectrum (transitions take "
                          "transition: {speed: ...})", "speed")
        if speed > 100.0:
            raise f.error(f"speed {speed:g} is over 100 (a time scale: 2 plays twice as fast)", "speed")
        steps.append(Step(ref, _read_hold(f, hold), step_transition, play, f.line() or item_line, speed))
    return steps


def load_sequence(data: Any, source: str, hand: HandModel) -> SequenceMotion:
    """A :class:`SequenceMotion` from a loaded sequence file (``UserError`` FILE:LINE on bad input)."""
    top = Fields(data, source, "sequence file")
    top.reject_unknown(SEQUENCE_FIELDS)
    name = top.string("name", os.path.splitext(os.path.basename(source))[0])
    description = top.string("description", "")
    hold = _read_hold(top, DEFAULT_HOLD_S)
    transition = TransitionSettings()
    if top.has("transition"):
        transition = read_transition(top.raw("transition"), source, transition, top.line("transition"))
    loop = top.boolean("loop", False)
    if loop and top.has("repeat"):
        raise top.error("give either repeat: N or loop: true, not both", "repeat")
    repeat = top.integer("repeat", 1, lo=1)
    end = top.string("end", "stay", choices=END_MODES)
    base_dir = os.path.dirname(os.path.abspath(source))
    library = None
    if top.has("library"):
        library = os.path.normpath(os.path.join(base_dir, top.string("library")))
        if not os.path.isdir(library):
            raise top.error(f"library {top.string('library')} is not a directory (looked for {library})", "library")
    start = top.string("start", OPEN)
    steps = read_steps(top.raw("sequence"), source, hold, transition, top.line("sequence"))
    return build_sequence(steps, hand, source=source, name=name, description=description, base_dir=base_dir,
                          library=library, start=start, start_line=top.line("start"), end=end, repeat=repeat,
                          loop=loop)


def is_sequence_data(data: Any) -> bool:
    """Whether loaded YAML is a sequence file (a top-level ``sequence:`` key) rather than a gesture."""
    return isinstance(data, dict) and "sequence" in data


def motion_from_data(data: Any, source: str, hand: HandModel) -> Motion:
    """A Motion from already-loaded YAML: a sequence, or else a gesture (a step of a sequence too)."""
    if is_sequence_data(data):
        return load_sequence(data, source, hand)
    return parse_gesture(data, source, hand)


# --------------------------------------------------------------------------------------------------
# Planning

def _file(source: str) -> str | None:
    """The file to name in an error: none for a sequence built on the command line."""
    return None if source.startswith("<") else source


class _Resolver:
    """Loads each referenced motion once and knows its pose (for the final/first postures)."""

    def __init__(self, hand: HandModel, source: str, base_dir: str, library: str | None) -> None:
        self.hand = hand
        self.source = source
        self.base_dir = base_dir
        self.library = library
        self.cache: dict[str, tuple[Motion, Pose]] = {}

    def load(self, ref: str, line: int | None) -> tuple[Motion, Pose, str]:
        from controller.model.pose import Pose

        try:
            path = gesture_library.resolve(ref, self.base_dir, self.library)
        except gesture_library.GestureNotFound as err:
            raise UserError(str(err), _file(self.source), line) from None
        key = os.path.realpath(path)
        if key not in self.cache:
            if key in _LOADING.get():
                raise UserError(f"{ref} includes this sequence again (a sequence cannot contain itself)",
                                _file(self.source), line)
            motion = motion_from_data(load_file(path), path, self.hand)
            self.cache[key] = (motion, Pose(self.hand, motion.given))
        motion, pose = self.cache[key]
        return motion, pose, path


def _constant(theta: list[float]) -> tuple[Callable[[float], list[float]], Callable[[np.ndarray], np.ndarray]]:
    row = np.array(theta, dtype=float)

    def at(t: float) -> list[float]:
        return list(theta)

    def many(ts: np.ndarray) -> np.ndarray:
        return np.broadcast_to(row, (np.asarray(ts).shape[0], row.shape[0])).copy()

    return at, many


def _gesture_path(motion: Motion, pose: Pose, speed: float
                  ) -> tuple[Callable[[float], list[float]], Callable[[np.ndarray], np.ndarray]]:
    def at(t: float) -> list[float]:
        return list(pose.theta_deg_tick(motion.sample(t * speed))[0])

    def many(ts: np.ndarray) -> np.ndarray:
        return np.asarray(pose.theta_deg_many(motion.sample_many(np.asarray(ts) * speed))[0], dtype=float)

    return at, many


class _Timeline:
    def __init__(self, hand: HandModel, source: str) -> None:
        self.hand = hand
        self.source = source
        self.parts: list[Part] = []
        self.t = 0.0
        self.warnings: list[str] = []

    def add(self, kind: str, label: str, duration: float, at: Callable[[float], list[float]],
            many: Callable[[np.ndarray], np.ndarray], transition: Transition | None = None) -> None:
        if duration <= 0.0:
            return
        self.parts.append(Part(kind, label, self.t, duration, at, many, transition))
        self.t += duration

    def move(self, label: str, start: list[float], end: list[float], settings: TransitionSettings,
             line: int | None) -> None:
        try:
            plan = plan_transition(start, end, self.hand.max_speed_dps, self.hand.constraints, settings)
        except TooFast as err:
            raise UserError(f"transition to {label}: {err}", _file(self.source), line) from None
        if plan.projected:
            self.warnings.append(f"{self.source}:{line or 0}: transition to {label} could not be planned through "
                                 f"via-postures; it follows the constraint boundary instead")
        self.add("transition", f"→ {label}", plan.duration, plan.theta_at, plan.theta_many, plan)

    def hold(self, label: str, theta: list[float], duration: float) -> None:
        at, many = _constant(theta)
        self.add("hold", label, duration, at, many)


def open_posture(hand: HandModel) -> list[float]:
    """The open, relaxed hand (u = u0 everywhere) after the pose pipeline."""
    from controller.model.pose import Pose

    return list(Pose(hand, frozenset()).theta_deg_tick(list(np.asarray(hand.u0, dtype=float)))[0])


def build_sequence(steps: Sequence[Step], hand: HandModel, *, source: str = "<sequence>", name: str = "sequence",
                   description: str = "", base_dir: str | None = None, library: str | None = None,
                   start: str = OPEN, start_line: int | None = None, end: str = "stay", repeat: int = 1,
                   loop: bool = False) -> SequenceMotion:
    """Plan the timeline of ``steps`` on ``hand`` (the shared back end of files and the CLI)."""
    base_dir = base_dir or os.getcwd()
    token = _LOADING.set((*_LOADING.get(), os.path.realpath(source)))
    try:
        resolver = _Resolver(hand, source, base_dir, library)
        timeline = _Timeline(hand, source)
        open_theta = open_posture(hand)
        warnings: list[str] = []
        current, start_final = _start_posture(resolver, start, start_line, open_theta)
        start_theta = list(current)
        current, final = _play_steps(steps, resolver, timeline, current, warnings)
        last_settings = steps[-1].transition if steps else TransitionSettings()
        if end == "open":
            timeline.move(OPEN, current, open_theta, replace(last_settings, duration=None), None)
            current = open_theta
            final = {f: "E" for f in FINGERS}
        if (repeat > 1 or loop) and max(abs(a - b) for a, b in zip(current, start_theta, strict=False)) > 1e-9:
            # Every pass, the last one too, ends where the next would start.
            timeline.move("start (next pass)", current, start_theta, replace(last_settings, duration=None), None)
            final = start_final
        if not timeline.parts:
            timeline.hold(start, start_theta, 1e-3)
        motion = SequenceMotion(name, description, source, timeline.parts, hand.kinematics, final, None,
                                warnings + timeline.warnings, repeat, loop, list(steps),
                                tuple(getattr(hand, "channels", ()) or CHANNELS))
        return motion
    finally:
        _LOADING.reset(token)


def _start_posture(resolver: _Resolver, start: str, start_line: int | None,
                   open_theta: list[float]) -> tuple[list[float], dict[str, str]]:
    """Where the sequence starts: the open hand, or the end posture of the ``start`` gesture (and its final)."""
    if start == OPEN:
        return open_theta, {f: "E" for f in FINGERS}
    motion, pose, _ = resolver.load(start, start_line)
    return list(pose.theta_deg_tick(motion.sample(motion.duration))[0]), dict(motion.final)


def _play_steps(steps: Sequence[Step], resolver: _Resolver, timeline: _Timeline, current: list[float],
                warnings: list[str]) -> tuple[list[float], dict[str, str]]:
    """Every step onto the timeline from ``current``: the posture it ends in and the last step's final."""
    final: dict[str, str] = {}
    for step in steps:
        motion, pose, _path = resolver.load(step.ref, step.line)
        for w in motion.warnings:
            if w not in warnings:
                warnings.append(w)
        current = _play_step(step, motion, pose, timeline, current, warnings)
        final = dict(motion.final)
    return current, final


def _play_step(step: Step, motion: Motion, pose: Pose, timeline: _Timeline, current: list[float],
               warnings: list[str]) -> list[float]:
    """One step: a transition, then its curves (``play: spectrum``) or straight to its end posture,
    then its hold; the posture it ends in."""
    label, source = step.ref, timeline.source
    if step.play == "spectrum":
        if motion.loop:
            raise UserError(f"{step.ref} loops forever (loop: true), so it cannot be played as a step",
                            _file(source), step.line)
        first = list(pose.theta_deg_tick(motion.sample(0.0))[0])
        timeline.move(label, current, first, step.transition, step.line)
        at, many = _gesture_path(motion, pose, step.speed)
        length = float(motion.duration) / step.speed
        passes = max(1, motion.repeat)
        for k in range(passes):
            timeline.add("gesture", label if passes == 1 else f"{label} ({k + 1}/{passes})", length, at, many)
        _warn_if_too_fast(warnings, many, length, timeline.hand, step, source)
        current = at(length)
    else:
        target = list(pose.theta_deg_tick(motion.sample(float(motion.duration)))[0])
        timeline.move(label, current, target, step.transition, step.line)
        current = target
    timeline.hold(label, current, step.hold)
    return current


def _peak_speed(many: Callable[[np.ndarray], np.ndarray], length: float, rate: float) -> np.ndarray:
    ts = np.linspace(0.0, length, max(3, math.ceil(length * rate) + 1))
    return np.max(np.abs(np.diff(many(ts), axis=0)), axis=0) / (ts[1] - ts[0])


def _warn_if_too_fast(warnings: list[str], many: Callable[[np.ndarray], np.ndarray], length: float, hand: HandModel,
                      step: Step, source: str) -> None:
    """A gesture played as its own curves may move a joint faster than the hand's max speed: say so,
    and whether a slower step ``speed:`` would help. It does not where a curve meets the open hand u0
    with nonzero du/dt: there θ grows like sqrt(u − u0), so the angle speed is unbounded at any scale
    (seen as a peak that keeps growing with the sampling rate)."""
    if length <= 0.0:
        return
    vmax = np.asarray(hand.max_speed_dps, dtype=float)
    coarse, fine = _peak_speed(many, length, 200.0), _peak_speed(many, length, 800.0)
    worst = int(np.argmax(fine / vmax))
    if fine[worst] <= vmax[worst] * (1.0 + 1e-6):
        return
    names = tuple(getattr(hand, "channels", ()) or CHANNELS)
    where = f"{source}:{step.line or 0}: {step.ref} moves {names[worst]} faster than the hand's max " \
            f"{vmax[worst]:.0f}°/s (play holds it to the max)"
    if fine[worst] > 1.5 * coarse[worst]:
        warnings.append(f"{where}: its curve reaches or leaves the open hand's u0 at speed, where the angle "
                        f"changes without bound (θ grows like sqrt(u − u0)); a slower step speed does not fix that")
    else:
        slower = step.speed * vmax[worst] / fine[worst]
        warnings.append(f"{where}: {fine[worst]:.0f}°/s; speed: {math.floor(slower * 100) / 100:g} on this step "
                        f"would stay within")


# --------------------------------------------------------------------------------------------------
# From the command line

def split_names(words: Sequence[str]) -> list[str]:
    """``["one two", "three,four"]`` → ``["one", "two", "three", "four"]``."""
    out: list[str] = []
    for word in words:
        out.extend(part for part in word.replace(",", " ").split() if part)
    return out


def sequence_from_names(names: Sequence[str], hand: HandModel, *, hold: float = DEFAULT_HOLD_S,
                        transition: TransitionSettings | None = None, library: str | None = None,
                        end: str = "stay", source: str = "<command line>") -> SequenceMotion:
    """Chain library gestures by name, each reached by a planned transition and held ``hold`` s."""
    if not names:
        raise UserError("no gesture names given (e.g. handctl sequence \"one two three\")")
    if not (0.0 <= hold <= MAX_HOLD_S) or not math.isfinite(hold):
        raise UserError(f"--hold must be between 0 and {MAX_HOLD_S:g} s, got {hold:g}")
    settings = transition or TransitionSettings()
    steps = [Step(n, hold, settings) for n in names]
    return build_sequence(steps, hand, source=source, name="-".join(names), library=library, end=end,
                          description=f"Gestures {', '.join(names)}, each held {hold:g} s.")


def sequence_yaml(names: Sequence[str], hold: float, transition: TransitionSettings, end: str = "stay",
                  library: str | None = None, command: str | None = None) -> str:
    """A sequence file that reproduces :func:`sequence_from_names` (for ``handctl sequence --out``)."""
    lines = []
    if command:
        lines.append(f"# Written by: {command}")
    lines.append(f"name: {'-'.join(names)}")
    lines.append(f'description: "Gestures {", ".join(names)}, each held {hold:g} s."')
    lines.append(f"hold: {hold:g}")
    parts = [f"shape: {transition.scaling.shape}"]
    if transition.scaling.shape in CURVED:
        parts.append(f"k: {transition.scaling.k:g}")
    parts.append(f"duration: {transition.duration:g}" if transition.duration is not None
                 else f"speed: {transition.speed:g}")
    lines.append("transition: {" + ", ".join(parts) + "}")
    if end != "stay":
        lines.append(f"end: {end}")
    if library:
        lines.append(f"library: {library}")
    lines.append("sequence:")
    for n in names:
        lines.append(f"  - {n}")
    return "\n".join(lines) + "\n"
