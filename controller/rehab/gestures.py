"""Gesture blocks: a gesture (or sequence) file played once per rep, inside the effective limits.

The motion is sampled through the hand's pose pipeline (u → θ, dip rule, constraints), scaled
towards its first frame by the rep's ROM fraction (progression, warm-up), then limited like every
other posture. Its time scale is the block's factor; if the limited motion would still move a joint
faster than that joint's cap, the gesture is slowed as a whole (its shape is kept) and a notice says so.
"""
from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

from controller.names import CHANNELS
from controller.rehab.limits import EffectiveLimits, Limiter
from controller.rehab.planner import GesturePlan, Hold, Move, Notice, Play, Step, warmup_fraction
from controller.rehab.script import Block

if TYPE_CHECKING:
    from controller.model.hand import HandModel

SAMPLE_HZ = 100.0
MOVING_DEG = 0.5


def gesture_loader(hand: HandModel) -> Callable[[Block, EffectiveLimits, Limiter, str, float], GesturePlan]:
    """The planner's hook for gesture blocks, for one hand model."""

    def load(block: Block, limits: EffectiveLimits, limiter: Limiter, script_source: str,
             factor: float) -> GesturePlan:
        from controller.model.pose import Pose
        from controller.motion.load import load_motion

        assert block.gesture_path is not None
        motion = load_motion(block.gesture_path, hand)
        pose = Pose(hand, motion.given)
        notices: list[Notice] = []
        line = block.key_lines.get("gesture", block.line)

        def raw(t: float) -> list[float]:
            return list(pose.theta_deg_tick(motion.sample(t))[0])

        duration = float(motion.duration)
        n = max(2, int(duration * SAMPLE_HZ) + 1)
        times = [duration * i / (n - 1) for i in range(n)]
        frames = [raw(t) for t in times]
        anchor = frames[0]
        for i, channel in enumerate(CHANNELS):
            want = max(f[i] for f in frames)
            if want > limits.hi[i] + 0.05:
                notices.append(Notice(f"block {block.name!r} (gesture {motion.name}) asks {channel} up to {want:.1f}° "
                                      f"but {limits.hi_from[i].says()} allows {limits.hi[i]:g}°; it will be limited "
                                      f"to {limits.hi[i]:g}°", script_source, line))
            low = min(f[i] for f in frames)
            if low < limits.lo[i] - 0.05:
                notices.append(Notice(f"block {block.name!r} (gesture {motion.name}) asks {channel} down to {low:.1f}° "
                                      f"but {limits.lo_from[i].says()} allows {limits.lo[i]:g}°; it will be limited "
                                      f"to {limits.lo[i]:g}°", script_source, line))
        limited = [limiter.posture(f) for f in frames]
        dt = duration / (n - 1)
        slow = 1.0
        for i in range(len(CHANNELS)):
            peak = max(abs(b[i] - a[i]) for a, b in itertools.pairwise(limited)) / dt if dt > 0 else 0.0
            base = block.speed.factor or 1.0
            need = peak * base * factor
            if need > limits.max_speed_dps[i] > 0:
                slow = min(slow, limits.max_speed_dps[i] / need)
        if slow < 1.0:
            notices.append(Notice(f"block {block.name!r} (gesture {motion.name}) would move faster than the speed "
                                  f"limits allow; it will play at x{slow:.2f} of its speed", script_source,
                                  block.key_lines.get("speed", line)))

        def rep(set_i: int, k: int, first_in_set: bool, cli_factor: float):
            rom_f = block.progression.rom_fraction(set_i) * warmup_fraction(block, k)
            scale = (block.speed.factor or 1.0) * block.progression.speed_step_factor ** set_i * cli_factor * slow
            play_s = duration / scale
            start = limiter.posture(anchor)

            def at(t: float, rom_f: float = rom_f, scale: float = scale) -> list[float]:
                theta = raw(min(duration, t * scale))
                return limiter(tuple(a + (b - a) * rom_f for a, b in zip(anchor, theta, strict=False)))[0]

            caps = tuple(limits.max_speed_dps)
            steps: list[Step] = []
            if first_in_set and set_i > 0 and block.rest_s > 0:
                steps.append(Hold(block.rest_s / cli_factor, f"rest before set {set_i + 1}", rest=True))
            steps.append(Move(start, caps, False, start, "to start"))
            steps.append(Play(play_s, at, caps, start, f"play {motion.name}"))
            if block.holds.flexed > 0:
                steps.append(Hold(block.holds.flexed / cli_factor, f"hold {motion.name}", retreat=start))
            steps.append(Move(start, caps, False, start, "back"))
            if block.holds.extended > 0:
                steps.append(Hold(block.holds.extended / cli_factor, "hold start"))
            span: dict[str, tuple[float, float]] = {}
            scaled = [at(t / scale) for t in times]
            for i, channel in enumerate(CHANNELS):
                lo = min(f[i] for f in scaled)
                hi = max(f[i] for f in scaled)
                if hi - lo > MOVING_DEG:
                    span[channel] = (lo, hi)
            return steps, rom_f, scale, span

        return GesturePlan(rep, notices)

    return load
