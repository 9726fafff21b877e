"""The realtime loop's bus I/O (controller/play/loop.py): the tick's write and feedback read with
their retries inside the tick's budget, the first read at startup, and the exit action (torque off
or hold, bounded in time). Bus errors become the run's counters and state here (a vanished port,
a dead bus, a failed tick); a safety verdict they lead to goes back to the loop (``on_verdict``),
which owns the ramp to rest. One per run: it works on that run's state, counters and feedback pipe.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping

from controller.bus.base import Bus, BusError, PortVanished, PreparedGoals, ServoState
from controller.errors import BusFault
from controller.play.clock import Clock
from controller.play.guard import LimitGuard
from controller.play.loop_config import LoopConfig
from controller.play.phase import Phase
from controller.play.run_state import FeedbackPipe, RunCounters, RunState
from controller.play.safety import SafetyPolicy, Stop


class BusIO:
    """One run's traffic with the bus; see the module docstring."""

    def __init__(self, bus: Bus, guard: LimitGuard, ids: tuple[int, ...] | list[int], config: LoopConfig,
                 clock: Clock, safety: SafetyPolicy, state: RunState, counts: RunCounters, pipe: FeedbackPipe,
                 notes: list[str], on_verdict: Callable[[Stop], None], while_waiting: Callable[[], None]) -> None:
        self.bus = bus
        self.guard = guard
        self.ids = ids
        self.config = config
        self.clock = clock
        self.safety = safety
        self.state = state
        self.counts = counts
        self.pipe = pipe
        self.notes = notes
        self.on_verdict = on_verdict          # a safety verdict: stop the run for it (the loop's)
        self.while_waiting = while_waiting    # work for a read's wait (the loop's)

    def first_read(self) -> dict[int, ServoState]:
        """Every servo's present state, retried for up to ``startup_timeout_s``; BusFault if not."""
        deadline = self.clock.now() + self.config.startup_timeout_s
        while True:
            try:
                states = self.bus.read_states(self.ids)
                break
            except BusError as err:
                self.counts.bus_errors += 1
                if isinstance(err, PortVanished):
                    raise BusFault(self.vanished_reason(err)) from None
                if self.clock.now() >= deadline:
                    raise BusFault(f"no feedback at startup ({err.kind}: {err}); check power, cabling, ids and baud",
                                   err.servo_id) from None
                self.clock.pause(0.01)
        missing = [sid for sid in self.ids if sid not in states]
        if missing:
            raise BusFault(f"servo(s) {', '.join(map(str, missing))} did not answer at startup", missing[0])
        return states

    def write(self, goals: list[int], budget: float, prepared: PreparedGoals | None = None) -> bool:
        """Write goals (or the packet prepared for them, once; a retry encodes afresh)."""
        if prepared is not None:
            payload = prepared.goals
            try:
                self.bus.write_prepared(prepared)
                ok = True
            except BusError as err:
                ok = self.may_retry(err, budget) and self.attempt_write(payload, budget)
        else:
            payload = dict(zip(self.ids, goals, strict=True))
            ok = self.attempt_write(payload, budget)
        if ok:
            self.pipe.last_goals = payload
        return ok

    def attempt_write(self, payload: dict[int, int], budget: float) -> bool:
        """Write ``payload``, retried while the tick's budget lasts."""
        while True:
            try:
                self.guard.write_goals(payload)
                return True
            except BusError as err:
                if not self.may_retry(err, budget):
                    return False

    def read(self, budget: float) -> dict[int, ServoState] | None:
        """The tick's feedback read, sent again once if the tick's budget has room for another read.
        A read that fails part-way still gives the states of the servos that answered: those are
        used, the others miss this tick (``SafetyPolicy.feedback`` counts that per servo, and a
        servo silent N ticks in a row stops the run). None: no servo's state at all."""
        try:
            states = self.bus.read_states(self.ids, self.config.read_fields, while_waiting=self.while_waiting)
        except BusError as err:
            return self.read_again(err, budget)
        self.counts.feedback_reads += 1
        if len(states) != len(self.ids):
            self.feedback_verdict(states, None)
        elif self.safety.silent:
            self.safety.feedback(states)
        return states

    def read_again(self, err: BusError, budget: float) -> dict[int, ServoState] | None:
        """After a failed feedback read: one retry if it fits, else (or if it fails too) the best
        partial states, judged per servo."""
        counts = self.counts
        counts.bus_errors += 1
        if isinstance(err, PortVanished):
            self.vanish(err)
            return None
        n = len(self.ids)
        got = dict(err.partial)
        counts.lost_replies += n - len(got)
        clock = self.clock
        t0 = clock.now()
        if t0 + 1.5 * counts.retry_cost_s < budget:
            counts.bus_retries += 1
            counts.retried_reads += 1
            try:
                try:
                    states = self.bus.read_states(self.ids, self.config.read_fields, while_waiting=self.while_waiting)
                finally:
                    counts.retry_cost_s += 0.1 * (clock.now() - t0 - counts.retry_cost_s)
            except BusError as again:
                counts.bus_errors += 1
                if isinstance(again, PortVanished):
                    self.vanish(again)
                    return None
                err = again.with_traceback(None)   # kept past this block: no cycle through this frame (GC is off)
                counts.recovered_replies += len(again.partial.keys() - got.keys())
                got.update(again.partial)
            else:
                counts.feedback_reads += 1
                counts.recovered_replies += n - len(got)
                self.feedback_verdict(states, None)
                return states
        if not got:
            counts.failed_ticks += 1
        else:
            counts.partial_reads += 1
        self.feedback_verdict(got, err)
        return got or None

    def may_retry(self, err: BusError, budget: float) -> bool:
        """Count a failed write; True if the tick's budget allows another try, else the tick has
        failed (``_tick_failed``)."""
        self.counts.bus_errors += 1
        if isinstance(err, PortVanished):
            self.vanish(err)
            return False
        if self.clock.now() < budget:
            self.counts.bus_retries += 1
            return True
        self.tick_failed(err)
        return False

    def tick_failed(self, err: BusError) -> None:
        """A tick's write failed within its budget: while stopping, give up the ramp; else ask safety."""
        self.counts.failed_ticks += 1
        state = self.state
        if state.phase == Phase.STOPPING:
            state.dead = True  # cannot even write: abandon the ramp, go to the (bounded) torque-off
            state.fault = state.fault or Stop(f"bus error while stopping: {err.kind}: {err}", err.servo_id)
            state.stop_reason = "fault"
            state.leave = True
            return
        verdict = self.safety.bus_failed(err)
        if verdict is not None:
            self.on_verdict(verdict)

    def vanished_reason(self, err: PortVanished) -> str:
        return (f"{err}; nothing more can be sent: the servos keep their last goal"
                f"{' with torque on' if self.state.torque_on else ''} — reconnect, then `handctl torque off`")

    def vanish(self, err: PortVanished) -> None:
        """The port is gone: no ramp, no torque off can reach the servos. Leave the run now."""
        state = self.state
        state.dead = True
        state.fault = Stop(self.vanished_reason(err), None)
        state.stop_reason = "vanished"
        state.leave = True

    def feedback_verdict(self, states: Mapping[int, ServoState], err: BusError | None) -> None:
        """Per-servo feedback bookkeeping; a servo silent too long stops the run (blind)."""
        verdict = self.safety.feedback(states, err)
        if verdict is not None:
            self.on_verdict(verdict)

    def exit_action(self) -> None:
        state = self.state
        hold = state.hold_at_exit or self.safety.config.at_exit == "hold"
        if hold and not state.dead:
            state.exit_action = "hold"
            return
        timeout = self.safety.config.torque_off_timeout_s
        deadline = self.clock.now() + timeout
        while True:
            try:
                self.bus.set_torque(self.ids, False)
                state.exit_action = "torque_off"
                return
            except BusError as err:
                self.counts.bus_errors += 1
                if isinstance(err, PortVanished):
                    state.exit_action = "none (port vanished)"
                    return
                if self.clock.now() >= deadline:
                    state.exit_action = f"torque_off failed: {err}"
                    self.notes.append(f"could not switch torque off within {timeout:g} s: {err}")
                    return
                self.clock.pause(0.005)
