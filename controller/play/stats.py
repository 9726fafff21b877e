"""The stats JSON of a run (docs/design.md §4), computed from its timings and counters."""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from controller.play.loop_config import LoopConfig
from controller.play.run_state import RunCounters, RunState, TickTimes
from controller.play.safety import SafetyPolicy


def percentiles(values: Sequence[float], scale: float = 1e6) -> dict[str, float]:
    """p50, p99, max and mean of ``values`` × ``scale``, rounded to 0.1 (nearest-rank percentiles)."""
    if len(values) == 0:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0, "mean": 0.0}
    ordered = sorted(values)
    n = len(ordered)

    def pick(q: float) -> float:
        return ordered[min(n - 1, max(0, math.ceil(q * n) - 1))] * scale

    return {"p50": round(pick(0.50), 1), "p99": round(pick(0.99), 1), "max": round(ordered[-1] * scale, 1),
            "mean": round(sum(ordered) / n * scale, 1)}


def run_stats(config: LoopConfig, times: TickTimes, counts: RunCounters, state: RunState, *,
              skipped: int, end_slot: int, slew_limited: int, safety: SafetyPolicy,
              notes: Sequence[str]) -> dict[str, Any]:
    """The stats JSON; ``skipped``: slots the schedule skipped, ``end_slot``: its last slot."""
    starts = times.starts
    n = len(starts)
    period = config.period_s
    intervals = [starts[i] - starts[i - 1] for i in range(1, n)]
    late = times.lateness
    errors = [abs(late[i] - late[i - 1]) for i in range(1, n)]
    elapsed = starts[-1] - starts[0] if n > 1 else 0.0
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
        "period_us": percentiles(intervals),
        "period_error_us": percentiles(errors),
        "lateness_us": percentiles([max(0.0, x) for x in late]),
        "tick_work_us": percentiles(times.work),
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
