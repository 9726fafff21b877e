"""LiveSource inside the realtime loop, on the loop's fake bus and virtual clock (scheduling only).

A command that comes after the loop sampled the next slot ahead is still sent at that slot (the
loop drops its stale sample: ``has_news``), and every read reaches ``on_feedback`` with the goals
of its own tick.
"""
from __future__ import annotations

from live_helpers import HAND
from play_fakes import FakeBus

from controller.live.source import LiveSource
from controller.play.config import load_play_setup
from controller.play.loop import LoopConfig, RealtimeLoop, VirtualClock


def _run(command_at_read: int):
    setup = load_play_setup(HAND)
    bus = FakeBus(setup.mapping)
    loop = RealtimeLoop(setup.hand, bus, setup.mapping, LoopConfig(rate_hz=100.0, handle_signals=False),
                        safety=setup.safety_policy(), clock=VirtualClock())
    source = LiveSource(setup.hand, list(setup.safety.rest_pose))
    feedback = []
    loop.on_feedback = feedback.append
    marks = {}

    def on_read(b):
        if b.reads == command_at_read:      # inside the read: the next slot is already sampled ahead
            marks["writes"] = len(b.writes)
            source.set_pose(source.merged({3: 30.0}), None)
        if b.reads == command_at_read + 10:
            loop.request_stop()

    bus.on_read = on_read
    loop.run(source)
    return bus, marks["writes"], feedback


def test_a_command_after_the_sample_ahead_goes_out_at_the_next_deadline():
    bus, w, _ = _run(30)
    assert bus.writes[w - 1] == bus.writes[w - 2]          # holding before the command
    assert bus.writes[w] != bus.writes[w - 1]              # the very next write moves toward it


def test_every_read_reaches_on_feedback_with_the_goals_of_its_tick():
    bus, _, feedback = _run(30)
    assert len(feedback) >= 40
    for fb in feedback:
        assert dict(fb.goals) in bus.writes
        assert fb.positions == dict(fb.goals)              # the fake servos reach each goal at once


def test_the_live_source_writes_the_tick_code_at_start_not_at_the_64th_tick():
    setup = load_play_setup(HAND)
    hand = setup.hand
    assert not hand.constraints._prepared
    LiveSource(hand, list(setup.safety.rest_pose))
    assert hand.constraints._prepared or hand.constraints._drags    # a hand with drags keeps the loop path
    assert hand.kinematics._theta_tick != hand.kinematics._first_theta_tick


def test_the_read_of_the_tick_that_sent_a_command_shows_its_seq_before_the_next_tick():
    """Issue 26 item 7: the state of tick N carries the seq of the command tick N wrote, with that
    tick's goals and positions, and reaches on_feedback in tick N's slack, not in tick N+1's read
    wait (one tick late). No read before that tick shows the seq (a sample taken ahead is no write)."""
    setup = load_play_setup(HAND)
    bus = FakeBus(setup.mapping)
    loop = RealtimeLoop(setup.hand, bus, setup.mapping, LoopConfig(rate_hz=100.0, handle_signals=False),
                        safety=setup.safety_policy(), clock=VirtualClock())
    source = LiveSource(setup.hand, list(setup.safety.rest_pose))
    seen = []       # (writes so far, seq the read shows, the read's goals)
    loop.on_feedback = lambda fb: seen.append((len(bus.writes), source.sampled_at(fb.t)[1], dict(fb.goals)))
    marks = {}

    def on_read(b):
        if b.reads == 30:
            marks["writes"] = len(b.writes)
            marks["seq"] = source.set_pose(source.merged({3: 30.0}), None)
        if b.reads == 40:
            loop.request_stop()

    bus.on_read = on_read
    loop.run(source)
    w, seq = marks["writes"], marks["seq"]
    assert bus.writes[w] != bus.writes[w - 1]                 # write w (0-based) is the command's first
    showing = [(n, goals) for n, s, goals in seen if s == seq]
    assert showing, "no read showed the command's seq"
    n, goals = showing[0]
    assert goals == bus.writes[w]                             # the goals of the tick that sent it
    assert n == w + 1                                         # delivered before the next tick's write
    first = next(i for i, (_, s, _g) in enumerate(seen) if s == seq)
    assert all(g == bus.writes[w - 1] for _, _s, g in seen[first - 3:first])   # the reads before: old goals
