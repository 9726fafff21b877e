"""The safety policy: what the loop does about bus errors, alarms, heat, load and tendon faults.

Policy only, no bus I/O (ORCA's split): the loop feeds it what happened (a failed transaction, a
feedback sample) and it answers with decisions — carry on, back off, reboot a servo, or stop with a
named reason. The same object then tells the loop how to stop (ramp to rest, hold, torque off).
Settings come from the hand config's ``safety:`` section (``SafetyConfig.from_hand``).

Hard rule enforced elsewhere but stated here: no goal outside the calibrated limits, ever
(``TendonMapping.clamp`` is the last step before the wire and ``LimitGuard`` asserts it).
"""
from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum

from controller.bus.base import BusError, ServoState
from controller.formats.fields import Fields
from controller.names import CHANNELS
from controller.play.backoff import BackoffLog
from controller.transmission.mapping import TendonMapping

ALARM_POLICIES = ("stop", "hold")
EXIT_ACTIONS = ("torque_off", "hold")
FINISH_ACTIONS = ("rest", "stay")

_FIELDS = frozenset({
    "load_threshold", "load_thresholds", "backoff_release_dps", "backoff_recover_dps", "backoff_resume_fraction",
    "backoff_timeout_s", "max_temperature_c", "max_consecutive_failures", "alarm_policy", "reboot_on_alarm",
    "max_reboots", "rest_pose", "stop_ramp_s", "at_exit", "on_finish", "startup_speed_dps",
    "tracking_error_mm", "tracking_timeout_s", "slack_load", "slack_min_excursion_mm", "slack_timeout_s",
    "torque_off_timeout_s",
})


@dataclass
class SafetyConfig:
    """The ``safety:`` section of a hand config, with its defaults."""

    load_threshold: float = 0.8              # |load| (fraction of rated torque) that triggers back-off
    load_thresholds: dict[int, float] = field(default_factory=dict)  # per-servo overrides
    backoff_release_dps: float = 60.0        # how fast the loaded joints release toward rest
    backoff_recover_dps: float = 20.0        # how fast they may return once the load is normal
    backoff_resume_fraction: float = 0.7     # the load must fall below this × threshold to recover
    backoff_timeout_s: float = 3.0           # still over threshold at rest for this long → stop
    max_temperature_c: float = 70.0
    max_consecutive_failures: int = 5        # ticks in a row (after retries) that one servo gives no usable
                                             # feedback, or that writes fail → stop, exit 3
    alarm_policy: str = "stop"               # stop: ramp to rest, then at_exit; hold: freeze in place
    reboot_on_alarm: bool = False
    max_reboots: int = 2
    rest_pose: tuple[float, ...] = (0.0,) * len(CHANNELS)   # degrees; default the open hand
    stop_ramp_s: float = 1.0                 # the ramp to rest takes at most this long (speed limits allowing)
    at_exit: str = "torque_off"              # torque_off | hold
    on_finish: str = "rest"                  # after the motion ends: rest (ramp to rest) | stay
    startup_speed_dps: float = 60.0          # speed of the startup ramp from the present posture
    tracking_error_mm: float = 8.0           # goal−present excursion error that counts as not following
    tracking_timeout_s: float = 0.5          # ... for this long → stop (stuck servo, jammed tendon)
    slack_load: float = 0.0                  # |load| below this while flexed = slack/broken tendon (0: off)
    slack_min_excursion_mm: float = 3.0      # ... only judged when the goal reels in at least this much
    slack_timeout_s: float = 0.3
    torque_off_timeout_s: float = 0.5        # bound on torque-off attempts when the bus is failing

    def threshold_of(self, servo_id: int) -> float:
        return self.load_thresholds.get(servo_id, self.load_threshold)

    @classmethod
    def from_hand(cls, raw: Mapping, source: str, channels: tuple[str, ...] = CHANNELS) -> SafetyConfig:
        top = Fields(raw, source, "hand config")
        section = top.mapping("safety", default=None, what="safety section")
        if section is not None:
            return cls.parse(section, channels)
        return cls() if channels == CHANNELS else cls(rest_pose=(0.0,) * len(channels))

    @classmethod
    def parse(cls, f: Fields, channels: tuple[str, ...] = CHANNELS) -> SafetyConfig:
        f.reject_unknown(_FIELDS)
        d = cls(rest_pose=(0.0,) * len(channels))
        index = {c: i for i, c in enumerate(channels)}
        thresholds: dict[int, float] = {}
        per = f.mapping("load_thresholds", default=None, what="safety.load_thresholds")
        if per is not None:
            for key in per.data:
                if isinstance(key, bool) or not isinstance(key, int):
                    raise per.error(f"load_thresholds key {key!r} must be a servo id", key)
                thresholds[key] = per.number(key, lo=0.0, lo_open=True)
        rest = list(d.rest_pose)
        if f.has("rest_pose"):
            value = f.raw("rest_pose")
            if value != "open":
                pose = f.mapping("rest_pose", what="safety.rest_pose")
                for name in pose.data:
                    if name not in index:
                        raise pose.error(f"unknown channel {name!r} in rest_pose; expected a channel of this hand "
                                         f"({', '.join(channels)})", name)
                    rest[index[name]] = pose.number(name)
        return cls(
            load_threshold=f.number("load_threshold", d.load_threshold, lo=0.0, lo_open=True),
            load_thresholds=thresholds,
            backoff_release_dps=f.number("backoff_release_dps", d.backoff_release_dps, lo=0.0, lo_open=True),
            backoff_recover_dps=f.number("backoff_recover_dps", d.backoff_recover_dps, lo=0.0, lo_open=True),
            backoff_resume_fraction=f.number("backoff_resume_fraction", d.backoff_resume_fraction, lo=0.0, hi=1.0),
            backoff_timeout_s=f.number("backoff_timeout_s", d.backoff_timeout_s, lo=0.0, lo_open=True),
            max_temperature_c=f.number("max_temperature_c", d.max_temperature_c, lo=0.0, hi=150.0),
            max_consecutive_failures=f.integer("max_consecutive_failures", d.max_consecutive_failures, lo=1),
            alarm_policy=f.string("alarm_policy", d.alarm_policy, choices=ALARM_POLICIES),
            reboot_on_alarm=f.boolean("reboot_on_alarm", d.reboot_on_alarm),
            max_reboots=f.integer("max_reboots", d.max_reboots, lo=0, hi=10),
            rest_pose=tuple(rest),
            stop_ramp_s=f.number("stop_ramp_s", d.stop_ramp_s, lo=0.0, hi=30.0),
            at_exit=f.string("at_exit", d.at_exit, choices=EXIT_ACTIONS),
            on_finish=f.string("on_finish", d.on_finish, choices=FINISH_ACTIONS),
            startup_speed_dps=f.number("startup_speed_dps", d.startup_speed_dps, lo=0.0, lo_open=True),
            tracking_error_mm=f.number("tracking_error_mm", d.tracking_error_mm, lo=0.0, lo_open=True),
            tracking_timeout_s=f.number("tracking_timeout_s", d.tracking_timeout_s, lo=0.0, lo_open=True),
            slack_load=f.number("slack_load", d.slack_load, lo=0.0, hi=1.0),
            slack_min_excursion_mm=f.number("slack_min_excursion_mm", d.slack_min_excursion_mm, lo=0.0),
            slack_timeout_s=f.number("slack_timeout_s", d.slack_timeout_s, lo=0.0, lo_open=True),
            torque_off_timeout_s=f.number("torque_off_timeout_s", d.torque_off_timeout_s, lo=0.0, lo_open=True),
        )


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
