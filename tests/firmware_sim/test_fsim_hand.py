"""The simulated tendon hand: rest pose, tracking, stalls at hard stops, overload, faults, trace."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import dynamixel_sdk as dxl
import pytest
from fsim_helpers import dxl_port

from firmware_sim import Emulator, EmulatorError
from firmware_sim.hand import load_hand_sim
from firmware_sim.yamlfile import SimConfigError

HAND = str(Path(__file__).resolve().parents[2] / "configs" / "hand.yaml")
OK = dxl.COMM_SUCCESS
ROUTING = {4: {"index.mcp": 12.49}, 5: {"index.mcp": 12.1, "index.pip": 8.3},
           6: {"index.mcp": 10.1, "index.pip": 9.8, "index.dip": 6.5}}
ZERO = 700
PULLEY = 12.0


def ticks_for(servo: int, angles_deg: dict[str, float]) -> int:
    """The controller's mapping (docs/architecture.md): ticks = zero + Σ r θ / pulley · 4096 / 2π."""
    exc = sum(r * math.radians(angles_deg.get(j, 0.0)) for j, r in ROUTING[servo].items())
    return round(ZERO + exc / PULLEY * 4096 / (2 * math.pi))


def _plants() -> list:
    """Both plants; the MuJoCo one where the [sim] extra is installed (docs/physics.md)."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return ["quasi-static", pytest.param("mujoco", marks=pytest.mark.skip(reason="no mujoco ([sim] extra)"))]
    return ["quasi-static", "mujoco"]


@pytest.fixture(params=_plants())
def hand(request):
    with Emulator(protocol="dynamixel", hand=HAND, step_mode=True, plant=request.param) as emu:
        with dxl_port(emu.port) as (p, ph):
            for sid in range(1, 16):
                emu.set_register(sid, "torque_enable", 1)
            yield emu, p, ph


def _dynamic(emu) -> bool:
    """The MuJoCo plant: soft stops (within 0.1°) and a finger takes time to move (no instant settle)."""
    return emu.options.plant.value == "mujoco"


def _at_stop(emu, value: float, stop: float) -> bool:
    return abs(value - stop) < (0.1 if _dynamic(emu) else 1e-6 * max(1.0, abs(stop)))


def _goto(ph, p, goals: dict[int, int]) -> None:
    gsw = dxl.GroupSyncWrite(p, ph, 116, 4)
    for sid, goal in goals.items():
        gsw.addParam(sid, list(goal.to_bytes(4, "little", signed=True)))
    assert gsw.txPacket() == OK


def test_open_hand_rests_at_zero_with_preloaded_tendons(hand) -> None:
    emu, _p, _ph = hand
    angles = emu.joint_angles()
    assert len(angles) == 15 and all(abs(a) < 1e-6 for a in angles.values())
    s = emu.servo(4)
    assert s["present_position"] == ZERO and 0.05 < s["load_fraction"] < 0.2


def test_hand_follows_consistent_commands(hand) -> None:
    emu, p, ph = hand
    target = {"index.mcp": 45.0, "index.pip": 60.0, "index.dip": 40.0}
    _goto(ph, p, {sid: ticks_for(sid, target) for sid in (4, 5, 6)})
    emu.advance(1.0)
    got = emu.joint_angles()
    for joint, want in target.items():
        assert abs(got[joint] - want) < 2.0, (joint, got[joint])    # tendon stretch costs ~1°
    assert abs(got["middle.mcp"]) < 1e-6


def test_torque_off_hand_does_not_move(hand) -> None:
    emu, p, ph = hand
    target = {"index.mcp": 30.0, "index.pip": 30.0, "index.dip": 20.0}
    _goto(ph, p, {sid: ticks_for(sid, target) for sid in (4, 5, 6)})
    emu.advance(0.5)
    before = emu.joint_angles()
    for sid in (4, 5, 6):
        assert ph.write1ByteTxRx(p, sid, 64, 0) == (OK, 0)
    emu.advance(1.0)
    after = emu.joint_angles()
    assert all(abs(after[j] - before[j]) < 1e-6 for j in target)     # the gearboxes hold the preload


def test_tendon_past_hard_stop_stalls_then_overload_shuts_down(hand) -> None:
    emu, p, ph = hand
    _goto(ph, p, {4: ticks_for(4, {"index.mcp": 130.0})})          # the stop is at 90°
    emu.advance(0.5)
    s = emu.servo(4)
    assert _at_stop(emu, emu.joint_angles()["index.mcp"], 90.0)
    assert s["load_fraction"] > 0.95 and s["present_current"] > 1300    # stalled near 1.47 A
    assert s["present_position"] < ticks_for(4, {"index.mcp": 130.0})   # the shaft could not get there
    assert s["hardware_error_status"] == 0
    emu.advance(1.0)                                                    # sustained > 1 s → Overload
    _model, result, err = ph.ping(p, 4)
    assert result == OK and err & 0x80                                  # alert bit
    assert ph.read1ByteTxRx(p, 4, 70) == (0x20, OK, 0x80)
    assert ph.read1ByteTxRx(p, 4, 64) == (0, OK, 0x80)                  # torque shut off
    # the limp gearbox only holds its back-drive torque (25% of stall): the finger falls back
    if _dynamic(emu):     # the finger's fall drains the tendon: it may stop below the back-drive torque
        assert emu.servo(4)["load_fraction"] < 0.255
    else:
        assert emu.servo(4)["load_fraction"] == pytest.approx(0.25, abs=0.005)
    assert emu.joint_angles()["index.mcp"] < 85.0


def test_current_limited_drive_finds_the_stop_without_overload(hand) -> None:
    """The calibration routine: current-based position with a low goal current runs into the stop."""
    emu, p, ph = hand
    assert ph.write1ByteTxRx(p, 4, 64, 0) == (OK, 0)
    assert ph.write1ByteTxRx(p, 4, 11, 5) == (OK, 0)
    assert ph.write2ByteTxRx(p, 4, 102, 900) == (OK, 0)                 # ~61% of stall
    assert ph.write4ByteTxRx(p, 4, 112, 40) == (OK, 0)                  # slowly
    assert ph.write1ByteTxRx(p, 4, 64, 1) == (OK, 0)
    assert ph.write4ByteTxRx(p, 4, 116, ZERO + 4000) == (OK, 0)
    emu.advance(4.0)
    s = emu.servo(4)
    assert _at_stop(emu, emu.joint_angles()["index.mcp"], 90.0)
    assert abs(s["present_current"] - 900) < 15                         # held at the current limit
    assert s["hardware_error_status"] == 0 and s["torque_enable"] == 1


def test_snapped_tendon_has_zero_load_and_the_joint_goes_limp(hand) -> None:
    emu, p, ph = hand
    _goto(ph, p, {4: ticks_for(4, {"index.mcp": 60.0})})
    emu.advance(0.5)
    assert emu.servo(4)["load_fraction"] > 0.2
    emu.inject("snap:id=4")
    emu.advance(0.05)
    assert emu.servo(4)["present_current"] == 0
    assert emu.tendons()[4]["snapped"] is True
    # nothing holds the flexion any more: the extension spring opens the joint
    assert emu.joint_angles()["index.mcp"] < 1.0


def test_snap_of_all_tendons_of_a_finger_drops_it_to_the_extension_stop(hand) -> None:
    emu, _p, _ph = hand
    emu.inject("snap:channel=middle.mcp;snap:channel=middle.pip;snap:channel=middle.dip")
    emu.advance(0.5 if _dynamic(emu) else 0.05)      # a limp finger takes ~0.2 s to fall open
    got = emu.joint_angles()
    assert _at_stop(emu, got["middle.mcp"], -20.0) and _at_stop(emu, got["middle.pip"], -10.0)


def test_spasm_raises_the_load_inside_its_range(hand) -> None:
    emu, p, ph = hand
    target = {"index.mcp": 0.0, "index.pip": 60.0}
    _goto(ph, p, {sid: ticks_for(sid, target) for sid in (4, 5, 6)})
    emu.advance(1.0)
    calm = emu.servo(5)["load_fraction"]
    emu.inject("spasm:joint=index.pip,from=40,to=70,gain=20")
    emu.advance(1.0 if _dynamic(emu) else 0.05)      # the stiffened joint is pushed back over ~0.2 s
    spasm = emu.servo(5)["load_fraction"]
    assert spasm > calm + 0.05
    assert emu.joint_angles()["index.pip"] < 60.0                      # the stiff joint gives less


def test_trace_csv(tmp_path: Path) -> None:
    out = tmp_path / "trace.csv"
    with Emulator(protocol="dynamixel", hand=HAND, step_mode=True, trace=out) as emu:
        emu.advance(0.2)
    rows = list(csv.reader(out.open()))
    header = rows[0]
    assert header[0] == "t" and "index.pip.deg" in header and "servo6.present" in header
    assert "servo15.load" in header and len(header) == 1 + 15 + 2 * 15
    assert len(rows) - 1 == 20                                          # 100 Hz of simulated time
    assert float(rows[-1][0]) == pytest.approx(0.2)


def test_joint_angles_need_a_hand() -> None:
    with Emulator(protocol="dynamixel", ids=[1]) as emu:
        with pytest.raises(EmulatorError, match="needs a simulated hand"):
            emu.joint_angles()


def test_bad_hand_files_name_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "hand.yaml"
    bad.write_text("fingers:\n  index:\n    joints:\n      mcp: {min_deg: 10, max_deg: 90}\n"
                   "servos:\n  list: []\n")
    with pytest.raises(SimConfigError) as info:
        load_hand_sim(bad)
    assert info.value.line == 4 and "min_deg <= 0 <= max_deg" in str(info.value)
    bad.write_text("fingers:\n  index:\n    joints:\n      mcp: {min_deg: -10, max_deg: 90}\n"
                   "servos:\n  list:\n    - {id: 4, routing: {index.pop: 12}}\n")
    with pytest.raises(SimConfigError) as info:
        load_hand_sim(bad)
    assert info.value.line == 7 and "unknown joint 'index.pop'" in str(info.value)


def test_a_linear_servo_without_a_ratio_travel_or_limits_says_so(tmp_path: Path) -> None:
    (tmp_path / "cal.yaml").write_text("format: 1\nservos:\n  1: {zero_ticks: 100}\n")
    bad = tmp_path / "hand.yaml"
    bad.write_text("fingers:\n  wrist:\n    joints:\n      flex: {kind: linear, min_deg: -60, max_deg: 40}\n"
                   "calibration: cal.yaml\n"
                   "servos:\n  list:\n    - {id: 1, channel: wrist.flex, transmission: linear}\n")
    with pytest.raises(SimConfigError) as info:
        load_hand_sim(bad)
    assert info.value.line == 8
    assert "servo 1: a linear servo's calibration needs ratio_rad_per_deg or min_ticks and max_ticks" in str(info.value)
    (tmp_path / "cal.yaml").write_text("format: 1\nservos:\n  1: {zero_ticks: 100, min_ticks: 0, max_ticks: 1000}\n")
    arm = load_hand_sim(bad).tendons[0].routing["wrist.flex"]   # the calibrated span over the range: 8 mm spool
    assert arm == pytest.approx(8.0 * 1000 * (2 * math.pi / 4096) / math.radians(100))


def test_a_finger_at_rest_is_not_solved_again_and_the_hand_is_as_a_full_solve() -> None:
    """Groups are independent: a step solves only those whose shafts moved (the emulator's physics
    step then costs a moving finger, not the hand), and leaves every joint where a full solve of
    every group puts it."""
    from firmware_sim.options import SimOptions
    from firmware_sim.server import build_bus

    bus = build_bus(SimOptions(hand=HAND, step_mode=True))
    hand = bus.hand
    assert hand is not None and len(hand.groups) > 1
    for s in bus.servos:
        s.apply_write(64, b"\x01")               # torque on
    bus.advance_to(bus.t_phys + 0.05, force=True)   # settle at rest
    solved: list[int] = []
    settle_group = hand._settle_group

    def counting(g, *args):
        solved.append(hand.groups.index(g))
        return settle_group(g, *args)

    hand._settle_group = counting   # type: ignore[method-assign]
    mover = next(s for s in bus.servos if s.id == 5)   # index finger
    mover.apply_write(116, (mover.goal + 200).to_bytes(4, "little", signed=True))
    bus.advance_to(bus.t_phys + 0.02, force=True)
    moved = {i for i, g in enumerate(hand.groups) if any(t.servo_id == 5 for t in g.tendons)}
    assert solved and set(solved) == moved
    angles = hand.joint_angles_deg()
    hand.forget_equilibrium()
    hand.settle(bus.servos, bus.now)
    for name, value in hand.joint_angles_deg().items():
        assert value == pytest.approx(angles[name], abs=1e-6), name


def test_a_step_pauses_between_its_parts_and_runs_through_without_the_servers_hook() -> None:
    """With the server's hook (its idle steps) a step pauses between the servos' motion and each
    finger's solve (a kernel worker handing a reply on may be waiting for this CPU); without it
    (the default, so a step run for a read, whose client waits for it) the step runs through."""
    from firmware_sim.bus import no_pause
    from firmware_sim.options import SimOptions
    from firmware_sim.server import build_bus

    bus = build_bus(SimOptions(hand=HAND, step_mode=True))
    hand = bus.hand
    assert hand is not None and bus.pause is no_pause
    for s in bus.servos:
        s.apply_write(64, b"\x01")
    order: list[str] = []
    settle_group = hand._settle_group

    def solving(g, *args):
        order.append("solve")
        return settle_group(g, *args)

    hand._settle_group = solving   # type: ignore[method-assign]
    hand.forget_equilibrium()
    bus.pause = lambda: order.append("pause")
    bus.advance_to(bus.t_phys + 0.004, force=True)
    groups = len(hand.groups)
    assert order == ["pause"] + ["solve", "pause"] * groups, order
    order.clear()
    bus.pause = no_pause
    hand.forget_equilibrium()
    bus.advance_to(bus.t_phys + 0.004, force=True)
    assert order == ["solve"] * groups


def test_the_step_yield_backs_off_when_a_yield_hands_the_cpu_away(monkeypatch) -> None:
    """On a loaded machine a yield can cost a whole time slice of another program: after one such
    yield the steps run through for YIELD_BACKOFF_S, so a busy test machine does not slow the
    emulator's replies."""
    import os
    import time

    from firmware_sim import server

    clock = [100.0]
    yields: list[float] = []
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])

    def cheap_yield() -> None:
        yields.append(clock[0])
        clock[0] += 1e-6

    monkeypatch.setattr(os, "sched_yield", cheap_yield)
    step_yield = server.StepYield()
    step_yield()
    step_yield()
    assert len(yields) == 2                      # cheap yields go on

    def costly_yield() -> None:
        yields.append(clock[0])
        clock[0] += 2 * server.YIELD_COSTLY_S

    monkeypatch.setattr(os, "sched_yield", costly_yield)
    step_yield()
    assert len(yields) == 3
    for _ in range(5):
        step_yield()                             # backed off: no yield
    assert len(yields) == 3
    clock[0] += server.YIELD_BACKOFF_S
    step_yield()
    assert len(yields) == 4                      # and back after the back-off
