"""What play's load back-off did during a run, so that it can be said and recorded, not only counted.

The safety policy calls ``BackoffLog.enter``/``over``/``leave`` from its overload check (feedback
ticks with a servo over its threshold or in back-off, never the common case); ``summary`` is the
run's one end line, ``events`` the list the recorder stamps with tick times (controller/play/recorder.py).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field


class BackoffKind(enum.Enum):
    START = "backoff_start"      # a servo's load passed its threshold: its joints release toward rest
    END = "backoff_end"          # its load fell below the resume level: its joints may return


@dataclass(frozen=True)
class BackoffEvent:
    kind: BackoffKind
    servo: int
    load: float                  # at START the load that triggered it; at END the peak during it
    threshold: float


@dataclass
class _Tally:
    times: int = 0
    peak: float = 0.0


@dataclass
class BackoffLog:
    """Back-off episodes per servo (how often, peak load) and the start/end events in order."""

    events: list[BackoffEvent] = field(default_factory=list)
    _tally: dict[int, _Tally] = field(default_factory=dict)
    _peak_now: dict[int, float] = field(default_factory=dict)
    _threshold: dict[int, float] = field(default_factory=dict)

    def enter(self, servo: int, load: float, threshold: float) -> None:
        tally = self._tally.setdefault(servo, _Tally())
        tally.times += 1
        tally.peak = max(tally.peak, load)
        self._peak_now[servo] = load
        self._threshold[servo] = threshold
        self.events.append(BackoffEvent(BackoffKind.START, servo, load, threshold))

    def over(self, servo: int, load: float) -> None:
        """Another sample while backing off: keeps the peak."""
        if load > self._peak_now.get(servo, load):
            self._peak_now[servo] = load
            self._tally[servo].peak = max(self._tally[servo].peak, load)

    def leave(self, servo: int) -> None:
        peak = self._peak_now.pop(servo, None)
        if peak is not None:
            self.events.append(BackoffEvent(BackoffKind.END, servo, peak, self._threshold[servo]))

    @property
    def episodes(self) -> int:
        """How many times a servo entered back-off, over all servos."""
        return sum(t.times for t in self._tally.values())

    def summary(self) -> str | None:
        """``load back-off released servo 6 ×2 (peak load 0.83), servo 9 ×1 (peak load 0.71); threshold 0.6;
        3 time(s) in all``,
        or None when it never released."""
        if not self._tally:
            return None
        parts = [f"servo {sid} ×{t.times} (peak load {t.peak:.2f})" for sid, t in sorted(self._tally.items())]
        thresholds = sorted({f"{v:g}" for v in self._threshold.values()})
        return (f"load back-off released {', '.join(parts)}; threshold {'/'.join(thresholds)}; "
                f"{self.episodes} time(s) in all")
