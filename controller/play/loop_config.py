"""How a run of the realtime loop is set up (``LoopConfig``) and what it reports (``LoopResult``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from controller.bus.base import StateField
from controller.play.end_reason import Ending

EXIT_CODES = {e.value: e.exit_code for e in Ending}   # stop_reason -> exit code (controller/play/end_reason.py)


@dataclass
class LoopConfig:
    rate_hz: float = 100.0
    feedback_every: int = 1          # sync-read on every k-th tick
    spin_s: float = 0.0002           # busy-wait this last part before each deadline
    late_tolerance_s: float | None = None   # a tick starting later counts as missed (default: min(period/4, 0.5 ms))
    retry_margin_s: float = 0.0003   # stop retrying a failed transaction this long before the next deadline
    rt: bool = False                 # ask for SCHED_FIFO + CPU pinning
    rt_priority: int = 10
    cpu: int | None = None           # CPU to pin to with rt (default: the last one)
    handle_signals: bool = True      # SIGINT/SIGTERM/SIGHUP/SIGQUIT → ramp to rest (main thread only)
    startup_timeout_s: float = 1.0   # the first read of present positions must succeed within this
    prepare_ahead: bool = True       # build the next command and its packet ahead of its deadline (play/ahead.py)
    # what each feedback read asks for: position for the estimate and tracking, load and temperature
    # for the safety policy (error bits come with every status reply); None = everything the model has
    read_fields: tuple[StateField, ...] | None = (StateField.POSITION, StateField.LOAD, StateField.TEMPERATURE)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError("rate_hz must be > 0")
        if self.feedback_every < 1:
            raise ValueError("feedback_every must be >= 1")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def tolerance_s(self) -> float:
        if self.late_tolerance_s is not None:
            return self.late_tolerance_s
        return min(self.period_s / 4.0, 0.0005)


@dataclass
class LoopResult:
    stop_reason: str                     # an Ending's value: finished | stopped | interrupted | … | fault
    stats: dict[str, Any]
    fault: str | None = None
    fault_servo: int | None = None
    exit_action: str = ""                # what was done at the end: torque_off | hold | torque_off failed: ...
    final_command_deg: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.stop_reason, 1)
