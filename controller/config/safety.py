"""The ``safety:`` section of a hand config: what the realtime loop does when something goes wrong.

``SafetyConfig`` holds the settings with their defaults (load back-off, temperature, consecutive
failures, alarms and reboots, the rest pose, how a run ends, tracking and slack checks); the policy
that applies them is controller/play/safety.py, and docs/play.md describes every field.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from controller.formats.fields import Fields
from controller.names import CHANNELS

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


@dataclass(frozen=True)
class SafetyConfig:
    """The ``safety:`` section of a hand config, with its defaults."""

    load_threshold: float = 0.8              # |load| (fraction of rated torque) that triggers back-off
    load_thresholds: Mapping[int, float] = field(default_factory=dict)  # per-servo overrides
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


def parse_safety(document: Any, source: str, channels: tuple[str, ...] = CHANNELS) -> SafetyConfig:
    """Read and check the ``safety:`` section of a hand config document against the hand's
    ``channels`` (absent: the defaults, resting at 0° on every channel)."""
    top = Fields(document, source, "hand config")
    section = top.mapping("safety", default=None, what="safety section")
    if section is not None:
        return _parse(section, channels)
    return SafetyConfig() if channels == CHANNELS else SafetyConfig(rest_pose=(0.0,) * len(channels))


def _parse(f: Fields, channels: tuple[str, ...]) -> SafetyConfig:
    f.reject_unknown(_FIELDS)
    d = SafetyConfig(rest_pose=(0.0,) * len(channels))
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
    return SafetyConfig(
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
