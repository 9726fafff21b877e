"""The stats JSON of a run (docs/design.md §4), computed from its timings (bounded histograms,
play/quantiles.py) and counters."""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from controller.play.loop_config import LoopConfig
from controller.play.run_state import RunCounters, RunState, TickTimes
from controller.play.safety import SafetyPolicy


def run_stats(config: LoopConfig, times: TickTimes, counts: RunCounters, state: RunState, *,
              skipped: int, end_slot: int, slew_limited: int, safety: SafetyPolicy,
              notes: Sequence[str]) -> dict[str, Any]:
    """The stats JSON; ``skipped``: slots the schedule skipped, ``end_slot``: its last slot."""
    times.fold()
    n = times.ticks
    period = config.period_s
    elapsed = times.last_start - times.first_start if n > 1 else 0.0
    achieved = (n - 1) / elapsed if elapsed > 0 else 0.0
    missed = times.missed + skipped
    scheduled = n + skipped
    fault = state.fault
    return {
        "target_hz": config.rate_hz,
        "achieved_hz": round(achieved, 3),
        "ticks": n,
        "missed_deadlines": missed,
        "deadlines_met_fraction": round(1.0 - missed / scheduled, 6) if scheduled else 1.0,
        "skipped_ticks": skipped,
        "period_us": times.period.summary(),
        "period_error_us": times.period_error.summary(),
        "lateness_us": times.lateness.summary(),
        "tick_work_us": times.work.summary(),
        "bus_errors": counts.bus_errors,
        "bus_retries": counts.bus_retries,
        "failed_ticks": counts.failed_ticks,
        "lost_replies": counts.lost_replies,
        "retried_reads": counts.retried_reads,
        "recovered_replies": counts.recovered_replies,
        "partial_reads": counts.partial_reads,
        "feedback_every": config.feedback_every,
        "feedback_reads": counts.feedback_reads,
        "clamped_goals": counts.clamped_goals,
        "slew_limited_ticks": slew_limited,
        "backoff_events": safety.backoff_events,
        "reboots": counts.reboots,
        "worst_load": round(safety.worst_load, 4),
        "worst_temperature_c": safety.worst_temperature_c if math.isfinite(safety.worst_temperature_c) else None,
        "duration_s": round(elapsed, 6),
        "period_target_us": round(period * 1e6, 3),
        "stop_ramp_s": (round((end_slot - state.stop_slot) * period, 6)
                        if state.stop_slot is not None else None),   # schedule time from stop to the end
        "stop_reason": state.stop_reason,
        "fault": fault.reason if fault is not None else None,
        "fault_servo": fault.servo_id if fault is not None else None,
        "exit_action": state.exit_action,
        "notes": list(notes),
    }


def lossy_line_note(counts: RunCounters, notes: list[str]) -> None:
    """One note for the end of a run that lost replies: how many, and how many a retry got back."""
    c = counts
    if c.lost_replies and not any(n.startswith("lossy line:") for n in notes):
        notes.append(f"lossy line: {c.lost_replies} servo replies lost in {c.feedback_reads} feedback reads, "
                     f"{c.retried_reads} reads retried ({c.recovered_replies} replies recovered), "
                     f"{c.partial_reads} ticks on partial feedback")
