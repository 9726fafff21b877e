"""The ending matrix: `play`, `session` and `calibrate` × every way a run ends → exit code, torque, modes.

Each command runs as a user runs it (a subprocess on the emulator's pty). A stop signal is sent only
once an observable state shows the run is where it should be — servos torqued and the hand moving,
a rep started in the session log, a servo reeling in — never after a sleep. Afterwards the servos'
registers are read back through the vendor SDK (dynamixel_sdk on the emulator's pty, addresses
from the XL330 e-manual, independent of handctl's tables): torque, operating mode, goal current.
"""
from __future__ import annotations

import contextlib
import json
import os
import pty
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import dynamixel_sdk as dxl
import pytest
from play_fakes import CAL, GESTURES, HAND, variant_hand

from controller.rehab.log import read_log
from firmware_sim import Emulator

ROOT = Path(__file__).resolve().parents[2]
IDS = list(range(1, 16))
WAIT_S = 60.0            # a bound on waiting for a state, never a delay before acting

# XL330-M288 control table (ROBOTIS e-manual), read with the vendor SDK
XL330 = {"torque": (64, 1), "mode": (11, 1), "goal_current": (102, 2), "current_limit": (38, 2)}
POSITION_MODE = 3

SIGNAL_ENDINGS = [  # (signal, exit code, the word of the ending)
    (signal.SIGINT, 130, "interrupted"),
    (signal.SIGTERM, 143, "terminated"),
    (signal.SIGHUP, 129, "hung_up"),
    (signal.SIGQUIT, 131, "quit"),
]
SIGNAL_IDS = [w for _, _, w in SIGNAL_ENDINGS]

SESSION = """
name: endings
speed: 200
hold: 0.3
rest: 0.2
blocks:
  - name: fist
    exercise: cycle
    to: full_fist
    reps: 4
"""
PROFILE = """
patient: test
rom: {"*": [0, 80], "*.pip": [0, 60], "*.dip": [0, 50]}
max_speed: 300
"""


# -- helpers -------------------------------------------------------------------------------------
def sdk_registers(port: str, ids: list[int] = IDS) -> dict[int, dict[str, int]]:
    """Every servo's torque enable, operating mode, goal current and current limit, via dynamixel_sdk."""
    handler = dxl.PortHandler(port)
    assert handler.openPort() and handler.setBaudRate(1_000_000)
    packets = dxl.PacketHandler(2.0)
    out: dict[int, dict[str, int]] = {}
    try:
        for sid in ids:
            regs = {}
            for name, (address, size) in XL330.items():
                read = packets.read1ByteTxRx if size == 1 else packets.read2ByteTxRx
                for _ in range(3):
                    value, result, _error = read(handler, sid, address)
                    if result == dxl.COMM_SUCCESS:
                        break
                assert result == dxl.COMM_SUCCESS, (sid, name, packets.getTxRxResult(result))
                regs[name] = value
            out[sid] = regs
    finally:
        handler.closePort()
    return out


def assert_limp_in_position_mode(port: str) -> None:
    regs = sdk_registers(port)
    assert [r["torque"] for r in regs.values()] == [0] * len(IDS), regs
    assert [r["mode"] for r in regs.values()] == [POSITION_MODE] * len(IDS), regs


def cli(*args: str, **kw: object) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "controller", *args], cwd=ROOT, env=env,
                            stdin=kw.pop("stdin", subprocess.DEVNULL), stdout=kw.pop("stdout", subprocess.PIPE),
                            stderr=kw.pop("stderr", subprocess.PIPE), text=True, **kw)  # type: ignore[call-overload]


def wait_for(what: str, proc: subprocess.Popen, ready: Callable[[], bool]) -> None:
    """Wait until ``ready()`` (an observable state of the run); fail if the command ends first."""
    deadline = time.monotonic() + WAIT_S
    while not ready():
        if proc.poll() is not None:
            raise AssertionError(f"the command ended before {what}: {proc.communicate()}")
        assert time.monotonic() < deadline, f"no {what} within {WAIT_S:g} s"
        time.sleep(0.02)


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


def moving(emu: Emulator) -> Callable[[], bool]:
    """The play is past its startup ramp and the hand is flexing (little finger past 30°)."""
    return lambda: emu.servo(1)["torque_enable"] == 1 and emu.joint_angles()["little.mcp"] > 30.0


def log_events(logs: Path) -> list[dict]:
    files = list(logs.glob("*.jsonl"))
    if not files:
        return []
    events = []
    for line in files[0].read_text().splitlines():
        with contextlib.suppress(json.JSONDecodeError):
            events.append(json.loads(line))
    return events


def rep_started(logs: Path, emu: Emulator) -> Callable[[], bool]:
    return lambda: any(e.get("event") == "rep_start" for e in log_events(logs)) and emu.servo(1)["torque_enable"] == 1


def session_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    script, profile = tmp_path / "s.yaml", tmp_path / "p.yaml"
    script.write_text(SESSION)
    profile.write_text(PROFILE)
    return script, profile, tmp_path / "logs"


# -- play ----------------------------------------------------------------------------------------
def play(port: str, hand: Path, stats: Path, *extra: str) -> subprocess.Popen:
    return cli("play", str(GESTURES / "three.yaml"), "--port", port, "--hand", str(hand), "--stats", str(stats),
               *extra)


@pytest.mark.parametrize("sig, code, word", SIGNAL_ENDINGS, ids=SIGNAL_IDS)
def test_play_signal_ramps_to_rest_and_leaves_servos_limp(tmp_path, sig, code, word):
    hand = variant_hand(tmp_path, stop_ramp_s=0.5)
    stats = tmp_path / "stats.json"
    with Emulator(protocol="dynamixel", hand=hand) as emu:
        proc = play(emu.port, hand, stats, "--loop", "0")
        wait_for("the motion", proc, moving(emu))
        proc.send_signal(sig)
        returncode, err = finish(proc)
        angles = emu.joint_angles()
        assert_limp_in_position_mode(emu.port)
    assert returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err and "Traceback" not in err
    assert max(abs(a) for a in angles.values()) < 5.0, angles     # ramped to the open hand, not dropped
    s = json.loads(stats.read_text())                              # the stats file is written on every ending
    assert s["stop_reason"] == word and s["exit_action"] == "torque_off" and s["stop_ramp_s"] >= 0.5


@pytest.mark.slow
def test_play_finish_and_fault_endings(tmp_path):
    stats = tmp_path / "stats.json"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        returncode, err = finish(play(emu.port, HAND, stats, "--speed", "4"))
        assert returncode == 0 and "handctl: finished:" in err, err
        assert_limp_in_position_mode(emu.port)
        assert json.loads(stats.read_text())["stop_reason"] == "finished"

        stats.unlink()
        proc = play(emu.port, HAND, stats, "--loop", "0")
        wait_for("the motion", proc, moving(emu))
        emu.inject("snap:id=14")
        returncode, err = finish(proc)
        emu.clear_faults()
        assert_limp_in_position_mode(emu.port)
    assert returncode == 3 and "servo 14:" in err and "Traceback" not in err, err
    assert json.loads(stats.read_text())["stop_reason"] == "fault"


def test_play_hang_up_of_its_terminal_ramps_to_rest(tmp_path):
    """The real hang-up: play on a terminal (a pty as its controlling tty, the status line on it),
    and the terminal goes away. The kernel sends SIGHUP and every later write to the tty fails;
    the run still ramps to rest, switches torque off and writes its stats."""
    import fcntl
    import termios

    hand = variant_hand(tmp_path, stop_ramp_s=0.5)
    stats = tmp_path / "stats.json"

    def controlling_tty() -> None:
        fcntl.ioctl(0, termios.TIOCSCTTY, 0)

    with Emulator(protocol="dynamixel", hand=hand) as emu:
        # opened after the emulator forked, so that closing it here really closes the terminal
        master, slave = pty.openpty()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen([sys.executable, "-m", "controller", "play", str(GESTURES / "three.yaml"), "--port",
                                 emu.port, "--hand", str(hand), "--stats", str(stats), "--loop", "0"],
                                cwd=ROOT, env=env, stdin=slave, stdout=slave, stderr=slave,
                                start_new_session=True, preexec_fn=controlling_tty)
        os.close(slave)
        try:
            seen = bytearray()

            def drain() -> None:
                import select
                while select.select([master], [], [], 0)[0]:
                    try:
                        chunk = os.read(master, 4096)
                    except OSError:
                        return
                    if not chunk:
                        return
                    seen.extend(chunk)

            def ready() -> bool:
                drain()
                return moving(emu)()

            wait_for("the motion", proc, ready)
            assert b"playing three" in seen
            os.close(master)                  # the terminal window closes
            master = -1
            proc.wait(timeout=WAIT_S)
        finally:
            if master >= 0:
                os.close(master)
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        angles = emu.joint_angles()
        assert_limp_in_position_mode(emu.port)
    assert proc.returncode == 129
    assert max(abs(a) for a in angles.values()) < 5.0, angles
    s = json.loads(stats.read_text())
    assert s["stop_reason"] == "hung_up" and s["exit_action"] == "torque_off"


# -- session -------------------------------------------------------------------------------------
@pytest.mark.parametrize("sig, code, word", SIGNAL_ENDINGS, ids=SIGNAL_IDS)
def test_session_signal_logs_its_end_and_leaves_servos_limp(tmp_path, sig, code, word):
    script, profile, logs = session_files(tmp_path)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = cli("session", str(script), "--profile", str(profile), "--port", emu.port, "--log", str(logs),
                   "--no-keys")
        wait_for("a rep", proc, rep_started(logs, emu))
        proc.send_signal(sig)
        returncode, err = finish(proc)
        assert_limp_in_position_mode(emu.port)
    assert returncode == code, err
    assert "Traceback" not in err
    (log_path,) = logs.glob("*.jsonl")
    log = read_log(log_path)
    assert log.end is not None and log.end["reason"] == word, log.events[-3:]


@pytest.mark.slow
def test_session_finish_and_fault_endings(tmp_path):
    script, profile, logs = session_files(tmp_path)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        returncode, err = finish(cli("session", str(script), "--profile", str(profile), "--port", emu.port,
                                     "--log", str(logs / "ok"), "--no-keys", "--speed", "4"))
        assert returncode == 0, err
        assert read_log(next((logs / "ok").glob("*.jsonl"))).end["reason"] == "completed"
        assert_limp_in_position_mode(emu.port)

        proc = cli("session", str(script), "--profile", str(profile), "--port", emu.port, "--log",
                   str(logs / "fault"), "--no-keys")
        wait_for("a rep", proc, rep_started(logs / "fault", emu))
        emu.inject("snap:id=13")
        returncode, err = finish(proc)
        emu.clear_faults()
        assert_limp_in_position_mode(emu.port)
    assert returncode == 3 and "Traceback" not in err, err
    assert read_log(next((logs / "fault").glob("*.jsonl"))).end["reason"] == "fault"


# -- calibrate -------------------------------------------------------------------------------------
def calibrate(port: str, out: Path, *extra: str) -> subprocess.Popen:
    return cli("calibrate", "--port", port, "--out", str(out), "--ids", "6", "--yes", *extra)


def reeling_in(emu: Emulator) -> Callable[[], bool]:
    return lambda: emu.servo(6)["torque_enable"] == 1 and emu.servo(6)["operating_mode"] == 5


@pytest.mark.parametrize("sig, code, word", SIGNAL_ENDINGS, ids=SIGNAL_IDS)
def test_calibrate_signal_restores_modes_and_writes_nothing(tmp_path, sig, code, word):
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = calibrate(emu.port, out, "--speed", "100")
        wait_for("the reel-in", proc, reeling_in(emu))
        proc.send_signal(sig)
        returncode, err = finish(proc)
        regs = sdk_registers(emu.port)
    assert returncode == code, err
    assert f"handctl: {word}; every servo limp and back in position mode, nothing written" in err, err
    assert [r["torque"] for r in regs.values()] == [0] * 15 and [r["mode"] for r in regs.values()] == [3] * 15
    assert not out.exists() and "Traceback" not in err


def test_calibrate_second_signal_cannot_skip_the_restore(tmp_path):
    """A burst of signals (a user hammering Ctrl-C, a supervisor's TERM then HUP): the first stops
    the calibration, the rest cannot cut its restore short."""
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = calibrate(emu.port, out, "--speed", "100")
        wait_for("the reel-in", proc, reeling_in(emu))
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGTERM, signal.SIGQUIT):
            proc.send_signal(sig)
        returncode, err = finish(proc)
        regs = sdk_registers(emu.port)
    # pending signals are delivered lowest number first, so the burst's first is not ours to choose
    word = {code: word for _, code, word in SIGNAL_ENDINGS}[returncode]
    assert [r["torque"] for r in regs.values()] == [0] * 15 and [r["mode"] for r in regs.values()] == [3] * 15
    assert f"{word}; every servo limp and back in position mode, nothing written" in err and "Traceback" not in err
    assert err.count("nothing written") == 1 and not out.exists()


@pytest.mark.slow
def test_calibrate_finish_and_fault_endings(tmp_path):
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        returncode, err = finish(calibrate(emu.port, out, "--speed", "5000"))
        assert returncode == 0 and out.exists(), err
        assert_limp_in_position_mode(emu.port)
    out2 = tmp_path / "cal2.yaml"
    with Emulator(protocol="dynamixel", hand=HAND, faults="snap:id=6") as emu:
        returncode, err = finish(calibrate(emu.port, out2, "--speed", "5000"))
        assert_limp_in_position_mode(emu.port)
    assert returncode == 3 and "no hard stop" in err, err


def test_calibrate_signal_at_the_prompt_moves_nothing(tmp_path):
    """A stop signal before any servo moved (here while calibrate waits for Enter): its exit code and
    one line; nothing torqued, nothing written."""
    import select

    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = cli("calibrate", "--port", emu.port, "--out", str(out), "--ids", "6", stdin=subprocess.PIPE)
        seen = bytearray()

        def prompted() -> bool:
            while select.select([proc.stderr], [], [], 0)[0]:
                chunk = os.read(proc.stderr.fileno(), 4096)
                if not chunk:
                    break
                seen.extend(chunk)
            return b"Press Enter to start" in seen

        wait_for("the prompt", proc, prompted)
        proc.send_signal(signal.SIGHUP)
        returncode, err = finish(proc)
        assert_limp_in_position_mode(emu.port)
    assert returncode == 129, err
    assert "handctl: hung_up before the motion began; no servo was moved; nothing written" in err
    assert not out.exists() and "Traceback" not in err


# -- a SIGKILL (cannot be caught) leaves modes behind: the next open puts them back ---------------------
def test_after_a_killed_calibration_play_restores_the_modes(tmp_path):
    out = tmp_path / "cal.yaml"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        proc = cli("calibrate", "--port", emu.port, "--out", str(out), "--yes", "--speed", "100")   # every servo
        wait_for("the reel-in", proc, lambda: emu.servo(1)["torque_enable"] == 1)
        proc.kill()
        proc.wait()
        left = sdk_registers(emu.port)
        assert all(r["mode"] == 5 for r in left.values())           # the damage a SIGKILL does
        returncode, err = finish(play(emu.port, HAND, tmp_path / "stats.json", "--speed", "4"))
        regs = sdk_registers(emu.port)
    assert returncode == 0, err
    assert "servo 6 was in current-based position mode (5), set back to position mode (3)" in err, err
    assert err.count("set back to position mode") == 15
    assert [r["mode"] for r in regs.values()] == [3] * 15 and [r["torque"] for r in regs.values()] == [0] * 15


def test_stale_temp_files_of_a_killed_write_are_removed(tmp_path):
    cal = tmp_path / "hand.calibration.yaml"
    cal.write_text(CAL.read_text())
    hand = tmp_path / "hand.yaml"
    hand.write_text(HAND.read_text().replace(HAND.read_text()[HAND.read_text().index("calibration: "):].splitlines()[0],
                                             f"calibration: {cal}"))
    stale, young = tmp_path / f".{cal.name}.abc123.tmp", tmp_path / f".{cal.name}.def456.tmp"
    stale.write_text("half a calibr")
    young.write_text("being written")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    proc = cli("play", str(GESTURES / "one.yaml"), "--hand", str(hand), "--dry-run")
    returncode, err = finish(proc)
    assert returncode == 0, err
    assert not stale.exists() and young.exists()            # a young one may be a write in progress
    assert f"note: removed {stale}, left by an interrupted write of {cal}" in err


# -- the port vanishes (the adapter unplugged: here the emulator and its pty go away) ---------------
def _one_vanished_line(err: str) -> None:
    lines = [line for line in err.splitlines() if line.startswith("handctl: port vanished")]
    assert len(lines) == 1 and "Traceback" not in err and "OSError" not in err, err
    assert "stopped safely" not in err     # nothing could be sent: it is not safe, and says so
    assert "torque off" in lines[0]          # says what it could not do, and the fix


def _vanish_while(start: Callable[[str], subprocess.Popen], what: str,
                  ready: Callable[[Emulator], Callable[[], bool]]) -> str:
    """Start a command on an emulated hand, unplug the emulator once ``ready``; the command must end
    with exit 3 and one line. Returns its stderr."""
    emu = Emulator(protocol="dynamixel", hand=HAND).start()
    try:
        proc = start(emu.port)
        wait_for(what, proc, ready(emu))
    finally:
        emu.stop()
    returncode, err = finish(proc)
    assert returncode == 3, err
    _one_vanished_line(err)
    return err


def test_play_port_vanishing_exits_3_in_one_line(tmp_path):
    stats = tmp_path / "stats.json"
    _vanish_while(lambda port: play(port, HAND, stats, "--loop", "0"), "the motion", moving)
    assert json.loads(stats.read_text())["stop_reason"] == "vanished"


def test_session_port_vanishing_exits_3_and_logs_it(tmp_path):
    script, profile, logs = session_files(tmp_path)
    _vanish_while(lambda port: cli("session", str(script), "--profile", str(profile), "--port", port, "--log",
                                   str(logs), "--no-keys"), "a rep", lambda emu: rep_started(logs, emu))
    (log_path,) = logs.glob("*.jsonl")
    assert read_log(log_path).end["reason"] == "vanished"


def test_calibrate_port_vanishing_exits_3_in_one_line(tmp_path):
    out = tmp_path / "cal.yaml"
    err = _vanish_while(lambda port: calibrate(port, out, "--speed", "100"), "the reel-in", reeling_in)
    assert "nothing written" in err and not out.exists()


# -- Feetech: the same ending, read back with scservo_sdk ------------------------------------------------
def test_feetech_play_hang_up_ramps_to_rest_and_leaves_servos_limp(tmp_path):
    import scservo_sdk as scs
    from play_fakes import HAND_FEETECH

    hand = variant_hand(tmp_path, HAND_FEETECH, stop_ramp_s=0.5)
    stats = tmp_path / "stats.json"
    with Emulator(protocol="feetech", hand=hand) as emu:
        proc = play(emu.port, hand, stats, "--loop", "0")
        wait_for("the motion", proc, lambda: emu.servo(1)["torque_enable"] == 1 and
                 emu.joint_angles()["little.mcp"] > 20.0)
        proc.send_signal(signal.SIGHUP)
        returncode, err = finish(proc)
        handler = scs.PortHandler(emu.port)
        assert handler.openPort() and handler.setBaudRate(1_000_000)
        packets = scs.PacketHandler(0)
        try:   # STS3215 memory table: torque enable 40, mode 33, torque limit 48
            torque = [packets.read1ByteTxRx(handler, sid, 40)[0] for sid in IDS]
            mode = [packets.read1ByteTxRx(handler, sid, 33)[0] for sid in IDS]
            limit = [packets.read2ByteTxRx(handler, sid, 48)[0] for sid in IDS]
        finally:
            handler.closePort()
    assert returncode == 129, err
    assert torque == [0] * 15 and mode == [0] * 15 and limit == [1000] * 15
    assert json.loads(stats.read_text())["stop_reason"] == "hung_up"


# -- an unexpected exception (a bug): the hand is made safe and the stats written before the traceback ------
def test_unexpected_error_ramps_to_rest_then_raises(tmp_path, break_on_call):
    from controller.cli import main
    from controller.play import loop as loop_module

    break_on_call(loop_module.MotionSource, "target", 150, RuntimeError("a bug in the source"))
    stats = tmp_path / "stats.json"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with pytest.raises(RuntimeError, match="a bug in the source"):
            main(["play", str(GESTURES / "three.yaml"), "--port", emu.port, "--stats", str(stats), "--loop", "0"])
        angles = emu.joint_angles()
        assert_limp_in_position_mode(emu.port)
    assert max(abs(a) for a in angles.values()) < 5.0, angles
    s = json.loads(stats.read_text())
    assert s["exit_action"] == "torque_off" and "RuntimeError: a bug in the source" in s["fault"]


# -- a signal to the whole process group: a terminal hang-up, `timeout`, a service manager's stop ------
# The built-in emulator is a child of the command, in its group: it must leave the signal to the
# command, which ramps to rest on it and then stops it (firmware_sim/emulator.py).
GROUP_ENDINGS = [(signal.SIGTERM, 143, "terminated"), (signal.SIGHUP, 129, "hung_up")]
GROUP_IDS = [w for _, _, w in GROUP_ENDINGS]


def recorded_past(record: Path, t: float) -> Callable[[], bool]:
    """The run's --record has a row past motion time ``t`` (the motion is under way)."""
    def ready() -> bool:
        try:
            lines = record.read_text().splitlines()
        except FileNotFoundError:
            return False
        return any(line.split(",", 1)[0].replace(".", "", 1).isdigit() and float(line.split(",", 1)[0]) > t
                   for line in lines[-3:-1])
    return ready


class StderrWatch:
    """Reads a command's stderr as it comes, to wait for a line without losing what it said."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc, self.seen = proc, bytearray()

    def says(self, text: str) -> Callable[[], bool]:
        import select

        def ready() -> bool:
            fd = self.proc.stderr.fileno()
            while select.select([fd], [], [], 0)[0]:
                chunk = os.read(fd, 4096)
                if not chunk:
                    break
                self.seen.extend(chunk)
            return text.encode() in self.seen
        return ready

    def finish(self) -> tuple[int, str]:
        code, rest = finish(self.proc)
        return code, self.seen.decode(errors="replace") + rest


def group_ending(proc: subprocess.Popen, sig: int, what: str, ready: Callable[[], bool],
                 watch: StderrWatch | None = None) -> tuple[int, str]:
    wait_for(what, proc, ready)
    os.killpg(proc.pid, sig)
    code, err = watch.finish() if watch is not None else finish(proc)
    assert "Traceback" not in err and "port vanished" not in err, err
    return code, err


@pytest.mark.parametrize("sig, code, word", GROUP_ENDINGS, ids=GROUP_IDS)
def test_play_on_the_built_in_emulator_ends_safely_on_a_signal_to_its_group(tmp_path, sig, code, word):
    record, stats = tmp_path / "run.csv", tmp_path / "stats.json"
    proc = cli("play", str(GESTURES / "three.yaml"), "--loop", "0", "--record", str(record), "--stats",
               str(stats), start_new_session=True)
    returncode, err = group_ending(proc, sig, "the motion", recorded_past(record, 0.3))
    assert returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err, err
    s = json.loads(stats.read_text())
    assert s["stop_reason"] == word and s["exit_action"] == "torque_off", s


@pytest.mark.parametrize("sig, code, word", GROUP_ENDINGS, ids=GROUP_IDS)
def test_pose_on_the_built_in_emulator_ends_safely_on_a_signal_to_its_group(sig, code, word):
    proc = cli("pose", "index.mcp=40", start_new_session=True)
    watch = StderrWatch(proc)
    returncode, err = group_ending(proc, sig, "the hold", watch.says("holding the posture"), watch)
    assert returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err, err


class SignalOnLine:
    """A stderr that sends ``sig`` to this process the moment ``text`` is written to it."""

    def __init__(self, text: str, sig: int) -> None:
        self.text, self.sig, self.written = text, sig, []

    def write(self, s: str) -> int:
        self.written.append(s)
        if self.text in s:
            os.kill(os.getpid(), self.sig)
        return len(s)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def test_pose_ramps_to_rest_on_a_signal_right_after_it_says_it_holds(monkeypatch):
    """The hold line is said once the loop owns the stop signals: a signal that follows it ends in the
    loop's ramp and exit action, never in "no servo was moved" (CI once sent it in between)."""
    from controller.cli import main

    stream = SignalOnLine("holding the posture", signal.SIGHUP)
    monkeypatch.setattr(sys, "stderr", stream)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        code = main(["pose", "index.mcp=40", "--port", emu.port])
        assert_limp_in_position_mode(emu.port)
    said = "".join(stream.written)
    assert code == 129, said
    assert "handctl: hung_up:" in said and "torque_off" in said and "no servo was moved" not in said, said


@pytest.mark.parametrize("sig, code, word", GROUP_ENDINGS, ids=GROUP_IDS)
def test_session_on_the_built_in_emulator_ends_safely_on_a_signal_to_its_group(tmp_path, sig, code, word):
    script, profile, logs = session_files(tmp_path)
    proc = cli("session", str(script), "--profile", str(profile), "--log", str(logs), "--no-keys",
               start_new_session=True)
    started = lambda: any(e.get("event") == "rep_start" for e in log_events(logs))   # noqa: E731
    returncode, err = group_ending(proc, sig, "a rep", started)
    assert returncode == code, err
    (log_path,) = logs.glob("*.jsonl")
    log = read_log(log_path)
    assert log.end is not None and log.end["reason"] == word, log.events[-3:]


@pytest.mark.parametrize("sig, code, word", GROUP_ENDINGS, ids=GROUP_IDS)
def test_calibrate_on_the_built_in_emulator_restores_on_a_signal_to_its_group(tmp_path, sig, code, word):
    out = tmp_path / "cal.yaml"
    proc = cli("calibrate", "--out", str(out), "--ids", "6", "--yes", "--speed", "100", start_new_session=True)
    watch = StderrWatch(proc)
    returncode, err = group_ending(proc, sig, "the reel-in", watch.says("reeling in"), watch)
    assert returncode == code, err
    assert f"handctl: {word}; every servo limp and back in position mode, nothing written" in err, err
    assert not out.exists()


# -- a signal while the command is still starting (imports, loading): never lost, never silent --------
def _signal_sets(pid: int) -> dict[str, int]:
    """The process's blocked, caught and ignored signal sets (/proc/PID/status), as bit masks."""
    out = {}
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            key, _, value = line.partition(":")
            if key in ("SigBlk", "SigCgt", "SigIgn"):
                out[key] = int(value.strip(), 16)
    return out


def starting(proc: subprocess.Popen, sig: int) -> Callable[[], bool]:
    """handctl has begun (its stop signals blocked) and has no handler yet: the start-up window."""
    bit = 1 << (sig - 1)

    def ready() -> bool:
        try:
            sets = _signal_sets(proc.pid)
        except OSError:
            return False
        return bool(sets["SigBlk"] & bit) and not sets["SigCgt"] & bit
    return ready


@pytest.mark.parametrize("ignored", [False, True], ids=["default", "ignored-at-start"])
def test_a_signal_while_the_command_starts_ends_it_before_anything_moves(ignored):
    """Before its handlers exist a signal used to kill the command without a word (exit -1), or,
    when the signal was ignored at start (nohup, a supervisor that ignores hang-ups), be lost:
    the run then went on. It waits (blocked) for the handlers instead and ends the command."""
    def ignore_hang_ups() -> None:
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    proc = cli("play", str(GESTURES / "three.yaml"), "--loop", "0", preexec_fn=ignore_hang_ups if ignored else None)
    try:
        wait_for("the start", proc, starting(proc, signal.SIGHUP))
        proc.send_signal(signal.SIGHUP)
    finally:
        returncode, err = finish(proc)
    assert returncode == 129, err
    assert "handctl: hung_up before the motion began; no servo was moved" in err and "Traceback" not in err, err
