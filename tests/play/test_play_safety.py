"""The safety policy on plain data: each decision and its bounds."""
from __future__ import annotations

import pytest
from play_fakes import HAND, shipped_mapping

from controller.bus.base import ReplyTimeout, ServoState
from controller.config.safety import parse_safety
from controller.errors import UserError
from controller.formats import yamlio
from controller.names import CHANNEL_INDEX
from controller.play.safety import Reboot, SafetyConfig, SafetyPolicy, Stop, StopMode


def policy(**overrides) -> tuple[SafetyPolicy, object]:
    m = shipped_mapping()
    cfg = SafetyConfig(**overrides)
    return SafetyPolicy.for_mapping(cfg, m, [90.0] * 15), m


def states(m, **per_servo):
    out = {}
    for i, sid in enumerate(m.ids):
        kw = dict(load=0.1, temperature_c=30.0)
        kw.update(per_servo.get(f"s{sid}", {}))
        pos = kw.pop("position", m.zero_ticks[i])
        out[sid] = ServoState(sid, pos, **kw)
    return out


def goals_at_zero(m):
    return dict(zip(m.ids, m.zero_ticks, strict=False))


def test_quiet_feedback_gives_no_decision():
    p, m = policy()
    assert p.check(0.0, states(m), goals_at_zero(m)) is None
    assert p.worst_load == pytest.approx(0.1) and p.worst_temperature_c == 30.0


def test_n_consecutive_bus_failures_stop_blind_naming_the_servo():
    p, _ = policy(max_consecutive_failures=3)
    err = ReplyTimeout("no reply", servo_id=7)
    assert p.bus_failed(err) is None
    p.bus_ok()  # a success resets the count
    assert p.bus_failed(err) is None and p.bus_failed(err) is None
    verdict = p.bus_failed(err)
    assert isinstance(verdict, Stop) and verdict.servo_id == 7 and verdict.mode is StopMode.BLIND
    assert "3 consecutive" in verdict.reason and "timeout" in verdict.reason


def test_a_servo_silent_n_ticks_in_a_row_stops_and_scattered_losses_never_do():
    p, m = policy(max_consecutive_failures=3)
    s = states(m)
    del s[9]
    assert p.check(0.0, s, goals_at_zero(m)) is None       # the others' states are judged as usual
    err = ReplyTimeout("servo 9: no reply", servo_id=9)
    for _ in range(200):                                    # each servo loses one reply in turn
        for sid in m.ids:
            assert p.feedback({o: s for o, s in states(m).items() if o != sid}, err) is None
    assert p.feedback(s, err) is None and p.feedback(s, err) is None
    verdict = p.feedback(s, err)
    assert isinstance(verdict, Stop) and verdict.servo_id == 9 and verdict.mode is StopMode.BLIND
    assert "3 consecutive failed reads" in verdict.reason and "timeout" in verdict.reason
    assert p.feedback(states(m)) is None and p.silent == {}  # a reply restarts the count


@pytest.mark.parametrize("mode", ["stop", "hold"])
def test_alarm_follows_the_policy(mode):
    p, m = policy(alarm_policy=mode)
    verdict = p.check(0.0, states(m, s3={"errors": ("overload",)}), goals_at_zero(m))
    assert verdict == Stop("servo alarm: overload", 3, StopMode(mode))


def test_reboot_only_as_often_as_allowed():
    p, m = policy(reboot_on_alarm=True, max_reboots=2)
    alarmed = states(m, s3={"errors": ("overheat",)})
    assert isinstance(p.check(0.0, alarmed, goals_at_zero(m)), Reboot)
    assert isinstance(p.check(0.1, alarmed, goals_at_zero(m)), Reboot)
    third = p.check(0.2, alarmed, goals_at_zero(m))
    assert isinstance(third, Stop) and third.servo_id == 3


def test_temperature_above_limit_stops():
    p, m = policy(max_temperature_c=60)
    verdict = p.check(0.0, states(m, s12={"temperature_c": 61.0}), goals_at_zero(m))
    assert isinstance(verdict, Stop) and verdict.servo_id == 12 and "61" in verdict.reason


def test_stuck_servo_stops_after_the_timeout():
    p, m = policy(tracking_error_mm=2.0, tracking_timeout_s=0.5)
    goals = goals_at_zero(m)
    goals[6] += 400  # 400 ticks of a 12 mm pulley = 7.4 mm of tendon
    assert p.check(0.0, states(m), goals) is None
    assert p.check(0.3, states(m), goals) is None
    verdict = p.check(0.6, states(m), goals)
    assert isinstance(verdict, Stop) and verdict.servo_id == 6 and "not following" in verdict.reason
    # catching up in between resets the timer
    p2, _ = policy(tracking_error_mm=2.0, tracking_timeout_s=0.5)
    assert p2.check(0.0, states(m), goals) is None
    assert p2.check(0.3, states(m, s6={"position": goals[6]}), goals) is None
    assert p2.check(0.6, states(m), goals) is None


def test_slack_tendon_detected_only_when_reeled_in():
    p, m = policy(slack_load=0.02, slack_timeout_s=0.2, slack_min_excursion_mm=3.0)
    open_goals = goals_at_zero(m)
    limp = states(m, s5={"load": 0.0})
    assert p.check(0.0, limp, open_goals) is None
    assert p.check(1.0, limp, open_goals) is None   # open hand: a slack tendon is normal
    flexed = dict(open_goals)
    flexed[5] += 300                                 # 5.5 mm reeled in
    limp = states(m, s5={"load": 0.0, "position": flexed[5]})
    assert p.check(2.0, limp, flexed) is None
    verdict = p.check(2.3, limp, flexed)
    assert isinstance(verdict, Stop) and verdict.servo_id == 5 and "tendon slack" in verdict.reason
    assert verdict.reason.endswith("broken tendon?")


def test_slack_reason_names_what_the_data_shows():
    p, m = policy(slack_load=0.02, slack_timeout_s=0.2, tracking_timeout_s=5.0, load_threshold=0.6)
    goals = goals_at_zero(m)
    goals[4] += 600                                       # index.mcp reeled in 11 mm
    # the index FDS (servo 5) pulls hard: the mcp tendon is slack because its joint is flexed further
    pulled = states(m, s4={"load": 0.0, "position": goals[4]}, s5={"load": 0.4})
    assert p.check(0.0, pulled, goals) is None
    verdict = p.check(0.3, pulled, goals)
    assert verdict.servo_id == 4 and "pulled further by servo 5's tendon (load 0.40" in verdict.reason
    # the servo is not where it was told to be: a stuck servo, not a snapped tendon
    p2, _ = policy(slack_load=0.02, slack_timeout_s=0.2, tracking_timeout_s=5.0)
    stuck = states(m, s4={"load": 0.0})
    assert p2.check(0.0, stuck, goals) is None
    verdict = p2.check(0.3, stuck, goals)
    assert verdict.servo_id == 4 and "not following its goal" in verdict.reason and "stuck servo?" in verdict.reason


def test_overload_backs_off_toward_rest_and_recovers():
    p, m = policy(load_threshold=0.5, backoff_release_dps=100.0, backoff_recover_dps=50.0,
                  backoff_resume_fraction=0.6)
    goals = goals_at_zero(m)
    command = [0.0] * 15
    mcp, pip = CHANNEL_INDEX["index.mcp"], CHANNEL_INDEX["index.pip"]
    command[mcp] = command[pip] = 60.0
    assert p.check(0.0, states(m, s5={"load": 0.7}), goals) is None
    assert p.backing_off and p.backoff_events == 1
    for _ in range(10):
        p.update_ceilings(command, 0.1)       # 100 °/s for 1 s: 60° → the rest pose (0°)
    assert p.ceiling[mcp] == 0.0 and p.ceiling[pip] == 0.0
    assert p.ceiling[CHANNEL_INDEX["index.dip"]] is None   # servo 5 (FDS) does not cross the dip
    target = list(command)
    assert p.apply_ceilings(target) and target[mcp] == 0.0 and target[pip] == 0.0
    # load between the resume level and the threshold: still backing off (hysteresis)
    assert p.check(1.0, states(m, s5={"load": 0.4}), goals) is None and p.backing_off
    assert p.check(1.1, states(m, s5={"load": 0.2}), goals) is None and not p.backing_off
    p.update_ceilings(command, 0.1)
    assert p.ceiling[mcp] == pytest.approx(5.0)
    for _ in range(20):
        p.update_ceilings(command, 0.1)
    assert p.ceiling[mcp] is None and not p.apply_ceilings(list(command))


def test_overload_that_persists_at_rest_stops():
    p, m = policy(load_threshold=0.5, backoff_release_dps=1000.0, backoff_timeout_s=1.0)
    heavy = states(m, s4={"load": -0.9})   # the sign of the load does not matter
    assert p.check(0.0, heavy, goals_at_zero(m)) is None
    p.update_ceilings([30.0] * 15, 0.1)
    assert p.check(0.5, heavy, goals_at_zero(m)) is None
    verdict = p.check(1.2, heavy, goals_at_zero(m))
    assert isinstance(verdict, Stop) and verdict.servo_id == 4 and "even at the rest pose" in verdict.reason


def test_per_servo_threshold_overrides_the_default():
    cfg = SafetyConfig(load_threshold=0.8, load_thresholds={6: 0.3})
    assert cfg.threshold_of(6) == 0.3 and cfg.threshold_of(5) == 0.8


def test_shipped_safety_section_parses():
    raw = yamlio.load_file(HAND)
    cfg = parse_safety(raw, str(HAND))
    assert cfg.alarm_policy in ("stop", "hold") and cfg.max_consecutive_failures >= 1
    assert len(cfg.rest_pose) == 15


@pytest.mark.parametrize("section, message, line", [
    ("safety:\n  alarm_policy: explode\n", "alarm_policy must be one of stop, hold", 2),
    ("safety:\n  load_threshold: -1\n", "load_threshold must be > 0", 2),
    ("safety:\n  rest_pose: {index.knuckle: 3}\n", "unknown channel 'index.knuckle'", 2),
    ("safety:\n  max_consecutive_failures: 0\n", "must be >= 1", 2),
    ("safety:\n  load_thresholds: {x: 0.3}\n", "must be a servo id", 2),
    ("safety:\n  stop_ramp: 1\n", "unknown field 'stop_ramp'", 2),
])
def test_bad_safety_sections_name_file_and_line(section, message, line):
    with pytest.raises(UserError) as info:
        parse_safety(yamlio.loads(section, "h.yaml"), "h.yaml")
    assert message in str(info.value) and str(info.value).startswith(f"h.yaml:{line}:")


def test_rest_pose_by_channel():
    cfg = parse_safety(yamlio.loads("safety:\n  rest_pose: {index.mcp: 20}\n", "h"), "h")
    assert cfg.rest_pose[CHANNEL_INDEX["index.mcp"]] == 20.0 and cfg.rest_pose[0] == 0.0
