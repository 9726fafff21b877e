"""Small in-test stand-ins for the loop's unit tests: a hand with ranges and speeds, and a Bus.

The fake bus is for scheduling and policy logic only (what the loop writes, when, and how it
reacts to failures); everything about the real protocols is tested against firmware_sim.
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import pytest

from controller.bus.base import Bus, BusError, ReplyTimeout, ServoInfo, ServoMissing, ServoState
from controller.config.servos import parse_servos
from controller.formats import yamlio
from controller.transmission.calibration_file import load_calibration
from controller.transmission.mapping import TendonMapping

ROOT = Path(__file__).resolve().parents[1]
HAND = ROOT / "configs" / "hand.yaml"
CAL = ROOT / "configs" / "hand.calibration.yaml"


@functools.cache
def shipped_mapping() -> TendonMapping:
    """The default hand's mapping (immutable, so one instance serves every test)."""
    raw = yamlio.load_file(HAND)
    specs = parse_servos(raw, str(HAND))
    return TendonMapping(specs, load_calibration(CAL, [s.id for s in specs]))


class FakeHand:
    """What the loop needs from a HandModel: ranges, speeds and a θ→u map for the recorder."""

    def __init__(self, max_speed_dps: float = 300.0) -> None:
        self.theta_min_deg = [-10.0] * 15
        self.theta_max_deg = [90.0] * 15
        self.max_speed_dps = [max_speed_dps] * 15
        self.kinematics = self

    def u_from_theta_tick(self, theta: Sequence[float]) -> list[float]:
        return [(x + 10.0) / 100.0 for x in theta]


class FakeBus(Bus):
    """Servos that reach their goal at once; failures scripted per call."""

    protocol = "fake"

    def __init__(self, mapping: TendonMapping, start: Sequence[int] | None = None) -> None:
        self.ids = mapping.ids
        self.mapping = mapping
        self.positions = dict(zip(self.ids, start if start is not None else mapping.zero_ticks, strict=False))
        self.writes: list[dict[int, int]] = []
        self.torque_calls: list[tuple[tuple[int, ...], bool]] = []
        self.reads = 0
        self.waiting = False     # inside a read's while_waiting call
        self.fail_reads: set[int] = set()          # read numbers (1-based) that raise
        self.fail_reads_from: int | None = None   # every read from this number on raises
        self.fail_writes_from: int | None = None
        self.fail_torque = False
        self.load: dict[int, float] = {}
        self.temperature: dict[int, float] = {}
        self.errors: dict[int, tuple[str, ...]] = {}
        self.stuck: set[int] = set()
        self.missing: set[int] = set()
        self.reboots: list[int] = []
        self.on_read = None                        # callable(bus) run before each read

    def open(self) -> None: ...

    def close(self) -> None: ...

    def ping(self, servo_id: int) -> ServoInfo | None:
        return None if servo_id in self.missing else ServoInfo(servo_id, 1200, "fake")

    def scan(self, ids: Sequence[int] | None = None) -> list[ServoInfo]:
        return [ServoInfo(i, 1200, "fake") for i in (ids or self.ids) if i not in self.missing]

    def set_torque(self, ids: Sequence[int], on: bool) -> None:
        if self.fail_torque:
            raise BusError("port gone")
        self.torque_calls.append((tuple(ids), on))

    def write_goals(self, goals: Mapping[int, int]) -> None:
        n = len(self.writes) + 1
        if self.fail_writes_from is not None and n >= self.fail_writes_from:
            self.writes.append({})
            raise BusError("write failed")
        for sid, goal in goals.items():
            if not self.mapping.within_limits(sid, goal):
                raise AssertionError(f"goal {goal} for servo {sid} outside limits reached the bus")
        self.writes.append(dict(goals))
        for sid, goal in goals.items():
            if sid not in self.stuck:
                self.positions[sid] = goal

    def read_states(self, ids: Sequence[int], fields: Iterable[object] | None = None,
                    while_waiting: Callable[[], None] | None = None) -> dict[int, ServoState]:
        self.reads += 1
        if while_waiting is not None:
            self.waiting = True
            try:
                while_waiting()
            finally:
                self.waiting = False
        if self.on_read is not None:
            self.on_read(self)
        if self.reads in self.fail_reads or (self.fail_reads_from is not None and self.reads >= self.fail_reads_from):
            raise ReplyTimeout("no reply from servo 5", servo_id=5)
        for sid in ids:
            if sid in self.missing:
                raise ServoMissing(f"servo {sid} missing", servo_id=sid)
        return {sid: ServoState(sid, self.positions[sid], load=self.load.get(sid, 0.1),
                                temperature_c=self.temperature.get(sid, 30.0), errors=self.errors.get(sid, ()))
                for sid in ids}

    def reboot(self, servo_id: int) -> None:
        self.reboots.append(servo_id)
        self.errors.pop(servo_id, None)

    @property
    def last_torque(self) -> bool | None:
        return self.torque_calls[-1][1] if self.torque_calls else None


class ListSource:
    """A source that plays a function of t for ``duration`` s and records what it was given."""

    def __init__(self, fn, duration: float) -> None:
        self.fn = fn
        self.duration = duration
        self.calls: list[tuple[float, object]] = []

    def target(self, t, feedback):
        self.calls.append((t, feedback))
        if t > self.duration:
            return None
        return self.fn(t)


# -- helpers for the emulator-backed tests ------------------------------------------------------
HAND_FEETECH = ROOT / "configs" / "hand-feetech.yaml"
GESTURES = ROOT / "gestures"


def variant_hand(tmp_path: Path, base: Path = HAND, **safety: object) -> Path:
    """A copy of a shipped hand config with some ``safety:`` values changed (same calibration file)."""
    text = base.read_text()
    for key, value in safety.items():
        lines = text.splitlines(keepends=True)
        for i, line in enumerate(lines):
            if line.startswith(f"  {key}:"):
                comment = line.find("#")
                lines[i] = f"  {key}: {value}" + (f"   {line[comment:]}" if comment > 0 else "\n")
                break
        else:
            raise KeyError(key)
        text = "".join(lines)
    raw = yamlio.loads(text, "variant")
    cal = (base.parent / raw["calibration"]).resolve()
    text = text.replace(f"calibration: {raw['calibration']}", f"calibration: {cal}")
    out = tmp_path / base.name
    out.write_text(text)
    return out


def read_csv_columns(path: Path) -> tuple[list[str], list[list[str]]]:
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def eq9_error(measured: Sequence[float], reference: Sequence[float], floor: float = 5.0) -> float:
    """Paper eq. (9): mean |y_p − y_f| / |y_p| (y_p measured, y_f reference) over the samples where
    |y_p| > ``floor`` degrees (the relative error of a joint near 0° says nothing)."""
    pairs = [(m, r) for m, r in zip(measured, reference, strict=False) if abs(m) > floor]
    if not pairs:
        raise ValueError("no samples above the floor")
    return sum(abs(m - r) / abs(m) for m, r in pairs) / len(pairs)


def on_plant(plant: str) -> object:
    """``plant`` for ``Emulator(plant=...)``; skips the test when the MuJoCo plant's [sim] extra is missing."""
    if plant == "mujoco":
        pytest.importorskip("mujoco", reason="the [sim] extra (mujoco) is not installed")
    return None if plant == "default" else plant


# the emulator tests that run on both plants: the default (quasi-static, or $FIRMWARE_SIM_PLANT) and MuJoCo
PLANTS = ["default", "mujoco"]
