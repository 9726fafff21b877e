"""`--trace FILE.csv`: what the hand and servos actually did, sampled at 100 Hz of simulated time.

Columns: `t` (s), `<joint>.deg` for every joint of the simulated hand (when there is one), then per
servo `servo<ID>.present` (ticks, as Present Position reports them) and `servo<ID>.load` (signed fraction of stall torque).
"""
from __future__ import annotations

import csv
from typing import TYPE_CHECKING

from firmware_sim.yamlfile import SimConfigError

if TYPE_CHECKING:
    from firmware_sim.bus import SimBus

PERIOD_S = 0.01


class TraceWriter:
    def __init__(self, path: str, bus: SimBus) -> None:
        try:
            self._fh = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise SimConfigError(f"--trace {path}: cannot write: {exc.strerror}") from None
        self._csv = csv.writer(self._fh)
        self.bus = bus
        self.joints = list(bus.hand.joints) if bus.hand is not None else []
        header = ["t"] + [f"{j}.deg" for j in self.joints]
        for s in bus.servos:
            header += [f"servo{s.id}.present", f"servo{s.id}.load"]
        self._csv.writerow(header)
        self.next_t = 0.0
        self._rows = 0
        bus.observers.append(self.on_step)

    def on_step(self, now: float) -> None:
        if now + 1e-9 < self.next_t:
            return
        self.next_t = (int(now / PERIOD_S + 1e-6) + 1) * PERIOD_S
        row: list[str] = [f"{now:.4f}"]
        hand = self.bus.hand
        if self.joints and hand is not None:
            angles = hand.joint_angles_deg()
            row += [f"{angles[j]:.3f}" for j in self.joints]
        for s in self.bus.servos:
            row += [str(s.present_ticks()), f"{s.torque_nm / s.stall_nm:.4f}"]
        self._csv.writerow(row)
        self._rows += 1
        if self._rows % 100 == 0:
            self._fh.flush()             # about once a second of simulated time

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
