"""Manual range finding (`handctl calibrate --manual` on a Feetech hand; HopeJr's SCS0009 has no force
control at all): torque off, the user moves every joint through its whole range by hand while a live
table shows each servo's least, present and greatest position; Enter ends it.

As LeRobot's ``record_ranges_of_motion`` does, the limits are the extremes seen. A position read that
jumps by more than half the model's positions (0..1023 on an SCS0009) since the previous read has
wrapped across the end of the servo's travel (no hand moves a joint that fast in one read): that
servo is refused, since no goal could reach both sides of the wrap. Tendon servos first need the open
hand (every joint straight, read when the user presses Enter) for their zero; 1:1 and coupled servos
take theirs from the range, over the joint's range (``linear_entry``).

The reporter shows the table (``table``: refreshed in place on a terminal, one line a second
otherwise) and says when Enter was pressed (``enter_pressed``, which never blocks).
"""
from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from controller.bus.base import Bus
from controller.calibration.procedure import CalEvent, ServoOutcome
from controller.config.servos import ServoSpec, Transmission
from controller.transmission.calibration_file import ServoCalibration, linear_entry
from controller.transmission.mapping import TendonMapping


class RangeReporter(Protocol):
    def event(self, event: CalEvent) -> None: ...

    def prompt(self, message: str) -> str: ...

    def table(self, header: str, rows: Sequence[str]) -> None:
        """Show the live table (refreshed in place where the output allows it)."""

    def enter_pressed(self) -> bool:
        """Whether the user pressed Enter since the last call (never blocks)."""


@dataclass
class Track:
    """One servo's extremes while the user moves it, and whether its reading wrapped."""

    spec: ServoSpec
    resolution: int                 # positions per travel (SCS0009: 1024)
    least: int
    greatest: int
    present: int
    wrapped_at: list[tuple[int, int]] = field(default_factory=list)   # (from, to) of each jump over the end

    def update(self, position: int) -> None:
        if abs(position - self.present) > self.resolution // 2:
            self.wrapped_at.append((self.present, position))
        self.present = position
        self.least = min(self.least, position)
        self.greatest = max(self.greatest, position)


@dataclass
class RangeOptions:
    sample_s: float = 0.02          # one sync read per sample (LeRobot's throttle too)
    min_span_ticks: int = 20        # extremes closer than this: the joint was not moved
    read_attempts: int = 5          # LeRobot's num_retry for the same read


class RangeFinder:
    """The manual range finding of the module docstring."""

    def __init__(self, bus: Bus, mapping: TendonMapping, reporter: RangeReporter,
                 options: RangeOptions | None = None) -> None:
        self.bus = bus
        self.mapping = mapping
        self.reporter = reporter
        self.options = options or RangeOptions()

    def run(self, ids: Sequence[int]) -> list[ServoOutcome]:
        specs = {s.id: s for s in self.mapping.specs}
        chosen = [specs[sid] for sid in ids]
        self.bus.set_torque(list(self.mapping.ids), False)
        zeros: dict[int, int] = {}
        if any(s.transmission is Transmission.TENDON for s in chosen):
            self.reporter.prompt("Torque is off. Hold the hand open, every joint straight, and press Enter.")
            zeros = self._positions(ids)
        self.reporter.prompt("Move every joint through its whole range, each to both of its ends, while the "
                             "table shows the range seen; press Enter to start, and Enter again when done.")
        start = self._positions(ids)
        tracks = {sid: Track(specs[sid], self._resolution(specs[sid]), p, p, p) for sid, p in start.items()}
        try:
            self._show(tracks)
            while not self.reporter.enter_pressed():
                time.sleep(self.options.sample_s)
                for sid, p in self._positions(ids).items():
                    tracks[sid].update(p)
                self._show(tracks)
            self._show(tracks)
        finally:
            self._limp_all()
        outcomes = [self._judge(tracks[sid], zeros.get(sid)) for sid in ids]
        for o in outcomes:
            self.reporter.event(CalEvent("found" if o.ok else "problem", o.message, o.servo_id, 1.0))
        return outcomes

    def _limp_all(self) -> None:
        """Every servo limp at the end, whatever torqued one meanwhile (read back by the caller)."""
        from controller.bus.base import BusError

        with contextlib.suppress(BusError):     # the port or a servo is gone: the caller says so
            self.bus.set_torque(list(self.mapping.ids), False)

    def _positions(self, ids: Sequence[int]) -> dict[int, int]:
        from controller.bus.base import BusError, PortVanished

        for attempt in range(self.options.read_attempts):
            try:
                return {sid: st.position for sid, st in self.bus.read_states(list(ids)).items()}
            except PortVanished:
                raise
            except BusError:
                if attempt + 1 == self.options.read_attempts:
                    raise
                time.sleep(self.options.sample_s)
        raise AssertionError("unreachable")

    def _resolution(self, spec: ServoSpec) -> int:
        models = getattr(self.bus, "models", None)
        if isinstance(models, dict) and spec.id in models:
            lo, hi = models[spec.id].info.position_range
        else:
            from controller.bus.tables import default_registry

            lo, hi = default_registry().model(spec.model).info.position_range
        return int(hi) - int(lo) + 1

    def _show(self, tracks: dict[int, Track]) -> None:
        rows = [f"{t.spec.id:>3} {t.spec.channel:<12} {t.least:>6} {t.present:>6} {t.greatest:>6}"
                + ("  WRAPPED" if t.wrapped_at else "") for t in tracks.values()]
        self.reporter.table(f"{'id':>3} {'channel':<12} {'min':>6} {'pos':>6} {'max':>6}", rows)

    def _judge(self, t: Track, zero: int | None) -> ServoOutcome:
        spec, o = t.spec, self.options
        sid = spec.id
        measured = {"min": float(t.least), "max": float(t.greatest)}
        if t.wrapped_at:
            a, b = t.wrapped_at[0]
            return ServoOutcome(sid, spec.channel, False,
                                f"servo {sid} ({spec.channel}): its reading jumped from {a} to {b}, across the end "
                                f"of its 0..{t.resolution - 1} travel: the joint's range does not fit one travel of "
                                f"the servo; re-mount the horn so that it does and calibrate again", None, measured)
        if t.greatest - t.least < o.min_span_ticks:
            return ServoOutcome(sid, spec.channel, False,
                                f"servo {sid} ({spec.channel}): moved only {t.greatest - t.least} ticks "
                                f"({t.least}..{t.greatest}); move the joint to both of its ends", None, measured)
        lo, hi = t.least, t.greatest
        if spec.transmission is Transmission.TENDON:
            assert zero is not None
            if not lo <= zero <= hi:
                return ServoOutcome(sid, spec.channel, False,
                                    f"servo {sid} ({spec.channel}): the open hand read {zero}, outside the range "
                                    f"{lo}..{hi} seen: hold the hand open at the first Enter", None, measured)
            cal = ServoCalibration(zero, lo, hi)
        else:
            scale = 2 * math.pi / spec.ticks_per_rev
            rom = spec.range_deg
            cal = linear_entry(lo * scale, hi * scale, (hi - lo) * scale / (rom[1] - rom[0]), rom, spec.inverted,
                               scale)
        return ServoOutcome(sid, spec.channel, True,
                            f"servo {sid} ({spec.channel}): range {lo}..{hi}, zero {cal.zero_ticks}", cal, measured)
