"""The safety policy: what the loop does about bus errors, alarms, heat, load and tendon faults.

Policy only, no bus I/O (ORCA's split): the loop feeds it what happened (a failed transaction, a
feedback sample) and it answers with decisions — carry on, back off, reboot a servo, or stop with a
named reason. The same object then tells the loop how to stop (ramp to rest, hold, torque off).
Settings come from the hand config's ``safety:`` section (controller/config/safety.py).

Hard rule enforced elsewhere but stated here: no goal outside the calibrated limits, ever
(``TendonMapping.clamp`` is the last step before the wire and ``LimitGuard`` asserts it).
"""
from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

from controller.bus.base import BusError, ServoState
from controller.config.safety import SafetyConfig
from controller.play.backoff import BackoffLog
from controller.transmission.mapping import TendonMapping


class StopMode(Enum):
    """How a run stops for a fault."""

    STOP = "stop"     # ramp to rest with feedback
    BLIND = "blind"   # ramp on writes alone (reads keep failing)
    HOLD = "hold"     # freeze where the hand is, torque kept on


@dataclass(frozen=True)
class Stop:
    """A decision to end the run, and how (``StopMode``)."""

    reason: str
    servo_id: int | None = None
    mode: StopMode = StopMode.STOP


@dataclass(frozen=True)
class Reboot:
    """Reboot one servo (it raised an alarm and the policy allows another reboot), then resume."""

    servo_id: int
    reason: str


@dataclass(frozen=True)
class ServoFacts:
    """The geometry the policy needs per servo: joints crossed, tendon per tick, open-hand ticks."""

    channels: tuple[int, ...]    # channel indices of the joints its tendon crosses (or drives)
    mm_per_tick: float           # tendon excursion per tick
    zero_ticks: int
    direction: int
    neighbours: tuple[int, ...] = ()   # other servos whose tendons cross one of the same joints

    def excursion_mm(self, ticks: int) -> float:
        """Tendon reeled in beyond the open hand at ``ticks``."""
        return (ticks - self.zero_ticks) * self.direction * self.mm_per_tick


class SafetyPolicy:
    """Stateful decisions for one run over the servos in ``facts`` (servo id → ServoFacts)."""

    def __init__(self, config: SafetyConfig, facts: Mapping[int, ServoFacts], theta_max_deg: Sequence[float]) -> None:
        self.config = config
        self.facts = dict(facts)
        self.theta_max_deg = tuple(theta_max_deg)
        self.consecutive_failures = 0
        self.last_error: BusError | None = None
        self.silent: dict[int, int] = {}     # servo id → feedback ticks in a row without its state (only > 0)
        self.reboots = 0
        self.backoff_log = BackoffLog()       # which servos backed off, how often, peak load
        self.ceiling: list[float | None] = [None] * len(self.theta_max_deg)
        self._overloaded_since: dict[int, float] = {}   # servos in back-off (until load < resume level)
        self._tracking_since: dict[int, float] = {}
        self._slack_since: dict[int, float] = {}
        self.worst_load = 0.0
        self.worst_temperature_c = -math.inf
        self._thresholds = {sid: config.threshold_of(sid) for sid in self.facts}
        self._tracking_ticks = {sid: config.tracking_error_mm / f.mm_per_tick for sid, f in self.facts.items()}
        self._slack_enabled = config.slack_load > 0.0

    @classmethod
    def for_mapping(cls, config: SafetyConfig, mapping: TendonMapping, theta_max_deg: Sequence[float]) -> SafetyPolicy:
        facts = {}
        crossed = {spec.id: set(mapping.channels_of(spec.id)) for spec in mapping.specs}
        for spec in mapping.specs:
            i = mapping.index_of(spec.id)
            neighbours = tuple(o for o in crossed if o != spec.id and crossed[o] & crossed[spec.id])
            facts[spec.id] = ServoFacts(mapping.channels_of(spec.id), mapping.mm_per_tick(spec.id),
                                        mapping.zero_ticks[i], spec.direction, neighbours)
        return cls(config, facts, theta_max_deg)

    # -- bus transactions ----------------------------------------------------------------------
    def bus_ok(self) -> None:
        self.consecutive_failures = 0

    def bus_failed(self, err: BusError) -> Stop | None:
        """One tick's transaction failed after its retries; N in a row → stop (the bus may be dead)."""
        self.consecutive_failures += 1
        self.last_error = err
        n = self.config.max_consecutive_failures
        if self.consecutive_failures >= n:
            return Stop(f"{n} consecutive failed bus transactions, last: {err.kind}: {err}",
                        err.servo_id, mode=StopMode.BLIND)
        return None

    def feedback(self, answered: Collection[int], err: BusError | None = None) -> Stop | None:
        """Count, per servo, feedback ticks in a row without its state: ``answered`` are the servos
        with a usable state this tick (all of them on a clean read, some on a partial one, none when
        the read failed outright; ``err`` is the tick's last read error). One servo silent for N
        ticks in a row → stop blind, naming it. Each reply a servo gives restarts its count, so
        losses scattered over servos and ticks never add up to a stop."""
        silent = self.silent
        if len(answered) == len(self.facts) and not silent:
            return None                       # the common case: every servo answered, none was silent
        n = self.config.max_consecutive_failures
        worst: tuple[int, int] | None = None
        for sid in self.facts:
            if sid in answered:
                silent.pop(sid, None)
                continue
            count = silent[sid] = silent.get(sid, 0) + 1
            if count >= n and (worst is None or (err is not None and sid == err.servo_id)):
                worst = (sid, count)
        if err is not None:
            self.last_error = err
        if worst is None:
            return None
        sid, count = worst
        last = f"{err.kind}: {err}" if err is not None else "no reply"
        return Stop(f"{count} consecutive failed reads of this servo (no usable feedback), last: {last}",
                    sid, mode=StopMode.BLIND)

    # -- feedback ------------------------------------------------------------------------------
    def check(self, now: float, samples: Mapping[int, ServoState], goals: Mapping[int, int]) -> Stop | Reboot | None:
        """Judge one feedback sample (``goals``: the last goals written); updates the back-off state.

        Runs on every feedback tick, so the common case (nothing wrong) is one tight pass.
        """
        cfg = self.config
        # a servo missing from ``samples`` (its reply was lost) is judged by ``feedback``, not here
        thresholds = self._thresholds
        tolerance = self._tracking_ticks
        tracking_since = self._tracking_since
        max_temp = cfg.max_temperature_c
        worst_load = self.worst_load
        worst_temp = self.worst_temperature_c
        verdict: Stop | Reboot | None = None
        for sid, s in samples.items():
            if s.errors:
                verdict = self._alarm(sid, s.errors)
                break
            temp = s.temperature_c
            if temp is not None:
                if temp > worst_temp:
                    worst_temp = temp
                if temp > max_temp:
                    verdict = Stop(f"temperature {temp:.0f} °C is above the limit {max_temp:.0f} °C", sid,
                                   mode=StopMode(cfg.alarm_policy))
                    break
            load = s.load
            if load is not None:
                if load < 0.0:
                    load = -load
                if load > worst_load:
                    worst_load = load
                if load > thresholds[sid] or sid in self._overloaded_since:
                    verdict = self._overload(now, sid, load)
                    if verdict is not None:
                        break
            goal = goals.get(sid)
            if goal is not None:
                error = goal - s.position
                off = tolerance[sid]
                if error > off or -error > off or sid in tracking_since:
                    verdict = self._tracking(now, sid, s, goals)
                    if verdict is not None:
                        break
            if load is not None and self._slack_enabled:     # no load read: nothing to judge slack by
                verdict = self._slack(now, sid, load, samples, goals)
                if verdict is not None:
                    break
        self.worst_load = worst_load
        self.worst_temperature_c = worst_temp
        return verdict

    def _alarm(self, sid: int, errors: tuple[str, ...]) -> Stop | Reboot:
        cfg = self.config
        what = ", ".join(errors)
        if cfg.reboot_on_alarm and self.reboots < cfg.max_reboots:
            self.reboots += 1
            return Reboot(sid, f"alarm: {what} (reboot {self.reboots} of at most {cfg.max_reboots})")
        return Stop(f"servo alarm: {what}", sid, mode=StopMode(cfg.alarm_policy))

    def _tracking(self, now: float, sid: int, s: ServoState, goals: Mapping[int, int]) -> Stop | None:
        error_mm = abs(goals[sid] - s.position) * self.facts[sid].mm_per_tick
        if error_mm <= self.config.tracking_error_mm:
            self._tracking_since.pop(sid, None)
            return None
        since = self._tracking_since.setdefault(sid, now)
        if now - since >= self.config.tracking_timeout_s:
            return Stop(f"not following its goal: {error_mm:.1f} mm of tendon off for "
                        f"{now - since:.2f} s (stuck servo or jammed tendon?)", sid, mode=StopMode.STOP)
        return None

    def _slack(self, now: float, sid: int, load: float | None, samples: Mapping[int, ServoState],
               goals: Mapping[int, int]) -> Stop | None:
        """A tendon without tension while its goal reels it in: snapped — or its joint is pulled further
        by another tendon (a stuck servo, a spasm): the reason names what the data shows."""
        cfg = self.config
        if load is None or sid not in goals:
            return None
        excursion = self.facts[sid].excursion_mm(goals[sid])
        if excursion < cfg.slack_min_excursion_mm or load >= cfg.slack_load:
            self._slack_since.pop(sid, None)
            return None
        since = self._slack_since.setdefault(sid, now)
        if now - since < cfg.slack_timeout_s:
            return None
        facts = self.facts[sid]
        behind_mm = abs(goals[sid] - samples[sid].position) * facts.mm_per_tick
        if behind_mm > 0.25 * cfg.tracking_error_mm:
            return Stop(f"not following its goal ({behind_mm:.1f} mm of tendon off) and its tendon is slack "
                        f"(load {load:.3f}): stuck servo?", sid, mode=StopMode.STOP)
        why = "broken tendon?"
        others = [(abs(samples[o].load or 0.0), o) for o in facts.neighbours if o in samples]
        if others:
            top_load, top = max(others)
            if top_load > 0.5 * self._thresholds[top]:   # well above a tendon's resting tension
                why = (f"broken tendon, or its joints are pulled further by servo {top}'s tendon "
                       f"(load {top_load:.2f}: a spasm or a blocked joint?)")
        return Stop(f"tendon slack: load {load:.3f} below {cfg.slack_load:g} while reeled in {excursion:.1f} mm; "
                    f"{why}", sid, mode=StopMode.STOP)

    def _overload(self, now: float, sid: int, load: float | None) -> Stop | None:
        """Enter back-off above the threshold, leave it below resume_fraction × threshold."""
        cfg = self.config
        if load is None:
            return None
        threshold = cfg.threshold_of(sid)
        if load > threshold:
            if sid not in self._overloaded_since:
                self._overloaded_since[sid] = now
                self.backoff_log.enter(sid, load, threshold)
            else:
                self.backoff_log.over(sid, load)
            at_rest = all((c := self.ceiling[j]) is not None and c <= cfg.rest_pose[j] + 1e-9
                          for j in self.facts[sid].channels)
            if at_rest and now - self._overloaded_since[sid] >= cfg.backoff_timeout_s:
                return Stop(f"load {load:.2f} stays above its threshold {threshold:g} even at the rest pose",
                            sid, mode=StopMode.STOP)
        elif load < cfg.backoff_resume_fraction * threshold:
            if self._overloaded_since.pop(sid, None) is not None:
                self.backoff_log.leave(sid)
        else:
            self.backoff_log.over(sid, load)
        return None

    @property
    def backoff_events(self) -> int:
        """How many times a servo's load started a back-off (the stats' ``backoff_events``)."""
        return self.backoff_log.episodes

    # -- back-off ceilings (every tick) -----------------------------------------------------------
    def update_ceilings(self, command_deg: Sequence[float], dt: float) -> None:
        """Lower the overloaded servos' joints toward rest (from the command); let the others recover."""
        cfg = self.config
        lowered = {j for sid in self._overloaded_since for j in self.facts[sid].channels}
        for j in range(len(self.ceiling)):
            c = self.ceiling[j]
            if j in lowered:
                start = command_deg[j] if c is None or c > command_deg[j] else c
                self.ceiling[j] = max(cfg.rest_pose[j], start - cfg.backoff_release_dps * dt)
            elif c is not None:
                c += cfg.backoff_recover_dps * dt
                self.ceiling[j] = None if c >= self.theta_max_deg[j] else c

    def apply_ceilings(self, theta_deg: list[float]) -> bool:
        """Cap ``theta_deg`` in place by the back-off ceilings; True if any cap was active."""
        active = False
        for j, c in enumerate(self.ceiling):
            if c is not None and theta_deg[j] > c:
                theta_deg[j] = c
                active = True
        return active

    @property
    def backing_off(self) -> bool:
        return bool(self._overloaded_since)

    @property
    def ceilings_idle(self) -> bool:
        """No servo is overloaded and no ceiling is active: ``update_ceilings`` and ``apply_ceilings``
        change nothing, whatever the command (the loop may then prepare a command ahead)."""
        return not self._overloaded_since and all(c is None for c in self.ceiling)
