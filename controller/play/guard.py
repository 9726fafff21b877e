"""The last check before the wire: no goal outside its servo's calibrated limits, ever."""
from __future__ import annotations

from collections.abc import Mapping

from controller.bus.base import Bus
from controller.transmission.mapping import TendonMapping


class LimitViolation(RuntimeError):
    """A goal outside the calibrated limits reached the write path: a bug, never a user error."""


class LimitGuard:
    """Every goal within the calibrated [min, max] of its servo, checked as it is written."""

    def __init__(self, bus: Bus, mapping: TendonMapping) -> None:
        self.bus = bus
        self.limits = mapping.limits()

    def write_goals(self, goals: Mapping[int, int]) -> None:
        self.check(goals)
        self.bus.write_goals(goals)

    def check(self, goals: Mapping[int, int]) -> None:
        """LimitViolation if any goal is outside its servo's calibrated limits."""
        limits = self.limits
        for sid, goal in goals.items():
            lo, hi = limits[sid]
            if not lo <= goal <= hi:
                raise LimitViolation(f"goal {goal} for servo {sid} is outside its calibrated limits {lo}..{hi}")
