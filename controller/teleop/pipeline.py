"""One frame (or a whole clip) through the teleop chain: angles → One Euro → retarget → constraints.

Per frame: a frame without landmarks, or whose score is below ``min_score`` (an outlier), yields
nothing and the last command stands; after a gap longer than the hold the filter starts afresh (no
speed estimate across a gap). The human angles are filtered (the noise is theirs), then retargeted and
constrained last, so what comes out is always a feasible posture of the hand.

``Pipeline.step`` (one frame, the teleop tick) and ``process_clip`` (a whole clip, for ``capture``)
give the same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.model.pose import Pose
from controller.teleop.angles import joint_angles, joint_angles_tick
from controller.teleop.filter import FilterParams, OneEuro
from controller.teleop.frames import Clip
from controller.teleop.layout import ANGLES
from controller.teleop.retarget import Retarget

DEFAULT_HOLD_S = 0.25


class Pipeline:
    """The per-frame chain for one hand; not thread-safe (one feeder)."""

    def __init__(self, hand: Any, retarget: Retarget, params: FilterParams | None = None,
                 min_score: float | None = None, hold_s: float = DEFAULT_HOLD_S) -> None:
        self.hand = hand
        self.retarget = retarget
        self.params = params if params is not None else retarget.filter
        self.min_score = retarget.min_score if min_score is None else min_score
        self.hold_s = hold_s
        self.filter = OneEuro(self.params, len(ANGLES))
        self.constraints = getattr(hand, "constraints", None)
        # the hand's rules (a passive joint follows its driver) and constraints, as a posture is made
        # feasible everywhere else; every channel the retarget drives counts as given
        given = [c.channel for c in retarget.channels if c.source is not None]
        self.pose = Pose(hand, given) if self.constraints is not None and hasattr(hand, "kinematics") else None
        tick = getattr(self.pose, "feasible_tick", None)     # the rules then the constraints, where Pose has it
        if tick is None and self.constraints is not None:
            tick = self.constraints.apply_tick
        self._feasible_tick = tick
        # the tick path's generated code now, not at the 64th frame of the run (as MotionSource)
        prepare = getattr(self.pose if self.pose is not None else self.constraints, "prepare_tick", None)
        if prepare is not None:
            prepare()
        self.last_valid_t: float | None = None
        self.rejected = 0            # frames dropped for a low score
        self.dropouts = 0            # frames without a hand

    def accepts(self, landmarks: object, score: float) -> bool:
        if landmarks is None:
            self.dropouts += 1
            return False
        if score < self.min_score:
            self.rejected += 1
            return False
        return True

    def step(self, t: float, landmarks: list[list[float]] | np.ndarray | None, left: bool = False,
             score: float = 1.0) -> list[float] | None:
        """The command (degrees, the hand's channels, feasible) for one frame, or None if it is not used."""
        if not self.accepts(landmarks, score) or landmarks is None:
            return None
        if self.last_valid_t is not None and t - self.last_valid_t > self.hold_s:
            self.filter.reset()
        self.last_valid_t = t
        human = self.filter.step(t, joint_angles_tick(landmarks, left))
        return self.feasible(self.retarget.apply_tick(human))

    def feasible(self, theta: list[float]) -> list[float]:
        """A posture through the hand's rules and constraints (unchanged for a hand without them)."""
        tick = self._feasible_tick
        return list(tick(theta)[0]) if tick is not None else theta

    def feasible_many(self, theta: np.ndarray) -> np.ndarray:
        """``feasible`` for ``(N, channels)`` postures."""
        if self.pose is not None:
            return np.asarray(self.pose.constrain_many(theta)[0], dtype=float)
        if self.constraints is not None:
            return np.asarray(self.constraints.apply(theta)[0], dtype=float)
        return theta


@dataclass(frozen=True)
class ClipAngles:
    """A processed clip: the frames that were used, their human angles and the hand's commands."""

    t: np.ndarray              # (M,) seconds, the used frames' times
    lines: np.ndarray          # (M,) their lines in the clip file
    human: np.ndarray          # (M, len(ANGLES)) filtered human angles
    command: np.ndarray        # (M, channels) after retarget and constraints
    channels: tuple[str, ...]
    dropouts: int
    rejected: int


def process_clip(clip: Clip, hand: Any, retarget: Retarget, params: FilterParams | None = None,
                 min_score: float | None = None, hold_s: float = DEFAULT_HOLD_S,
                 zero_phase: bool = False) -> ClipAngles:
    """A whole clip at once (angles vectorized over frames, the filter run frame by frame).

    ``zero_phase``: run the filter forward, then backward over its output (offline only: a recording
    has its future). The two lags cancel, so a fitted gesture keeps the filmed timing, and the noise is
    smoothed twice. Without it the numbers are exactly ``Pipeline.step``'s (what teleop sends)."""
    pipe = Pipeline(hand, retarget, params, min_score, hold_s)
    present = clip.present
    used = present & (clip.score >= pipe.min_score)
    dropouts = int((~present).sum())
    rejected = int((present & ~used).sum())
    t = clip.t[used]
    raw = joint_angles(clip.landmarks[used], clip.left[used]) if used.any() else np.empty((0, len(ANGLES)))
    human = _filtered(pipe.filter, t, raw, hold_s)
    if zero_phase:
        pipe.filter.reset()
        human = _filtered(pipe.filter, -t[::-1], human[::-1], hold_s)[::-1]
    command = retarget.apply(human)
    if command.shape[0]:
        command = pipe.feasible_many(command)
    return ClipAngles(t, clip.lines[used], human, command, retarget.names, dropouts, rejected)


def _filtered(one_euro: OneEuro, t: np.ndarray, raw: np.ndarray, hold_s: float) -> np.ndarray:
    """The filter run over a clip's frames in order, starting afresh after every gap over the hold."""
    out = np.empty_like(raw)
    last: float | None = None
    for k in range(raw.shape[0]):
        if last is not None and t[k] - last > hold_s:
            one_euro.reset()
        last = float(t[k])
        out[k] = one_euro.step(last, raw[k].tolist())
    return out
