"""Runs a plan: the realtime loop's target source for a rehab session.

``SessionSource.target(t, feedback)`` walks the plan's reps and steps on a *session clock* that stops
while paused, and returns the commanded joint angles. It also

- pauses/resumes, skips a block and stops (ramp to rest) when ``Controls`` asks (keys, signals, the
  clinic's buttons);
- reverses on load: when a servo's load passes the profile's threshold during a flexion move or a
  hold in flexion (two feedback samples in a row, so one glitch does not count), it moves back to the
  excursion's start,
  holds, then flexes again to ``reduce_to`` of the ROM it had reached; after ``stop_after`` reversals
  in a row (a rep completed without a reversal ends a run) the session stops;
- measures each rep from feedback (achieved ROM per joint, peak load per servo) and emits events
  (``rep_start``, ``rep``, ``trace`` — load and angle of the exercised joints at 10 Hz, one small event
  per second —, ``reversal``, ``pause``, ``resume``, ``skip``, ``stop``, ``fault``, ``session_end``) to a
  sink, the JSONL log;
- never lets a command leave the effective limits or move faster than the per-joint caps.

It does no I/O itself, so tests can drive it with plain data.
"""
from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from controller.names import CHANNEL_INDEX
from controller.rehab.events import Event, SessionEnd, Where
from controller.rehab.events import Rep as RepEvent
from controller.rehab.limits import Limiter
from controller.rehab.planner import Hold, Move, Plan, Play, Rep, Step
from controller.rehab.trajectory import interpolate, move_duration, progress

if TYPE_CHECKING:
    from controller.play.source import Feedback

TRACE_PERIOD_S = 0.1
TRACE_FLUSH_S = 1.0      # a trace event (10 samples) per second: small writes, at most 1 s lost on a kill
CONFIRM_SAMPLES = 2      # load above threshold on this many feedback samples in a row → reversal
ENDPOINT_TOL_DEG = 1e-6



REQUESTS = ("pause", "pause_on", "resume", "skip", "stop")


class Controls:
    """Requests from keys, signals or the clinic; safe to set from a signal handler or another thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: list[str] = []

    def request(self, what: str) -> None:
        """``"pause"`` (toggle: a key, SIGUSR1), ``"pause_on"`` / ``"resume"`` (pause or resume, whatever
        the state: a button pressed twice does the same once), ``"skip"`` (the block) or ``"stop"``."""
        if what not in REQUESTS:
            raise ValueError(what)
        with self._lock:
            self._pending.append(what)

    def take(self) -> list[str]:
        if not self._pending:
            return []
        with self._lock:
            out, self._pending = self._pending, []
        return out


@dataclass
class ReversalSettings:
    thresholds: dict[int, float]             # servo id -> load fraction
    channels: dict[int, str]                 # servo id -> channel it drives
    hold_s: float
    reduce_to: float
    stop_after: int


@dataclass
class Progress:
    """What a status line shows."""

    rep: Rep | None
    step_label: str
    paused: bool
    session_s: float
    remaining_s: float
    fraction: float
    reps_done: int
    reps_planned: int
    stopping: bool
    # for a live view (the clinic): the posture commanded now and the newest read, per exercised joint
    posture_deg: dict[str, float] = field(default_factory=dict)
    feedback_deg: dict[str, float] = field(default_factory=dict)
    reached_deg: dict[str, tuple[float, float]] = field(default_factory=dict)   # this rep so far, from feedback
    load: dict[str, float] = field(default_factory=dict)                        # |load| per joint, newest read
    reversals: int = 0                                                          # this run, so far


@dataclass
class _RepStats:
    started_s: float
    lo: dict[str, float] = field(default_factory=dict)
    hi: dict[str, float] = field(default_factory=dict)
    peak_load: dict[str, float] = field(default_factory=dict)
    reversals: int = 0
    pauses: int = 0
    faults: list[str] = field(default_factory=list)
    motion_s: float = 0.0
    hold_s: float = 0.0
    rest_s: float = 0.0
    trace_t: list[float] = field(default_factory=list)
    trace_load: dict[str, list[float | None]] = field(default_factory=dict)
    trace_deg: dict[str, list[float | None]] = field(default_factory=dict)
    next_trace_s: float = 0.0
    trace_from_s: float = 0.0


def _r(x: float, nd: int = 2) -> float:
    return round(float(x), nd)


class SessionSource:
    """The loop's source for a session; see the module docstring."""

    reacts_to_feedback = True    # reverse-on-load: always sampled with the newest read (see loop.Source)

    def __init__(self, plan: Plan, emit: Callable[[Event], None], reversal: ReversalSettings | None = None,
                 controls: Controls | None = None, start_rep: int = 0, elapsed_offset_s: float = 0.0,
                 wall: Callable[[], float] = time.time, status: Callable[[Progress], None] | None = None,
                 status_period_s: float = 0.25) -> None:
        self.plan = plan
        self.emit = emit
        self.reversal = reversal
        self.controls = controls or Controls()
        self.wall = wall
        self.rep_i = start_rep
        self.elapsed_offset = elapsed_offset_s
        self.session_s = 0.0                 # session clock of this run (stops while paused)
        self.last_t: float | None = None
        self.paused = False
        self.pause_started: float | None = None
        self.cmd: list[float] = []            # the posture commanded now (filled by the first target())
        self.started = False
        self.steps: list[Step] = []
        self.step_i = 0
        self.step_t0 = 0.0
        self.step_from: list[float] = []
        self.step_dur = 0.0
        self.stats: _RepStats | None = None
        self.in_a_row = 0
        self.over_count: dict[int, int] = {}
        self.ending: str | None = None       # reason once the session is ending (ramp to rest, then None)
        self.ended = False
        self.reps_done = 0
        self.fault_seen: dict[int, tuple[str, ...]] = {}
        self.block_limits = {b.index: b.limits for b in plan.blocks}
        self.block_kinds = {b.index: b.kind for b in plan.blocks}
        self.limiters = {b.index: Limiter(b.limits, plan.hand.constrain) for b in plan.blocks}
        self.last_active: tuple[str, ...] = ()
        self.channels = dict(plan.hand.servo_channels)
        self.tick_dt = 0.0
        self.status = status
        self.status_period_s = status_period_s
        self.next_status_t = 0.0
        self.end_reason = ""
        self.last_feedback: Feedback | None = None
        self.reversals = 0

    # -- public -------------------------------------------------------------------------------
    @property
    def current_rep(self) -> Rep | None:
        return self.plan.reps[self.rep_i] if self.rep_i < len(self.plan.reps) else None

    def progress(self) -> Progress:
        rep = self.current_rep
        planned = self.plan.planned_s
        remaining = self.plan.remaining_s(self.rep_i + 1) if rep is not None else 0.0
        if rep is not None:
            remaining += max(0.0, rep.planned_s - (self.session_s - (self.stats.started_s if self.stats else self.session_s)))
        label = ""
        if self.steps and self.step_i < len(self.steps):
            label = self.steps[self.step_i].label
        done_s = max(0.0, planned - remaining)
        out = Progress(rep, label, self.paused, self.session_s + self.elapsed_offset, remaining,
                       done_s / planned if planned > 0 else 1.0, self.reps_done, len(self.plan.reps),
                       self.ending is not None, reversals=self.reversals)
        if rep is not None:
            self._live_fields(rep, out)
        return out

    def _live_fields(self, rep: Rep, out: Progress) -> None:
        """The exercised joints' commanded and measured angles, reached range and load (a live view's)."""
        cmd, fb, stats = self.cmd, self.last_feedback, self.stats
        by_channel: dict[str, float] = {}
        if fb is not None:
            for sid, load in (fb.load or {}).items():
                if load is not None and sid in self.channels:
                    by_channel[self.channels[sid]] = round(abs(float(load)), 3)
        for joint in rep.joints:
            i = CHANNEL_INDEX[joint]
            if cmd:
                out.posture_deg[joint] = round(cmd[i], 1)
            if fb is not None:
                v = fb.theta_deg[i]
                if v is not None and v == v:
                    out.feedback_deg[joint] = round(float(v), 1)
            if stats is not None and joint in stats.lo:
                out.reached_deg[joint] = (round(stats.lo[joint], 1), round(stats.hi[joint], 1))
            if joint in by_channel:
                out.load[joint] = by_channel[joint]

    def finish(self, reason: str, detail: str = "") -> None:
        """Log the end of the session (the runner calls this when the loop stopped it)."""
        if self.ended:
            return
        self.ended = True
        self.end_reason = reason
        if self.stats is not None and self.current_rep is not None:
            self._emit_rep(self.current_rep, completed=False, reason=reason)
        event: SessionEnd = {"event": "session_end", "reason": reason, "reps_completed": self.reps_done,
                        "next_rep": self.rep_i, "session_s": _r(self.session_s + self.elapsed_offset)}
        if detail:
            event["detail"] = detail
        self._send(event)

    def target(self, t: float, feedback: Feedback | None) -> list[float] | None:
        dt = 0.0 if self.last_t is None else max(0.0, t - self.last_t)
        self.last_t = t
        self.tick_dt = dt if not self.paused else 0.0
        if not self.started:
            self.started = True
            self._start()
        for request in self.controls.take():
            self._control(request)
        if not self.paused:
            self.session_s += dt
            if self.stats is not None:
                self._account(dt)
        if self.ended:
            return None       # the last posture was sent on the previous call
        if feedback is not None:
            self._observe(feedback)
        if not self.paused:
            self._advance()
        if self.status is not None and t >= self.next_status_t:
            self.next_status_t = t + self.status_period_s
            self.status(self.progress())
        return list(self.cmd)

    # -- steps ----------------------------------------------------------------------------------
    def _start(self) -> None:
        rep = self.current_rep
        if rep is None:
            self.cmd = list(self.plan.rest_posture)
            self.ending = "completed"
            return
        first = next((s for s in rep.steps if isinstance(s, Move)), None)
        self.cmd = list(first.target) if first is not None else list(self.plan.rest_posture)
        self._begin_rep()

    def _begin_rep(self) -> None:
        rep = self.current_rep
        assert rep is not None
        self.steps = list(rep.steps)
        self.stats = _RepStats(started_s=self.session_s)
        self._send({"event": "rep_start", "rep_index": rep.index, "block": rep.block, "block_name": rep.block_name,
                    "set": rep.set, "rep": rep.rep, "session_s": _r(self.session_s + self.elapsed_offset)})
        self._begin_step(0)

    def _begin_step(self, i: int) -> None:
        self.step_i = i
        self.step_t0 = self.session_s
        self.step_from = list(self.cmd)
        if i >= len(self.steps):
            self.step_dur = 0.0
            return
        step = self.steps[i]
        if isinstance(step, Move):
            self.step_dur = move_duration(self.step_from, step.target, step.caps_dps)
        elif isinstance(step, Hold):
            self.step_dur = step.seconds
        else:
            self.step_dur = step.duration_s
        self.over_count.clear()

    def _advance(self) -> None:
        while True:
            if self.step_i >= len(self.steps):
                if not self._next_rep():
                    return
                continue
            step = self.steps[self.step_i]
            elapsed = self.session_s - self.step_t0
            if isinstance(step, Move):
                tau = elapsed / self.step_dur if self.step_dur > 0 else 1.0
                wanted = interpolate(self.step_from, step.target, progress(tau))
                self._command(wanted, step.caps_dps)
                if tau < 1.0:
                    return
            elif isinstance(step, Hold):
                if elapsed < self.step_dur:
                    return
            else:
                wanted = step.frames(min(elapsed, step.duration_s))
                self._command(wanted, step.caps_dps)
                if elapsed < step.duration_s:
                    return
            self._begin_step(self.step_i + 1)

    def _command(self, wanted: Sequence[float], caps: Sequence[float]) -> None:
        """Limit (box, constraints, box) and rate-limit the wanted posture into ``self.cmd``.

        Planned moves already respect the caps; the rate limit catches what the hand's constraint
        projection or a gesture would otherwise make faster. Both limits are convex-safe: a step from
        one in-box posture towards another stays in the box.
        """
        rep = self.current_rep
        block = rep.block if rep is not None else self.plan.blocks[0].index
        safe, self.last_active = self.limiters[block](wanted)
        cmd = self.cmd
        assert cmd is not None
        dt = self.tick_dt
        for i, v in enumerate(safe):
            room = caps[i] * dt * (1.0 + 1e-6) + 1e-9
            d = v - cmd[i]
            cmd[i] = v if -room <= d <= room else cmd[i] + (room if d > 0 else -room)

    def _next_rep(self) -> bool:
        """The current rep is done (or is being left); move on. False when nothing is left to do."""
        if self.ending is not None:
            self.finish(self.ending)
            return False
        rep = self.current_rep
        if rep is not None and self.stats is not None:
            if self.stats.reversals == 0:
                self.in_a_row = 0        # a rep without a reversal ends the run of reversals
            self._emit_rep(rep, completed=True)
            self.reps_done += 1
        self.rep_i += 1
        timer = self.plan.script.timer_s
        if timer is not None and self.session_s + self.elapsed_offset >= timer / self.plan.speed_factor:
            self._end("timer")
            return True
        if self.current_rep is None:
            self._end("completed")
            return True
        self._begin_rep()
        return True

    def _end(self, reason: str) -> None:
        """Ramp to the rest posture at the session's speed caps, then finish with ``reason``."""
        self.ending = reason
        self.stats = None
        caps = self.plan.blocks[0].limits.max_speed_dps
        rest = self.plan.rest_posture
        self.steps = [Move(rest, tuple(caps), False, rest, "to rest")]
        self._begin_step(0)

    # -- controls -------------------------------------------------------------------------------
    def _control(self, request: str) -> None:
        if self.ended or self.ending is not None:
            return
        now = _r(self.session_s + self.elapsed_offset)
        if request in ("pause_on", "resume"):
            if self.paused == (request == "pause_on"):
                return         # already so: nothing to do, nothing to log
            request = "pause"
        if request == "pause":
            self.paused = not self.paused
            if self.paused:
                self.pause_started = self.wall()
                if self.stats is not None:
                    self.stats.pauses += 1
                self._send({"event": "pause", "session_s": now, **self._where()})
            else:
                paused_s = self.wall() - (self.pause_started or self.wall())
                self._send({"event": "resume", "session_s": now, "paused_s": _r(paused_s), **self._where()})
        elif request == "skip":
            rep = self.current_rep
            if rep is None:
                return
            self.paused = False
            self._send({"event": "skip", "session_s": now, **self._where()})
            if self.stats is not None:
                self._emit_rep(rep, completed=False, reason="skipped")
            nxt = next((r.index for r in self.plan.reps[self.rep_i:] if r.block != rep.block), None)
            if nxt is None:
                self.rep_i = len(self.plan.reps)
                self._end("completed")
                return
            self.rep_i = nxt
            self._begin_rep()
        elif request == "stop":
            self.paused = False
            self._send({"event": "stop", "session_s": now, **self._where()})
            if self.stats is not None and self.current_rep is not None:
                self._emit_rep(self.current_rep, completed=False, reason="stopped")
            self._end("stopped")

    def _where(self) -> Where:
        rep = self.current_rep
        if rep is None:
            return {}
        return {"rep_index": rep.index, "block_name": rep.block_name, "set": rep.set, "rep": rep.rep}

    # -- feedback -------------------------------------------------------------------------------
    def _account(self, dt: float) -> None:
        stats = self.stats
        assert stats is not None
        if self.step_i < len(self.steps):
            step = self.steps[self.step_i]
            if isinstance(step, Hold):
                if step.rest:
                    stats.rest_s += dt
                else:
                    stats.hold_s += dt
            else:
                stats.motion_s += dt

    def _observe(self, fb: Feedback) -> None:
        self.last_feedback = fb
        self._faults(fb)
        rep = self.current_rep
        stats = self.stats
        if rep is None or stats is None:
            return
        theta = fb.theta_deg
        for channel in rep.joints:
            v = theta[CHANNEL_INDEX[channel]]
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            if channel not in stats.lo or v < stats.lo[channel]:
                stats.lo[channel] = v
            if channel not in stats.hi or v > stats.hi[channel]:
                stats.hi[channel] = v
        channels = self.channels
        loads = fb.load or {}
        for sid, load in loads.items():
            if load is None:
                continue
            channel = channels.get(sid, f"servo{sid}")
            mag = abs(load)
            if mag > stats.peak_load.get(channel, -1.0):
                stats.peak_load[channel] = mag
        if self.session_s >= stats.next_trace_s:
            stats.next_trace_s = self.session_s + TRACE_PERIOD_S
            if stats.trace_t and self.session_s - stats.trace_from_s >= TRACE_FLUSH_S:
                self._flush_trace(rep, stats)
            if not stats.trace_t:
                stats.trace_from_s = self.session_s
            stats.trace_t.append(_r(self.session_s + self.elapsed_offset))
            by_channel = {channels.get(sid, ""): load for sid, load in loads.items()}
            for channel in rep.joints:
                load = by_channel.get(channel)
                stats.trace_load.setdefault(channel, []).append(None if load is None else _r(abs(load), 3))
                v = theta[CHANNEL_INDEX[channel]]
                stats.trace_deg.setdefault(channel, []).append(None if v is None or v != v else _r(v, 1))
        self._check_load(fb)

    def _flush_trace(self, rep: Rep, stats: _RepStats) -> None:
        if not stats.trace_t:
            return
        self._send({"event": "trace", "rep_index": rep.index, "block": rep.block, "t": stats.trace_t,
                    "load": stats.trace_load, "deg": stats.trace_deg})
        stats.trace_t, stats.trace_load, stats.trace_deg = [], {}, {}

    def _faults(self, fb: Feedback) -> None:
        for sid, names in (fb.errors or {}).items():
            names = tuple(names or ())
            if names != self.fault_seen.get(sid, ()):
                self.fault_seen[sid] = names
                if names:
                    text = f"servo {sid}: {', '.join(names)}"
                    if self.stats is not None:
                        self.stats.faults.append(text)
                    self._send({"event": "fault", "servo": sid, "errors": list(names),
                                "session_s": _r(self.session_s + self.elapsed_offset), **self._where()})

    def _check_load(self, fb: Feedback) -> None:
        policy = self.reversal
        if policy is None or self.paused or self.ending is not None or self.step_i >= len(self.steps):
            return
        step = self.steps[self.step_i]
        armed = ((isinstance(step, Move) and step.flexion) or isinstance(step, Play)
                 or (isinstance(step, Hold) and step.retreat is not None))
        if not armed:
            self.over_count.clear()
            return
        for sid, limit in policy.thresholds.items():
            load = (fb.load or {}).get(sid)
            if load is None or abs(load) <= limit:
                self.over_count.pop(sid, None)
                continue
            self.over_count[sid] = self.over_count.get(sid, 0) + 1
            if self.over_count[sid] >= CONFIRM_SAMPLES:
                self._reverse(sid, float(load), limit, fb)
                return

    def _reverse(self, sid: int, load: float, limit: float, fb: Feedback) -> None:
        policy = self.reversal
        assert policy is not None and self.stats is not None
        rep = self.current_rep
        assert rep is not None
        step = self.steps[self.step_i]
        channel = policy.channels.get(sid)
        self.in_a_row += 1
        self.reversals += 1
        self.stats.reversals += 1
        angle = fb.theta_deg[CHANNEL_INDEX[channel]] if channel in CHANNEL_INDEX else None
        commanded = self.cmd[CHANNEL_INDEX[channel]] if channel in CHANNEL_INDEX and self.cmd else None
        self._send({"event": "reversal", "servo": sid, "joint": channel,
                    "angle_deg": None if angle is None or angle != angle else _r(angle, 1),
                    "commanded_deg": None if commanded is None else _r(commanded, 1),
                    "load": _r(load, 3), "threshold": limit, "in_a_row": self.in_a_row,
                    "session_s": _r(self.session_s + self.elapsed_offset), **self._where()})
        retreat = step.retreat
        assert retreat is not None
        if self.in_a_row >= policy.stop_after:
            self._emit_rep(rep, completed=False, reason="reversals")
            self.stats = None
            self._end("reversals")
            return
        caps = step.caps_dps if not isinstance(step, Hold) else tuple(self.block_limits[rep.block].max_speed_dps)
        f = policy.reduce_to
        again: list[Step]
        if isinstance(step, Play):
            # Replay the gesture from its start, scaled towards the start posture.
            frames = step.frames
            again = [Play(step.duration_s, lambda tt: [a + (b - a) * f for a, b in zip(retreat, frames(tt), strict=False)],
                          caps, retreat, f"{step.label} (reduced)")]
        else:
            reached = list(self.cmd or retreat)
            reduced = self.limiters[rep.block].posture([a + (b - a) * f for a, b in zip(retreat, reached, strict=False)])
            again = [Move(reduced, caps, True, retreat, f"{step.label} (reduced)")]
            if isinstance(step, Hold):     # a spasm while held flexed: hold again, at the reduced posture
                again.append(Hold(step.seconds, f"{step.label} (reduced)", retreat=retreat))
        reverse = Move(retreat, caps, False, retreat, "reverse (load)")
        self.steps = [*self.steps[:self.step_i], reverse, Hold(policy.hold_s, "hold after reversal"), *again,
                      *self.steps[self.step_i + 1:]]
        self._begin_step(self.step_i)

    # -- events ---------------------------------------------------------------------------------
    def _emit_rep(self, rep: Rep, completed: bool, reason: str = "") -> None:
        stats = self.stats
        if stats is None:
            return
        self._flush_trace(rep, stats)
        self.stats = None
        rom = {c: [_r(stats.lo[c], 1), _r(stats.hi[c], 1)] for c in rep.joints if c in stats.lo}
        event: RepEvent = {
            "event": "rep", "rep_index": rep.index, "block": rep.block, "block_name": rep.block_name,
            "set": rep.set, "rep": rep.rep, "completed": completed,
            "t_start": _r(stats.started_s + self.elapsed_offset), "t_end": _r(self.session_s + self.elapsed_offset),
            "rom_fraction": _r(rep.rom_fraction, 3),
            "target_deg": {c: [_r(a, 1), _r(b, 1)] for c, (a, b) in rep.targets_deg.items()},
            "rom_deg": rom,
            "peak_load": {c: _r(v, 3) for c, v in sorted(stats.peak_load.items())},
            "reversals": stats.reversals, "pauses": stats.pauses, "faults": stats.faults,
            "motion_s": _r(stats.motion_s), "hold_s": _r(stats.hold_s), "rest_s": _r(stats.rest_s),
        }
        if self.block_kinds.get(rep.block) == "gesture":
            event["time_scale"] = _r(rep.speed_dps, 3)
        else:
            event["speed_dps"] = _r(rep.speed_dps, 3)
        if reason:
            event["reason"] = reason
        self._send(event)

    def _send(self, event: Event) -> None:
        event.setdefault("wall", _r(self.wall(), 3))
        self.emit(event)


def reversal_settings(plan: Plan) -> ReversalSettings | None:
    """Per-servo thresholds for this hand from the profile (None: the profile sets none)."""
    profile = plan.profile
    if profile is None:
        return None
    policy = profile.reversal
    channels = dict(plan.hand.servo_channels)
    thresholds = {}
    for sid, channel in channels.items():
        value = policy.threshold_for(sid, channel)
        if value is not None:
            thresholds[sid] = value
    for sid in policy.by_servo:
        thresholds[sid] = policy.by_servo[sid].value
    if not thresholds:
        return None
    return ReversalSettings(thresholds, channels, policy.hold_s, policy.reduce_to, policy.stop_after)


__all__ = ["REQUESTS", "Controls", "Progress", "ReversalSettings", "SessionSource", "reversal_settings"]
