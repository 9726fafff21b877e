"""`handctl calibrate` on the emulated HopeJr (16 SCS0009 over the pty, real SDK): no current, no torque
limit register, no extended mode. The emulator's hand has every calibration entry shifted by SHIFT
ticks from the shipped nominal one, so the measured limits can only come from the joints' stops (the
automatic routine) or from what the "user" moved (the manual range table)."""
from __future__ import annotations

import csv
import os
import re
import threading
import time
from pathlib import Path

import pytest

from controller.cli import main
from controller.transmission.calibration_file import load_calibration
from firmware_sim import Emulator

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hopejr-right.yaml"
SHIFT = 30


def _truth_hand(tmp: Path) -> Path:
    """The shipped hand, its emulated stops SHIFT ticks up (the calibration the emulator builds it from)."""
    (tmp / HAND.name).write_text(HAND.read_text(encoding="utf-8"), encoding="utf-8")
    cal = HAND.with_name("hopejr-right.calibration.yaml").read_text(encoding="utf-8")
    cal = re.sub(r"zero_ticks: (\d+), min_ticks: (\d+), max_ticks: (\d+)",
                 lambda m: ", ".join(f"{k}: {int(v) + SHIFT}" for k, v in
                                     zip(("zero_ticks", "min_ticks", "max_ticks"), m.groups(), strict=True)), cal)
    (tmp / "hopejr-right.calibration.yaml").write_text(cal, encoding="utf-8")
    return tmp / HAND.name


def _auto(tmp: Path, ids: str | None, faults: str | None = None, speed: str = "600") -> tuple[int, Path, list[int]]:
    out = tmp / "measured.calibration.yaml"
    with Emulator(protocol="feetech", hand=_truth_hand(tmp), faults=faults) as emu:
        args = ["calibrate", "--hand", str(HAND), "--port", emu.port, "--yes", "--out", str(out), "--speed", speed]
        code = main(args + (["--ids", ids] if ids else []))
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 17)]
    return code, out, torque


def _near(value: int, expected: int, tol: int, what: str) -> None:
    assert abs(value - expected) <= tol, f"{what}: {value}, expected {expected} ± {tol}"


def _check_auto(cal: dict, ids: list[int]) -> None:
    """Against the emulated hand: 1:1 thumb servos 212..812 (+SHIFT); radial flexors open at 300 and
    ulnar ones at 724 (+SHIFT), stops 455 ticks of reel-in further; pip+dip servos from the open
    hand (212, or 812 inverted, +SHIFT) to where the emulated pip meets its stop (about 12 ticks past
    the nominal 600: the dip's spring shares the excursion)."""
    for sid in ids:
        c = cal[sid]
        if sid <= 4:
            _near(c.min_ticks, 212 + SHIFT, 2, f"servo {sid} min")
            _near(c.max_ticks, 812 + SHIFT, 2, f"servo {sid} max")
            assert c.ratio_rad_per_deg is not None
        elif sid % 3 == 2:          # radial flexors 5, 8, 11, 14
            _near(c.zero_ticks, 300 + SHIFT, 4, f"servo {sid} zero")
            _near(c.max_ticks, 755 + SHIFT, 4, f"servo {sid} stop")
        elif sid % 3 == 0:          # ulnar flexors 6, 9, 12, 15 (direction -1)
            _near(c.zero_ticks, 724 + SHIFT, 4, f"servo {sid} zero")
            _near(c.min_ticks, 269 + SHIFT, 4, f"servo {sid} stop")
        else:                       # pip+dip 7, 10 (13, 16 inverted)
            open_end, flexed = (212, 824) if sid in (7, 10) else (812, 200)
            lo, hi = sorted((open_end + SHIFT, flexed + SHIFT))
            _near(c.min_ticks, lo, 6, f"servo {sid} min")
            _near(c.max_ticks, hi, 6, f"servo {sid} max")
            _near(c.zero_ticks, open_end + SHIFT, 6, f"servo {sid} zero")
        assert c.min_ticks <= c.zero_ticks <= c.max_ticks


def test_auto_calibrates_a_thumb_servo_a_flexor_pair_and_a_pip_dip_servo(tmp_path: Path, capsys) -> None:
    code, out, torque = _auto(tmp_path, "1,5,6,7")
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err and "wrote" in err and "(4 of 4 servo(s) measured)" in err
    cal = load_calibration(out).servos
    _check_auto(cal, [1, 5, 6, 7])
    assert cal[2].min_ticks == 212     # not selected: the old (nominal) entry kept
    assert torque == [0] * 16


def test_a_snapped_tendon_is_one_line_and_exit_1(tmp_path: Path, capsys) -> None:
    code, out, torque = _auto(tmp_path, "5", faults="snap:id=5", speed="1200")
    err = capsys.readouterr().err
    assert code == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("handctl: nothing written") and "servo 5 (index.mcp): no flexion stop before" in last
    assert "Traceback" not in err and not out.exists()
    assert torque == [0] * 16


@pytest.mark.slow
def test_auto_calibrates_every_servo_then_plays_inside_the_measured_limits(tmp_path: Path, capsys) -> None:
    code, out, torque = _auto(tmp_path, None)
    assert code == 0, capsys.readouterr().err
    cal = load_calibration(out).servos
    _check_auto(cal, list(range(1, 17)))
    assert torque == [0] * 16
    record = tmp_path / "record.csv"
    with Emulator(protocol="feetech", hand=_truth_hand(tmp_path)) as emu:
        assert main(["play", str(ROOT / "gestures" / "asl" / "v.yaml"), "--port", emu.port, "--hand", str(HAND),
                     "--calibration", str(out), "--record", str(record)]) == 0
    with open(record, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    for sid, c in cal.items():
        goals = [int(r[f"servo{sid}.goal"]) for r in rows]
        assert c.min_ticks <= min(goals) and max(goals) <= c.max_ticks, sid


class _Stdin:
    """A pipe in place of stdin: the test presses Enter when it has moved the shafts."""

    def __init__(self) -> None:
        r, self.w = os.pipe()
        self.file = os.fdopen(r, "r")

    def enter(self) -> None:
        os.write(self.w, b"\n")

    def close(self) -> None:
        os.close(self.w)
        self.file.close()


def _manual(tmp: Path, monkeypatch, ids: str, moves: dict[int, list[int]],
            held: tuple[int, ...] = (), bare: bool = False) -> tuple[int, Path, list[int]]:
    """`calibrate --manual`: Enter at the open hand, Enter to start the table, the shafts moved along
    ``moves`` (the "user"; each position held a few reads), Enter to finish."""
    out = tmp / "manual.calibration.yaml"
    stdin = _Stdin()
    monkeypatch.setattr("sys.stdin", stdin.file)
    emulated = {"model": "SCS0009", "ids": "1-16"} if bare else {"hand": _truth_hand(tmp)}
    with Emulator(protocol="feetech", **emulated) as emu:
        def user() -> None:
            if 5 in moves:                 # a tendon servo: the open hand is asked first (at rest: open)
                stdin.enter()
                time.sleep(0.3)
            stdin.enter()                  # start the table
            time.sleep(0.3)
            for k in range(max(len(m) for m in moves.values())):
                for sid, path in moves.items():
                    if k < len(path):
                        if sid in held:    # a tendon the finger's springs would pull back: held there
                            emu.set_register(sid, "torque_enable", 1)
                            emu.set_register(sid, "goal_position", path[k])
                        emu.set_register(sid, "present_position", path[k])
                time.sleep(0.1)
            stdin.enter()                  # done

        helper = threading.Thread(target=user, daemon=True)
        helper.start()
        try:
            code = main(["calibrate", "--manual", "--hand", str(HAND), "--port", emu.port, "--out", str(out),
                         "--ids", ids])
        finally:
            helper.join(10)
            stdin.close()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 17)]
    return code, out, torque


def test_manual_range_table_takes_the_extremes_the_user_moved(tmp_path: Path, monkeypatch, capsys) -> None:
    moves = {1: [400, 300, 260, 250, 500, 700, 830, 600],        # thumb.cmc (1:1): 250..830, inside its stops
             7: [300, 500, 700, 850, 600, 260, 230]}              # index pip+dip (coupled): 230..850
    code, out, torque = _manual(tmp_path, monkeypatch, "1,5,7", {**moves, 5: [340, 500, 700, 790, 500, 331]},
                                held=(5,))
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Hold the hand open" in err and "handctl: range (id channel min pos max)" in err
    cal = load_calibration(out).servos
    assert (cal[1].min_ticks, cal[1].max_ticks) == (250, 830)
    assert (cal[7].min_ticks, cal[7].max_ticks) == (230, 850) and cal[7].zero_ticks == 230
    assert cal[1].ratio_rad_per_deg is not None
    _near(cal[5].zero_ticks, 300 + SHIFT, 3, "servo 5 zero (the open hand at the first Enter)")
    assert cal[5].max_ticks == 790
    assert torque == [0] * 16


def test_manual_range_across_the_end_of_the_travel_is_refused(tmp_path: Path, monkeypatch, capsys) -> None:
    # bare servos (no hand whose stops would push the shaft back): the "user" turns it past 1023
    code, out, _ = _manual(tmp_path, monkeypatch, "1", {1: [900, 1000, 1020, 5, 30, 900]}, bare=True)
    err = capsys.readouterr().err
    assert code == 1, err
    last = err.strip().splitlines()[-1]
    assert "servo 1 (thumb.cmc): its reading jumped from 1020 to 5, across the end of its 0..1023 travel" in last
    assert "Traceback" not in err and not out.exists()


def _mid_run(tmp: Path, ids: str, act) -> tuple[int, str, list[int], Path]:
    """`calibrate` in its own process on the emulated HopeJr; ``act(emu, proc)`` once servo 1 is torqued."""
    import signal  # noqa: F401  (act may send one)
    import subprocess
    import sys

    out = tmp / "mid.calibration.yaml"
    with Emulator(protocol="feetech", hand=_truth_hand(tmp)) as emu:
        proc = subprocess.Popen([sys.executable, "-m", "controller", "calibrate", "--hand", str(HAND), "--port",
                                 emu.port, "--out", str(out), "--ids", ids, "--yes"], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            deadline = time.monotonic() + 30
            while emu.servo(1)["torque_enable"] != 1:          # stepping thumb.cmc toward its stops
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
                time.sleep(0.01)
            act(emu, proc)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        torque = [emu.servo(i)["torque_enable"] for i in range(1, 17)]
    return proc.returncode, err, torque, out


def test_a_servo_lost_mid_calibration_exits_3_with_the_others_limp(tmp_path: Path) -> None:
    code, err, torque, out = _mid_run(tmp_path, "1,3", lambda emu, proc: emu.inject("vanish:id=1"))
    assert code == 3, err
    assert "Traceback" not in err and "servo 1 (thumb.cmc): bus error" in err.strip().splitlines()[-1], err
    assert load_calibration(out).servos[3].ratio_rad_per_deg is not None      # servo 3 measured and written
    assert [t for sid, t in enumerate(torque, start=1) if sid != 1] == [0] * 15


def test_sigterm_mid_calibration_leaves_every_servo_limp_and_writes_nothing(tmp_path: Path) -> None:
    import signal

    code, err, torque, out = _mid_run(tmp_path, "1", lambda emu, proc: proc.send_signal(signal.SIGTERM))
    assert code == 143 and "every servo limp" in err and "nothing written" in err, err
    assert "Traceback" not in err and torque == [0] * 16 and not out.exists()


def test_the_live_table_is_rewritten_in_place_on_a_terminal() -> None:
    import io

    from controller.commands.calibrate import TerminalReporter

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = Tty()
    reporter = TerminalReporter(out, io.StringIO(""))
    reporter.table("id min pos max", ["1 10 20 30", "2 40 50 60"])
    reporter.table("id min pos max", ["1 10 25 30", "2 40 50 61"])
    text = out.getvalue()
    assert text.count("\x1b[3A") == 1 and text.endswith("\r2 40 50 61\x1b[K\n")   # up 3 lines, then the rows


def _sweep(a: int, b: int, steps: int = 8) -> list[int]:
    """From a to b and back to a, in even steps (a hand moving a joint to its end and back)."""
    there = [round(a + (b - a) * k / steps) for k in range(steps + 1)]
    return there + there[-2::-1]


@pytest.mark.slow
def test_manual_range_table_on_every_servo_then_plays_inside_the_measured_limits(tmp_path: Path, monkeypatch,
                                                                                  capsys) -> None:
    """The "user" moves every servo from the open hand to the emulated hand's flexion end and to its
    extension end (the ends the automatic test finds), holding each there; then `play` keeps every
    goal inside the ranges seen."""
    ends, moves = {}, {}
    for sid in range(1, 17):
        if sid <= 4:          # 1:1: from the open hand (its zero) to one stop, then the other
            ends[sid] = (242, 842)
            rest = {1: 392, 2: 842, 3: 242, 4: 842}[sid]
            moves[sid] = _sweep(rest, 242, 4) + _sweep(rest, 842, 8)
            continue
        if sid % 3 == 2:      # radial flexors: to the flexion stop, and paid out for the abduction
            ends[sid] = (300 + SHIFT, 755 + SHIFT)
        elif sid % 3 == 0:    # ulnar flexors (direction -1)
            ends[sid] = (724 + SHIFT, 269 + SHIFT)
        else:                 # pip+dip: from the open hand to the flexion stop
            ends[sid] = (242, 854) if sid in (7, 10) else (842, 230)
        a, b = ends[sid]
        moves[sid] = _sweep(a, b) + (_sweep(a, a + (a - b) // 10, 2) if sid % 3 != 1 else [])
    code, out, torque = _manual(tmp_path, monkeypatch, "1-16", moves, held=tuple(range(1, 17)))
    err = capsys.readouterr().err
    assert code == 0, err
    assert torque == [0] * 16
    cal = load_calibration(out).servos
    for sid, (a, b) in ends.items():
        lo, hi = sorted((a, b))
        # within 15 ticks of where the "user" sent each shaft: a finger's two flexors, moved together and
        # both held, pull on each other (the fast test above checks the extremes seen exactly)
        assert cal[sid].min_ticks <= lo + 15 and cal[sid].max_ticks >= hi - 15, (sid, cal[sid], lo, hi)
        assert cal[sid].min_ticks <= cal[sid].zero_ticks <= cal[sid].max_ticks
    record = tmp_path / "record.csv"
    with Emulator(protocol="feetech", hand=_truth_hand(tmp_path)) as emu:
        assert main(["play", str(ROOT / "gestures" / "asl" / "v.yaml"), "--port", emu.port, "--hand", str(HAND),
                     "--calibration", str(out), "--record", str(record)]) == 0, capsys.readouterr().err
    with open(record, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    for sid, c in cal.items():
        goals = [int(r[f"servo{sid}.goal"]) for r in rows]
        assert c.min_ticks <= min(goals) and max(goals) <= c.max_ticks, sid
