"""Programs: a patient's prescription, what is due today, and how well it has been kept.

A program runs from a start day for a number of weeks. Each item prescribes a script a number of
times per week, in a range of the program's weeks: the progression (weeks 1-2 CPM only, weeks 3-6
tendon gliding and isolation, ...). A session counts for an item when its script has the item's
name and it ended ``completed`` or on its ``timer``; a session cut short counts as partial.

Due today: the week's remaining sessions spread over its remaining days (at least one a day until
the week's number is met). Adherence: sessions done / sessions prescribed up to today (the current
week pro rata), per week and in all, each item-week counted at most its prescribed number.
"""
from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field

from controller.clinic.db import Database, Row
from controller.clinic.forms import ItemForm
from controller.clinic.users import now_iso, record
from controller.errors import UserError

DONE_ENDINGS = ("completed", "timer")
MAX_WEEKS = 104
MAX_PER_WEEK = 28


@dataclass(frozen=True)
class Due:
    item_id: int
    script_id: int
    script: str
    per_week: int
    done_this_week: int
    due_today: int


@dataclass
class WeekAdherence:
    week: int
    first_day: str
    prescribed: float
    done: int
    partial: int


@dataclass
class Adherence:
    weeks: list[WeekAdherence] = field(default_factory=list)

    @property
    def prescribed(self) -> float:
        return sum(w.prescribed for w in self.weeks)

    @property
    def done(self) -> int:
        return sum(w.done for w in self.weeks)

    @property
    def fraction(self) -> float | None:
        return self.done / self.prescribed if self.prescribed > 0 else None


def save_program(db: Database, pid: int, title: str, start_day: str, weeks: int, notes: str,
                 items: list[ItemForm], who: str) -> int:
    """A new active program for the patient (the previous one is kept, inactive), in one transaction."""
    if not items:
        raise UserError("a program prescribes at least one script")
    for item in items:
        if not 1 <= item.from_week <= item.to_week <= weeks:
            raise UserError(f"weeks {item.from_week}-{item.to_week} are outside the program's {weeks} weeks")
    with db.transaction():
        for item in items:
            if db.one("SELECT id FROM scripts WHERE id = ? AND archived = 0", (item.script_id,)) is None:
                raise UserError("a prescribed script is not in the library")
        db.execute("UPDATE programs SET active = 0 WHERE patient_id = ? AND active = 1", (pid,))
        prog = db.insert("INSERT INTO programs (patient_id, title, start_day, weeks, notes, active, created) "
                         "VALUES (?, ?, ?, ?, ?, 1, ?)", (pid, title, start_day, weeks, notes, now_iso()))
        db.many("INSERT INTO program_items (program_id, script_id, per_week, from_week, to_week, position) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                [(prog, i.script_id, i.per_week, i.from_week, i.to_week, n) for n, i in enumerate(items)])
        record(db, who, "program.save", f"patient {pid}", f"program {prog}")
    return prog


def active_program(db: Database, pid: int) -> Row | None:
    return db.one("SELECT * FROM programs WHERE patient_id = ? AND active = 1 ORDER BY id DESC LIMIT 1", (pid,))


def items(db: Database, program_id: int) -> list[Row]:
    return db.query("SELECT i.id, i.script_id, i.per_week, i.from_week, i.to_week, s.name AS script FROM program_items i "
                    "JOIN scripts s ON s.id = i.script_id WHERE i.program_id = ? ORDER BY i.position, i.id", (program_id,))


def _week_of(program: Row, day: _dt.date) -> int | None:
    start = _dt.date.fromisoformat(program["start_day"])
    if day < start:
        return None
    week = (day - start).days // 7 + 1
    return week if week <= int(program["weeks"]) else None


def _counts(db: Database, pid: int, first: str, last: str) -> dict[tuple[str, str], tuple[int, int]]:
    """(script, day) -> (done, partial) for the patient's sessions between two days."""
    rows = db.query("SELECT script, day, ending FROM sessions WHERE patient_id = ? AND day >= ? AND day <= ?",
                    (pid, first, last))
    out: dict[tuple[str, str], tuple[int, int]] = {}
    for r in rows:
        done, partial = out.get((r["script"], r["day"]), (0, 0))
        if r["ending"] in DONE_ENDINGS:
            done += 1
        else:
            partial += 1
        out[(r["script"], r["day"])] = (done, partial)
    return out


def due_today(db: Database, pid: int, today: _dt.date | None = None) -> list[Due]:
    today = today or _dt.date.today()
    program = active_program(db, pid)
    if program is None:
        return []
    week = _week_of(program, today)
    if week is None:
        return []
    start = _dt.date.fromisoformat(program["start_day"]) + _dt.timedelta(days=7 * (week - 1))
    counts = _counts(db, pid, start.isoformat(), today.isoformat())
    days_left = 7 - (today - start).days
    out = []
    for item in items(db, int(program["id"])):
        if not item["from_week"] <= week <= item["to_week"]:
            continue
        name = item["script"]
        done_today = counts.get((name, today.isoformat()), (0, 0))[0]
        done_week = sum(d for (s, _day), (d, _p) in counts.items() if s == name)
        before = done_week - done_today
        target = math.ceil(max(0, item["per_week"] - before) / days_left)
        out.append(Due(int(item["id"]), int(item["script_id"]), name, int(item["per_week"]), done_week,
                       max(0, target - done_today)))
    return out


def adherence(db: Database, program: Row, today: _dt.date | None = None) -> Adherence:
    today = today or _dt.date.today()
    start = _dt.date.fromisoformat(program["start_day"])
    out = Adherence()
    if today < start:
        return out
    last = min(today, start + _dt.timedelta(days=7 * int(program["weeks"]) - 1))
    counts = _counts(db, int(program["patient_id"]), start.isoformat(), last.isoformat())
    prescribed_items = items(db, int(program["id"]))
    for week in range(1, (last - start).days // 7 + 2):
        first = start + _dt.timedelta(days=7 * (week - 1))
        elapsed = min(7, (last - first).days + 1)
        days = {(first + _dt.timedelta(days=d)).isoformat() for d in range(elapsed)}
        row = WeekAdherence(week, first.isoformat(), 0.0, 0, 0)
        for item in prescribed_items:
            if not item["from_week"] <= week <= item["to_week"]:
                continue
            row.prescribed += item["per_week"] * elapsed / 7
            done = sum(c[0] for (s, d), c in counts.items() if s == item["script"] and d in days)
            row.done += min(done, int(item["per_week"]))
            row.partial += sum(c[1] for (s, d), c in counts.items() if s == item["script"] and d in days)
        out.weeks.append(row)
    return out
