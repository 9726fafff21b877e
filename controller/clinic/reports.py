"""What a session report and a period report say, from the database and the session's own log.

A session report: the summary row, pain and comment, the notes per rep, and from the log (read
again: it is the source of truth) the reps per set and the ROM per joint per set as ``handctl
report`` counts them, and every reversal. A period report: a patient's sessions between two days,
the ROM trend, the reversals, pain scores, and adherence to the active program. Pages and PDFs
draw from the same objects.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field
from typing import Any

from controller.clinic import charts, history, programs
from controller.clinic.db import Database, Row
from controller.errors import UserError
from controller.rehab.events import EventKind, Reversal
from controller.rehab.log import read_log
from controller.rehab.report import Summary, summarize


@dataclass
class SessionReport:
    session: Row
    patient: Row
    rom: dict[str, tuple[float, float]]
    notes: list[Row]
    summary: Summary | None = None
    reversals: list[Reversal] = field(default_factory=list)
    problem: str = ""                      # why the log could not be read (moved, edited)

    def set_rows(self) -> list[dict[str, Any]]:
        """Per set: planned, completed, reversals and the mean highest angle per joint."""
        rows: list[dict[str, Any]] = []
        if self.summary is None:
            return rows
        for s in self.summary.sets:
            means = {j: sum(v) / len(v) for j, v in s.achieved.items() if v}
            rows.append({"block": f"{s.block + 1} {s.block_name}", "set": s.set, "planned": s.planned,
                         "completed": s.completed, "reversals": s.reversals, "rom": means})
        return rows


def session_report(db: Database, session_id: int, shown: Any = str) -> SessionReport:
    row = history.session(db, session_id)
    patient = db.one("SELECT * FROM patients WHERE id = ?", (row["patient_id"],))
    assert patient is not None
    out = SessionReport(row, patient, history.session_rom(db, session_id), history.rep_notes(db, session_id))
    try:
        log = read_log(row["log_path"])
        out.summary = summarize(log)
        out.reversals = log.of(EventKind.REVERSAL, Reversal)
    except UserError as err:
        out.problem = shown(str(err))
    return out


@dataclass
class PeriodReport:
    patient: Row
    since: str
    until: str
    history: history.History
    rom_charts: list[charts.Chart]
    reversal_chart: charts.Chart | None
    pain_chart: charts.Chart | None
    adherence: programs.Adherence | None
    program: Row | None

    @property
    def totals(self) -> dict[str, Any]:
        s = self.history.sessions
        return {"sessions": len(s), "reps": sum(int(r["reps_done"]) for r in s),
                "reversals": sum(int(r["reversals"]) for r in s),
                "minutes": round(sum(float(r["session_s"]) for r in s) / 60, 1)}

    def first_last(self) -> list[tuple[str, float, float]]:
        """Per joint: the highest angle of the first and of the last session that reached it."""
        out = []
        for joint, pts in history.trend(self.history).items():
            out.append((joint, pts[0][2], pts[-1][2]))
        order = self.history.joints()
        return sorted(out, key=lambda t: order.index(t[0]) if t[0] in order else len(order))


def period_report(db: Database, patient_id: int, since: str | None = None, until: str | None = None) -> PeriodReport:
    h = history.history(db, patient_id, since, until)
    n = len(h.sessions)
    rom = charts.rom_charts(history.trend(h), n)
    reversals = charts.bar_chart([float(s["reversals"]) for s in h.sessions], "reversals per session") if n else None
    pains = [float(s["pain"]) for s in h.sessions if s["pain"] is not None]
    pain = charts.bar_chart(pains, "pain per session (0-10, where scored)", colour="#8a2be2") if pains else None
    program = programs.active_program(db, patient_id)
    adherence = programs.adherence(db, program) if program is not None else None
    first = h.sessions[0]["day"] if h.sessions else (since or _dt.date.today().isoformat())
    last = h.sessions[-1]["day"] if h.sessions else (until or _dt.date.today().isoformat())
    return PeriodReport(h.patient, since or first, until or last, h, rom, reversals, pain, adherence, program)


def adherence_chart(adherence: programs.Adherence) -> charts.Chart:
    return charts.bar_chart([float(w.done) for w in adherence.weeks], "sessions done per week (bar: prescribed)",
                            colour="#2a9d3c", targets=[w.prescribed for w in adherence.weeks],
                            xlabel=f"weeks 1 to {len(adherence.weeks)}")
