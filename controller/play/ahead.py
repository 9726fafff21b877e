"""Prepare-ahead: the next slot's sample and command, built while the loop would otherwise wait —
in a read's wait for its replies or in the slack before a deadline — so that at the deadline only
the write remains. A prepared command is used only if it is exactly what the tick would compute;
otherwise its slew step is undone and the tick computes afresh."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.bus.base import Bus, PreparedGoals
from controller.play.guard import LimitGuard
from controller.play.safety import SafetyPolicy
from controller.play.slew import SlewLimiter
from controller.play.source import checked_target
from controller.transmission.mapping import TendonMapping

# a source's result for a slot, or the exception sampling it raised (raised when the slot uses it)
SampleResult = Sequence[float] | BaseException | None


@dataclass
class Prepared:
    """The next slot's command, built ahead from the sample taken for it."""

    t: float                         # motion time of the sample
    dt: float                        # the slew step it assumed (one period)
    target: list[float]
    command: list[float]
    goals: list[int]
    moved: int                       # goals the clamp moved
    wire: PreparedGoals
    base_command: list[float]        # the command it stepped from (identity: nothing reset it since)
    slew_undo: tuple[list[float], int]


class PrepareAhead:
    """Holds at most one sample taken ahead and one command prepared from it."""

    def __init__(self, bus: Bus, mapping: TendonMapping, guard: LimitGuard, safety: SafetyPolicy,
                 n_joints: int) -> None:
        self.bus = bus
        self.mapping = mapping
        self.guard = guard
        self.safety = safety
        self.n_joints = n_joints
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new run)."""
        self.sample: tuple[float, SampleResult] | None = None   # (motion time, result)
        self.prepared: Prepared | None = None
        self.used = 0          # ticks that sent a command prepared ahead
        self.due = 0.0         # deadline of the slot the current read's wait may sample for
        self.waited = False    # this tick's wait work already ran (a retried read skips it)

    def take_sample(self) -> tuple[float, SampleResult] | None:
        sample, self.sample = self.sample, None
        return sample

    def prepare(self, slew: SlewLimiter, command: list[float], dt: float) -> None:
        """Build the command for the sample taken ahead (slew step, mapping, clamp, limit check,
        encoded packet). Only while the back-off ceilings are idle (they would change nothing);
        any error is left for the usual path, which meets and handles it."""
        sample = self.sample
        if sample is None or self.prepared is not None or not self.safety.ceilings_idle:
            return
        t, raw = sample
        if raw is None or isinstance(raw, BaseException):
            return
        try:
            target = checked_target(raw, self.n_joints)
        except ValueError:
            return    # the tick raises it
        if target is None:
            return
        undo = (list(slew.state), slew.limited)
        stepped = slew.step(target, dt)
        goals, moved = self.mapping.clamp(self.mapping.goal_ticks(stepped))
        payload = dict(zip(self.mapping.ids, goals, strict=True))
        try:
            self.guard.check(payload)
            wire = self.bus.prepare_goals(payload)
        except Exception:   # the usual path meets (and handles) the same error
            slew.state, slew.limited = undo
            return
        self.prepared = Prepared(t, dt, target, stepped, goals, moved, wire, command, undo)

    def matches(self, ready: Prepared, t: float, dt: float, running: bool, command: list[float]) -> bool:
        """Whether ``ready`` is exactly what a tick sampled at ``t`` with slew step ``dt`` would
        compute: same sample and step, still playing, nothing reset the command it stepped from,
        back-off ceilings idle."""
        return (ready.t == t and ready.dt == dt and running and ready.base_command is command
                and self.safety.ceilings_idle)

    def peek(self, dt: float, running: bool, command: list[float]) -> Prepared | None:
        """The prepared command if the tick due now is certain to send it (its sample is the one
        waiting, its slew step this tick's); left in place until ``commit``."""
        ready, sample = self.prepared, self.sample
        if ready is None or sample is None or not self.matches(ready, sample[0], dt, running, command):
            return None
        return ready

    def commit(self) -> None:
        """The tick sends the command ``peek`` found: it and its sample are used up."""
        self.sample = self.prepared = None
        self.used += 1

    def take(self, t: float, dt: float, running: bool, command: list[float], slew: SlewLimiter) -> Prepared | None:
        """The prepared command if it is still exactly what this tick computes, else None (and its
        slew step undone)."""
        ready = self.prepared
        if ready is None:
            return None
        if self.matches(ready, t, dt, running, command):
            self.prepared = None
            self.used += 1
            return ready
        self.drop(slew)
        return None

    def drop(self, slew: SlewLimiter) -> None:
        """Forget the prepared command and undo the slew step it took."""
        ready, self.prepared = self.prepared, None
        if ready is not None:
            slew.state, slew.limited = ready.slew_undo

    def clear(self, slew: SlewLimiter) -> None:
        """Forget the sample and the command, undoing its slew step (a stop began)."""
        self.sample = None
        self.drop(slew)
