"""Gesture blocks: a gesture (or sequence) file played once per rep, inside the effective limits.

The motion is sampled through the hand's pose pipeline (u → θ, dip rule, constraints), scaled
towards its first frame by the rep's ROM fraction (progression, warm-up), then limited like every
other posture. Its time scale is the block's factor; if the limited motion would still move a joint
faster than that joint's cap, the gesture is slowed as a whole (its shape is kept) and a notice says so.
"""
from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from controller.names import CHANNELS
from controller.rehab.limits import EffectiveLimits, Limiter
from controller.rehab.planner import GesturePlan, Hold, Move, Notice, Play, RepParts, Step, warmup_fraction
from controller.rehab.script import Block

if TYPE_CHECKING:
    from controller.model.hand import HandModel

SAMPLE_HZ = 100.0
MOVING_DEG = 0.5


def gesture_loader(hand: HandModel) -> Callable[[Block, EffectiveLimits, Limiter, str, float], GesturePlan]:
    """The planner's hook for gesture blocks, for one hand model."""

    def load(block: Block, limits: EffectiveLimits, limiter: Limiter, script_source: str,
             factor: float) -> GesturePlan:
        return _load(hand, block, limits, limiter, script_source, factor)

    return load


@dataclass(frozen=True)
class _Sampled:
    """A gesture's motion sampled at SAMPLE_HZ through the hand's pose pipeline, before any limits."""

    name: str
    duration: float
    times: list[float]
    frames: list[list[float]]                # joint angles (CHANNELS order) at ``times``
    raw: Callable[[float], list[float]]      # joint angles at any motion time


def _load(hand: HandModel, block: Block, limits: EffectiveLimits, limiter: Limiter, script_source: str,
          factor: float) -> GesturePlan:
    """Load and sample a gesture block's motion; its reps, and what the limits will change in it."""
    from controller.model.pose import Pose
    from controller.motion.load import load_motion

    assert block.gesture_path is not None
    motion = load_motion(block.gesture_path, hand)
    pose = Pose(hand, motion.given)

    def raw(t: float) -> list[float]:
        return list(pose.theta_deg_tick(motion.sample(t))[0])

    duration = float(motion.duration)
    n = max(2, int(duration * SAMPLE_HZ) + 1)
    times = [duration * i / (n - 1) for i in range(n)]
    sampled = _Sampled(motion.name, duration, times, [raw(t) for t in times], raw)
    line = block.key_lines.get("gesture", block.line)
    notices = _range_notices(block, sampled, limits, script_source, line)
    slow = _slowdown(block, sampled, limits, limiter, factor)
    if slow < 1.0:
        notices.append(Notice(f"block {block.name!r} (gesture {motion.name}) would move faster than the speed "
                              f"limits allow; it will play at x{slow:.2f} of its speed", script_source,
                              block.key_lines.get("speed", line)))
    return GesturePlan(_GestureReps(block, limits, limiter, sampled, slow).rep, notices)


def _range_notices(block: Block, sampled: _Sampled, limits: EffectiveLimits, script_source: str,
                   line: int | None) -> list[Notice]:
    """A notice per joint the gesture moves beyond the effective limits (it will be limited there)."""
    notices: list[Notice] = []
    frames = sampled.frames
    for i, channel in enumerate(CHANNELS):
        want = max(f[i] for f in frames)
        if want > limits.hi[i] + 0.05:
            notices.append(Notice(f"block {block.name!r} (gesture {sampled.name}) asks {channel} up to {want:.1f}° "
                                  f"but {limits.hi_from[i].says()} allows {limits.hi[i]:g}°; it will be limited "
                                  f"to {limits.hi[i]:g}°", script_source, line))
        low = min(f[i] for f in frames)
        if low < limits.lo[i] - 0.05:
            notices.append(Notice(f"block {block.name!r} (gesture {sampled.name}) asks {channel} down to {low:.1f}° "
                                  f"but {limits.lo_from[i].says()} allows {limits.lo[i]:g}°; it will be limited "
                                  f"to {limits.lo[i]:g}°", script_source, line))
    return notices


def _slowdown(block: Block, sampled: _Sampled, limits: EffectiveLimits, limiter: Limiter, factor: float) -> float:
    """The time scale (<= 1) at which the limited motion moves no joint faster than its cap."""
    limited = [limiter.posture(f) for f in sampled.frames]
    dt = sampled.duration / (len(sampled.times) - 1)
    slow = 1.0
    for i in range(len(CHANNELS)):
        peak = max(abs(b[i] - a[i]) for a, b in itertools.pairwise(limited)) / dt if dt > 0 else 0.0
        base = block.speed.factor or 1.0
        need = peak * base * factor
        if need > limits.max_speed_dps[i] > 0:
            slow = min(slow, limits.max_speed_dps[i] / need)
    return slow


@dataclass(frozen=True)
class _GestureReps:
    """Builds a gesture block's reps: to the start, play the motion (scaled, limited), hold, back."""

    block: Block
    limits: EffectiveLimits
    limiter: Limiter
    sampled: _Sampled
    slow: float                # the time scale that keeps the motion inside the speed caps

    def rep(self, set_i: int, k: int, first_in_set: bool, cli_factor: float) -> RepParts:
        block, name = self.block, self.sampled.name
        rom_f = block.progression.rom_fraction(set_i) * warmup_fraction(block, k)
        scale = (block.speed.factor or 1.0) * block.progression.speed_step_factor ** set_i * cli_factor * self.slow
        play_s = self.sampled.duration / scale
        start = self.limiter.posture(self.sampled.frames[0])
        at = self._frames(rom_f, scale)
        caps = tuple(self.limits.max_speed_dps)
        steps: list[Step] = []
        if first_in_set and set_i > 0 and block.rest_s > 0:
            steps.append(Hold(block.rest_s / cli_factor, f"rest before set {set_i + 1}", rest=True))
        steps.append(Move(start, caps, False, start, "to start"))
        steps.append(Play(play_s, at, caps, start, f"play {name}"))
        if block.holds.flexed > 0:
            steps.append(Hold(block.holds.flexed / cli_factor, f"hold {name}", retreat=start))
        steps.append(Move(start, caps, False, start, "back"))
        if block.holds.extended > 0:
            steps.append(Hold(block.holds.extended / cli_factor, "hold start"))
        return steps, rom_f, scale, self._span([at(t / scale) for t in self.sampled.times])

    def _frames(self, rom_f: float, scale: float) -> Callable[[float], list[float]]:
        """Limited joint angles at play time t: the motion at ``scale``, ``rom_f`` of the way from its first frame."""
        raw, duration, anchor, limiter = self.sampled.raw, self.sampled.duration, self.sampled.frames[0], self.limiter

        def at(t: float) -> list[float]:
            theta = raw(min(duration, t * scale))
            return limiter(tuple(a + (b - a) * rom_f for a, b in zip(anchor, theta, strict=False)))[0]

        return at

    @staticmethod
    def _span(frames: list[list[float]]) -> dict[str, tuple[float, float]]:
        """[min, max] of each joint the played frames move by more than MOVING_DEG."""
        span: dict[str, tuple[float, float]] = {}
        for i, channel in enumerate(CHANNELS):
            lo = min(f[i] for f in frames)
            hi = max(f[i] for f in frames)
            if hi - lo > MOVING_DEG:
                span[channel] = (lo, hi)
        return span
