"""The realtime loop: a fixed-rate tick from absolute deadlines that drives the hand over the bus.

Per tick: ``source.target(t, feedback)`` (joint angles, constrained) → safety back-off ceilings →
slew limit (the hand's ``max_speed_dps``) → tendon mapping to ticks → clamp to the calibrated limits
(the last step; ``LimitGuard`` asserts it on the wire) → sync-write; on every k-th tick a sync-read
whose state goes to the safety policy, the recorder and (on the next tick) the source.

Around the motion: a startup ramp from the present posture to the first frame (never a jump), and
at the end — the motion is over, a stop signal, ``request_stop``, or a fault — a bounded ramp to the
rest pose, then torque off or hold per the ``safety:`` config. A fatal fault raises ``BusFault``
(exit 3) after the hand is safe, with the ``LoopResult`` attached as ``err.result``.

Timing: tick k is due at ``t0 + k·period`` (play/schedule.py); the loop sleeps to just before the
deadline and spins the rest. A tick that starts late counts as a missed deadline. The slack before
a deadline and a read's wait for its replies prepare the next slot (play/ahead.py). The garbage
collector is frozen and disabled during a run; ``rt=True`` asks for SCHED_FIFO and CPU pinning and
notes (does not fail) when the OS refuses (play/realtime.py).
"""
from __future__ import annotations

import gc
import math
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from contextlib import suppress
from typing import Any, Protocol

from controller.bus.base import Bus, BusError, ServoState, Unsupported
from controller.config.safety import SafetyConfig
from controller.errors import BusFault
from controller.play.ahead import PrepareAhead, Prepared, SampleResult
from controller.play.busio import BusIO
from controller.play.clock import Clock, RealClock, VirtualClock
from controller.play.end_reason import Ending
from controller.play.guard import LimitGuard, LimitViolation
from controller.play.loop_config import EXIT_CODES, LoopConfig, LoopResult
from controller.play.phase import Phase
from controller.play.realtime import StopSignals, enter_realtime, leave_realtime
from controller.play.recorder import Recorder
from controller.play.run_state import FOLD_EVERY, FeedbackPipe, RunCounters, RunState, TickTimes
from controller.play.safety import Reboot, SafetyPolicy, Stop, StopMode
from controller.play.schedule import Scheduler
from controller.play.slew import Ramp, SlewLimiter
from controller.play.source import Feedback, MotionSource, Source, checked_target
from controller.play.stats import lossy_line_note, run_stats
from controller.play.status import StatusLine, StatusSnapshot
from controller.transmission.mapping import TendonMapping

__all__ = ["EXIT_CODES", "Feedback", "LimitGuard", "LimitViolation", "LoopConfig", "LoopResult", "MotionSource",
           "RealClock", "RealtimeLoop", "Scheduler", "Source", "VirtualClock"]

# stop reasons that are no fault: the ramp to rest ends the run (a fault, if one comes, overrides them)
_CALM_REASONS = frozenset(e.value for e in Ending if e not in (Ending.FAULT, Ending.VANISHED, Ending.ERROR))
# a tick's outcome: (motion time, target, goals, whether the write went out)
_Sent = tuple[float, list[float], list[int], bool]


class HandLimits(Protocol):
    """What the loop needs of a hand: each joint's range and speed limit (channel order)."""

    @property
    def theta_max_deg(self) -> Iterable[float]: ...

    @property
    def max_speed_dps(self) -> Iterable[float]: ...


class RealtimeLoop:
    """Drives one hand over one bus. Not thread-safe, except ``request_stop`` and ``missed_deadlines``."""

    def __init__(self, hand: HandLimits, bus: Bus, mapping: TendonMapping, config: LoopConfig | None = None,
                 safety: SafetyPolicy | None = None, recorder: Recorder | None = None,
                 status: StatusLine | None = None, clock: Clock | None = None) -> None:
        self.hand = hand
        self.bus = bus
        self.mapping = mapping
        self.config = config or LoopConfig()
        self.safety = safety or SafetyPolicy.for_mapping(SafetyConfig(), mapping, list(hand.theta_max_deg))
        self.recorder = recorder
        self.status = status
        self.clock: Clock = clock or RealClock(self.config.spin_s)
        self.guard = LimitGuard(bus, mapping)
        self.ids = mapping.ids
        self.max_speed_dps = [float(v) for v in hand.max_speed_dps]
        self.n_joints = len(self.max_speed_dps)
        self._ahead = PrepareAhead(bus, mapping, self.guard, self.safety, self.n_joints)
        self._stop_request: str | None = None
        self._signals_seen = 0
        self._lock = threading.Lock()
        self.last_feedback: Feedback | None = None
        self.on_feedback: Callable[[Feedback], None] | None = None   # every read, in the loop's thread: be brief
        self._reset_run_state()

    # -- public ----------------------------------------------------------------------------------
    def request_stop(self, reason: str = "stopped") -> None:
        """Ask the loop to ramp to rest and end (safe from another thread or a signal handler)."""
        with self._lock:
            self._signals_seen += 1
            if self._stop_request is None:
                self._stop_request = reason

    @property
    def missed_deadlines(self) -> int:
        """Deadlines missed so far in this run (late ticks and skipped slots); readable from any thread."""
        return self.times.missed + self.sched.skipped

    @property
    def prepared_used(self) -> int:
        """Ticks of the last run that sent a command prepared ahead."""
        return self._ahead.used

    @property
    def command(self) -> list[float]:
        """The joint command (deg) of the last tick, after back-off and slew."""
        return self._command

    @property
    def t_motion0(self) -> float:
        """The clock time at motion time 0 (the end of the startup ramp)."""
        return self.state.t_motion0

    def run(self, source: Source) -> LoopResult:
        """Play ``source`` until it returns None or a stop is requested; BusFault on a fatal fault."""
        self._reset_run_state()
        signals = StopSignals(self.request_stop)
        if self.config.handle_signals:
            signals.install()
        grant = enter_realtime(self.config.rt_priority, self.config.cpu, self.notes) if self.config.rt else None
        gc.collect()
        gc.freeze()
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            self._drive(source)
            if self.state.torque_on:
                self.io.exit_action()
            self._digest()   # last_feedback is the last read, whichever path ended the run
        finally:
            if gc_was_enabled:
                gc.enable()
            gc.unfreeze()
            if grant is not None:
                leave_realtime(grant, self.notes)
            signals.restore()
            with self._lock:
                self._stop_request, self._signals_seen = None, 0
            if self.status is not None:
                self.status.close()
            if self.recorder is not None:
                self.recorder.close()
        return self._outcome()

    def stats(self) -> dict[str, Any]:
        """The stats JSON (docs/design.md §4) of the last run."""
        return run_stats(self.config, self.times, self.counts, self.state, skipped=self.sched.skipped,
                         end_slot=self.sched.slot, slew_limited=self.slew.limited, safety=self.safety,
                         notes=self.notes)

    # -- a run from start to end -------------------------------------------------------------------
    def _reset_run_state(self) -> None:
        # _stop_request / _signals_seen are kept: a stop asked for before run() (a signal during
        # bring-up) is honoured by its first tick; run() clears them when it ends
        self.state = RunState()
        self.counts = RunCounters()
        self.times = TickTimes()
        self.pipe = FeedbackPipe()
        self.sched = Scheduler(self.config.period_s, self.clock)
        self.slew = SlewLimiter(self.max_speed_dps, [0.0] * self.n_joints)   # replaced at startup
        self._ahead.reset()
        self._ramp = Ramp([0.0] * self.n_joints, [0.0] * self.n_joints, 0.0)
        self._source: Source | None = None
        self._sample_t = 0.0         # motion time of the current tick's sample
        self._command: list[float] = [0.0] * self.n_joints
        self.notes: list[str] = []
        self.io = BusIO(self.bus, self.guard, self.ids, self.config, self.clock, self.safety, self.state, self.counts,
                        self.pipe, self.notes, on_verdict=self._fault_verdict, while_waiting=self._while_waiting)

    def _drive(self, source: Source) -> None:
        """Startup, then ticks until the run ends. An exception ends the motion: the hand ramps to
        rest (``_stop_for_error``) in the same tick loop, and the error is raised once it is safe;
        a second one gives up the ramp and goes straight to the exit action (``_tick_loop``)."""
        try:
            self._startup(source)
        except (KeyboardInterrupt, Exception) as err:
            if not self._stop_for_error(err):
                return
            failed = True
        else:
            failed = False
        self._tick_loop(source, failed)

    def _second_error(self, err: BaseException) -> None:
        """An exception during the ramp an earlier one began: no more ramp, torque off at once."""
        self.state.dead = True
        self.notes.append(f"the stop ramp failed too ({type(err).__name__}: {err}); torque off at once")

    def _stop_for_error(self, err: BaseException) -> bool:
        """Record an exception that escaped the startup or a tick and begin the ramp to rest;
        False when no ramp is possible or needed (torque never on, already done, bus dead)."""
        state = self.state
        if isinstance(err, KeyboardInterrupt):
            self.request_stop("interrupted")
        else:
            state.pending_error = err
            if isinstance(err, BusError):
                state.fault = state.fault or Stop(f"bus error: {err.kind}: {err}", err.servo_id)
            elif not isinstance(err, BusFault):
                state.fault = state.fault or Stop(f"{type(err).__name__}: {err}", None)
        if not state.torque_on or state.phase == Phase.DONE or state.dead:
            return False
        if not state.scheduled:
            self.sched.start()
            state.t_motion0 = self.sched.t0
            state.scheduled = True
        if state.phase != Phase.STOPPING:
            self._begin_stop("interrupted" if isinstance(err, KeyboardInterrupt) else "fault", state.fault)
        return not state.leave

    def _outcome(self) -> LoopResult:
        """The run's result; or the error or fault that ended it, raised with the result attached."""
        result = self._result()
        state = self.state
        pending = state.pending_error
        if isinstance(pending, BusFault):
            pending.result = result
            raise pending
        if pending is not None and not isinstance(pending, (BusError, KeyboardInterrupt)):
            pending.result = result  # type: ignore[attr-defined]   # an unexpected error: its run's stats too
            raise pending
        if state.fault is not None:
            fault = BusFault(state.fault.reason, state.fault.servo_id)
            fault.result = result
            raise fault
        return result

    # -- startup: read where the hand is, hold it there, ramp to the first frame ----------------
    def _startup(self, source: Source) -> None:
        states = self.io.first_read()
        with suppress(Unsupported):   # a second guard, in the driver's write path, where it has one
            self.bus.set_goal_limits(self.guard.limits)
        positions = [states[sid].position for sid in self.ids]
        for sid, pos in zip(self.ids, positions, strict=True):
            if not self.mapping.within_limits(sid, pos):
                self.notes.append(f"servo {sid} starts at {pos} ticks, outside its calibrated limits; "
                                  f"it moves to the nearest limit first")
        theta0 = [0.0 if math.isnan(x) else x for x in self.mapping.theta_from_ticks(positions)]
        self.slew = SlewLimiter(self.max_speed_dps, theta0)
        self._command = list(theta0)
        hold, _ = self.mapping.clamp(positions)
        hold_goals = dict(zip(self.ids, hold, strict=True))
        self.guard.write_goals(hold_goals)  # hold where it is, so torque-on cannot jump
        self.pipe.last_goals = hold_goals
        state = self.state
        state.torque_on = True  # from here on every exit path ends with the exit action
        self.bus.set_torque(self.ids, True)
        fb = self._feedback(states, 0.0, self.pipe.last_goals)
        self.last_feedback = fb
        if self.on_feedback is not None:
            self.on_feedback(fb)
        first = checked_target(source.target(0.0, fb), self.n_joints)
        if first is None:
            first = theta0
        speeds = [min(self.safety.config.startup_speed_dps, v) / 1.5 for v in self.max_speed_dps]
        self._ramp = Ramp.at_speed(theta0, first, speeds)
        fb.t = -self._ramp.duration_s
        self.sched.start()
        state.scheduled = True
        state.startup_slots = math.ceil(self._ramp.duration_s / self.config.period_s)
        state.t_motion0 = self.sched.deadline(state.startup_slots)

    # -- the tick loop -----------------------------------------------------------------------------
    def _tick_loop(self, source: Source, failed: bool = False) -> None:
        """Ticks until the run is over or must be left (``state.leave``). An exception out of a
        tick begins the ramp to rest (``_stop_for_error``), which this same loop then runs from the
        slot after the last counted tick; a second one (``failed``: one came already) ends the
        ramp (``_second_error``) and the exit action follows."""
        cfg = self.config
        clock = self.clock
        period = cfg.period_s
        tolerance = cfg.tolerance_s
        k_fb = cfg.feedback_every
        times, state, sched = self.times, self.state, self.sched
        self._source = source
        if state.leave:
            return
        resume = True       # find the slot to run: the first one, or the one after an error
        slot = prev_slot = 0
        due = 0.0
        while True:
            try:
                if resume:
                    resume = False
                    slot, due = (sched.slot, sched.deadline(sched.slot)) if not times.ticks else sched.next(self._idle)
                    prev_slot = slot - 1
                start = clock.now()
                dt = (slot - prev_slot) * period
                prev_slot = slot
                budget = due + period - cfg.retry_margin_s
                sent = self._send(source, due, dt, budget)
                if sent is None or state.leave:
                    return   # over, or must leave now; this slot is not counted
                t, target, goals, ok = sent
                late = start - due
                times.started(start, late)
                if late > tolerance:
                    times.missed += 1
                presents = None
                keep_next = False
                if ok and slot % k_fb == 0 and not state.blind:
                    # an on-time tick whose read is out before the next deadline keeps that slot
                    keep_next = late <= tolerance and clock.now() < due + period
                    ok, presents = self._take_feedback(t, due + period, budget)
                    if state.leave:
                        return
                if ok:
                    self.safety.bus_ok()
                if self.recorder is not None:
                    self.recorder.record(t, target, goals, presents)
                times.worked(clock.now() - start)
                slot, due = sched.next(self._idle, keep_next)
            except (KeyboardInterrupt, Exception) as err:
                if failed:
                    self._second_error(err)
                    return
                failed = True
                if not self._stop_for_error(err):
                    return
                resume = True

    def _send(self, source: Source, due: float, dt: float, budget: float) -> _Sent | None:
        """Write this slot's goals: the command prepared ahead when it is certainly this tick's,
        else the one computed now. None: the run is over (or must be left)."""
        ready = self._fire_ready(dt)
        if ready is not None:
            # certainly what the tick would send: write it first, the bookkeeping after (cold code
            # after a sleep is slow)
            return ready.t, ready.target, ready.goals, self._send_prepared(ready, budget)
        state = self.state
        t = due - state.t_motion0
        self._sample_t = t
        request = self._stop_request
        if request is not None and state.phase in (Phase.STARTUP, Phase.RUN):
            self._begin_stop(request, None)
        elif state.phase == Phase.STOPPING and self._signals_seen > 1 and state.fault is None:
            state.leave = True   # a second signal: skip the rest of the ramp, go to the exit action
            return None
        target = self._target(source, t, due)
        if target is None:
            return None
        t = self._sample_t   # the motion time the target was sampled at (see _target)
        ready = self._ahead.take(t, dt, state.phase == Phase.RUN, self._command, self.slew)
        if ready is not None:
            return t, ready.target, ready.goals, self._send_prepared(ready, budget)
        self.safety.update_ceilings(self._command, dt)
        self.safety.apply_ceilings(target)
        command = self.slew.step(target, dt)
        self._command = command
        goals, moved = self.mapping.clamp(self.mapping.goal_ticks(command))
        self.counts.clamped_goals += moved
        return t, target, goals, self.io.write(goals, budget)

    def _take_feedback(self, t: float, next_due: float, budget: float) -> tuple[bool, list[int | str] | None]:
        """The tick's read: judged by safety at once (on the critical path), kept for the source
        (``_digest`` builds its Feedback off it). Returns (read ok, present ticks for the recorder)."""
        self._ahead.due = next_due
        self._ahead.waited = False
        states = self.io.read(budget)
        if states is None or self.state.leave:
            return False, None
        self._judge(self.clock.now(), states)
        if self.state.leave:
            return False, None
        presents: list[int | str] | None = None
        if self.recorder is not None:
            presents = [states[sid].position if sid in states else "" for sid in self.ids]
        pipe = self.pipe
        if len(states) != len(self.ids):     # partial: the silent servos' last states
            states = {**pipe.last_states, **states}
        pipe.last_states = states
        pipe.undigested = (states, t, pipe.last_goals)
        return True, presents

    def _target(self, source: Source, t: float, due: float) -> list[float] | None:
        """This slot's target by phase: the startup ramp, the source, the ramp to rest; None when done."""
        state = self.state
        if state.phase == Phase.STARTUP:
            ramp_t = due - self.sched.t0
            if ramp_t < self._ramp.duration_s or self.sched.slot < state.startup_slots:
                return self._ramp.sample(ramp_t)
            state.phase = Phase.RUN
        if state.phase == Phase.RUN:
            target = checked_target(self._run_sample(source, t), self.n_joints)
            if target is not None:
                return target
            if self.safety.config.on_finish == "stay":
                state.phase = Phase.DONE
                return None
            self._begin_stop("finished", None)
        if state.phase == Phase.STOPPING:
            ramp_t = due - state.stop_t0
            target = self._ramp.sample(ramp_t)
            if self._ramp.done(ramp_t) and (self.slew.at(target, 1e-9) or ramp_t > state.stop_deadline_s):
                state.phase = Phase.DONE
                return None
            return target
        return None

    def _run_sample(self, source: Source, t: float) -> Sequence[float] | None:
        """The source's result for this slot: the sample taken ahead (used even when the slot it was
        meant for was skipped, so a source sees every one of its results sent; the tick reports the
        time it was sampled at), unless a live source got news since; else a sample now."""
        ahead = self._ahead.take_sample()
        if ahead is not None and self._source_has_news():
            ahead = None   # a live source got a command after this sample was taken: sample it again
            self._ahead.drop(self.slew)
        if ahead is None:
            return self._sample(source, t)
        self._sample_t, raw = ahead
        if isinstance(raw, BaseException):
            raise raw
        return raw

    def _source_has_news(self) -> bool:
        news = getattr(self._source, "has_news", None)
        return news is not None and bool(news())

    def _begin_stop(self, reason: str, fault: Stop | None) -> None:
        """Switch to the ramp to rest (or leave now for a hold fault)."""
        state = self.state
        self._ahead.clear(self.slew)
        if fault is not None:
            state.fault = fault
        if reason in _CALM_REASONS and state.fault is None:
            state.stop_reason = reason
        if state.fault is not None:
            state.stop_reason = "fault"
            if state.fault.mode is StopMode.HOLD:
                state.hold_at_exit = True
                state.phase = Phase.DONE
                state.leave = True
                return
            if state.fault.mode is StopMode.BLIND:
                state.blind = True  # reads keep failing: ramp on writes alone (sync-write needs no reply)
        rest = list(self.safety.config.rest_pose)
        speeds = [v / 1.5 for v in self.max_speed_dps]  # smoothstep peaks at 1.5× the mean speed
        need = Ramp.at_speed(self._command, rest, speeds).duration_s
        self._ramp = Ramp(self._command, rest, max(need, self.safety.config.stop_ramp_s))
        state.stop_t0 = self.sched.deadline(self.sched.slot)
        state.stop_slot = self.sched.slot
        state.stop_deadline_s = self._ramp.duration_s + 0.5
        state.phase = Phase.STOPPING

    # -- feedback: from the read to the source ---------------------------------------------------
    def _sample(self, source: Source, t: float) -> Sequence[float] | None:
        """The source's target at motion time ``t``, given the freshest feedback not yet handed over."""
        self._digest()
        fb, self.pipe.fresh = self.pipe.fresh, None
        return source.target(t, fb)

    def _digest(self) -> None:
        """Turn the last judged read into the Feedback the source and callers see (joint angles from
        the routing: tens of µs, so it is done off the write-to-write path when there is a wait)."""
        pipe = self.pipe
        pending, pipe.undigested = pipe.undigested, None
        if pending is not None:
            fb = self._feedback(*pending)
            pipe.fresh = fb
            self.last_feedback = fb
            if self.on_feedback is not None:
                self.on_feedback(fb)

    def _feedback(self, states: Mapping[int, ServoState], t: float, goals: Mapping[int, int]) -> Feedback:
        positions = {sid: s.position for sid, s in states.items()}
        return Feedback(
            t=t,
            theta_deg=self.mapping.theta_from_positions(positions),
            positions=positions,
            load={sid: s.load for sid, s in states.items()},
            temperature_c={sid: s.temperature_c for sid, s in states.items()},
            errors={sid: s.errors for sid, s in states.items()},
            states=dict(states),
            goals=goals,
        )

    # -- work ahead: in the slack before a deadline and in a read's wait ----------------------
    def _prefetch(self, due: float) -> None:
        """Sample the source for the slot at ``due`` now, while the loop would otherwise wait.

        An exception is kept and raised when the slot uses the sample, where it would have been
        raised anyway; only plain playback (``Phase.RUN``) is sampled ahead."""
        source = self._source
        ahead = self._ahead
        if self.state.phase != Phase.RUN or ahead.sample is not None or source is None or self._stop_request:
            return
        t = due - self.state.t_motion0
        raw: SampleResult
        try:
            raw = self._sample(source, t)
        except Exception as err:   # re-raised in the tick that uses it
            raw = err
        ahead.sample = (t, raw)

    def _while_waiting(self) -> None:
        """Work that needs no reply, done while a read's replies are on the wire: the Feedback of the
        previous read, the next slot's sample and its prepared command. Once per tick, however often
        the read is retried."""
        ahead = self._ahead
        if ahead.waited:
            return
        ahead.waited = True
        if getattr(self._source, "reacts_to_feedback", False):
            return   # sampled after this read instead (in the slack, or at the deadline)
        self._work_ahead(ahead.due)

    def _work_ahead(self, due: float) -> None:
        """The last read's Feedback, the sample for the slot at ``due`` and the command prepared from
        it, so that at the deadline only the write remains."""
        self._digest()
        self._prefetch(due)
        if self.config.prepare_ahead:
            self._ahead.prepare(self.slew, self._command, self.config.period_s)

    def _idle(self, due: float) -> None:
        """The slack before a deadline: the last read's Feedback (so a live state shows the tick that
        read it), the next sample and command, the recorder, the status line."""
        clock = self.clock
        margin = self.config.spin_s + 0.0004
        if self.pipe.undigested is not None and clock.now() + margin < due:
            self._digest()   # this tick's read reaches on_feedback now, not in the next tick's wait
        if self._ahead.sample is None and clock.now() + margin < due:
            self._work_ahead(due)
        rec = self.recorder
        if rec is not None:
            while rec.pending and clock.now() + margin < due:
                rec.drain(4)
        times = self.times
        if times.pending >= FOLD_EVERY and clock.now() + margin + 0.0002 < due:
            times.fold()
        status = self.status
        if status is not None:
            now = clock.now()
            if now + margin < due and status.due(now):
                status.show(now, self._snapshot())

    def _fire_ready(self, dt: float) -> Prepared | None:
        """The prepared command, taken, if this tick is certain to send it — plain playback, no stop
        requested, no live news, its sample the one waiting for this tick, its slew step this
        tick's. Else None and the tick runs its usual course (which still uses the prepared command
        wherever ``PrepareAhead.take`` finds it valid)."""
        if self._stop_request is not None:
            return None
        ahead = self._ahead
        ready = ahead.peek(dt, self.state.phase == Phase.RUN, self._command)
        if ready is None or self._source_has_news():
            return None   # with news, _run_sample drops the stale sample and its prepared command
        ahead.commit()
        self._sample_t = ready.t
        return ready

    # -- bus I/O with retries inside the tick budget ------------------------------------------------
    def _send_prepared(self, ready: Prepared, budget: float) -> bool:
        """Write a prepared command. It becomes the loop's command first, as a computed one does, so
        a stop begun by a failed write ramps from it."""
        self._command = ready.command
        self.counts.clamped_goals += ready.moved
        return self.io.write(ready.goals, budget, ready.wire)

    # -- safety verdicts ---------------------------------------------------------------------------
    def _fault_verdict(self, verdict: Stop) -> None:
        """A safety verdict: stop the run for it, or, while already stopping, stop blind (keep the first fault)."""
        state = self.state
        if state.phase == Phase.STOPPING:
            state.blind = True
            if state.fault is None:
                state.fault = verdict
                state.stop_reason = "fault"
        else:
            self._begin_stop("fault", verdict)

    def _judge(self, now: float, states: Mapping[int, ServoState]) -> None:
        verdict = self.safety.check(now, states, self.pipe.last_goals)
        if verdict is None:
            return
        if isinstance(verdict, Reboot):
            self._reboot(verdict)
            return
        state = self.state
        if state.phase in (Phase.STARTUP, Phase.RUN):
            self._begin_stop("fault", verdict)
        elif state.fault is None and state.phase == Phase.STOPPING:
            state.fault = verdict  # already stopping (e.g. Ctrl-C): finish the ramp, then report it
            state.stop_reason = "fault"

    def _reboot(self, verdict: Reboot) -> None:
        """Reboot one alarmed servo, wait for it, resynchronise from the present posture, resume."""
        sid = verdict.servo_id
        self.notes.append(f"servo {sid}: {verdict.reason}")
        self.counts.reboots += 1
        try:
            self.bus.reboot(sid)
            deadline = self.clock.now() + 2.0
            while self.bus.ping(sid) is None:
                if self.clock.now() > deadline:
                    self._begin_stop("fault", Stop("did not come back after a reboot", sid))
                    return
                self.clock.pause(0.02)
            states = self.bus.read_states(self.ids)
            positions = [states[s].position for s in self.ids]
            hold, _ = self.mapping.clamp(positions)
            self.guard.write_goals({sid: hold[self.mapping.index_of(sid)]})
            self.bus.set_torque([sid], True)
        except BusError as err:
            self._begin_stop("fault", Stop(f"reboot failed: {err}", sid))
            return
        theta = [0.0 if math.isnan(x) else x for x in self.mapping.theta_from_ticks(positions)]
        self._ahead.prepared = None    # stepped from the old command; the reset below replaces that state
        self.slew.reset(theta)
        self._command = theta

    # -- results -----------------------------------------------------------------------------------
    def _snapshot(self) -> StatusSnapshot:
        rate, jitter = self.times.recent()
        return StatusSnapshot(
            t=self.sched.deadline(self.sched.slot) - self.state.t_motion0, phase=self.state.phase.value,
            rate_hz=rate, target_hz=self.config.rate_hz, jitter_p99_us=jitter, missed=self.missed_deadlines,
            bus_errors=self.counts.bus_errors, worst_load=self.safety.worst_load,
            worst_temperature_c=self.safety.worst_temperature_c, backing_off=self.safety.backing_off)

    def _result(self) -> LoopResult:
        lossy_line_note(self.counts, self.notes)
        state = self.state
        fault = state.fault
        return LoopResult(
            stop_reason=state.stop_reason,
            stats=self.stats(),
            fault=fault.reason if fault is not None else None,
            fault_servo=fault.servo_id if fault is not None else None,
            exit_action=state.exit_action,
            final_command_deg=list(self._command),
            notes=list(self.notes),
        )
