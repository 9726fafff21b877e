"""Reports as PDF files (fpdf2, the ``[clinic]`` extra): the page's tables and the same SVG charts.

A Unicode font is used when the system has DejaVu Sans (Debian's fonts-dejavu-core); otherwise the
PDF's built-in Helvetica, with characters outside Latin-1 written as ``?``.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from controller.clinic.reports import PeriodReport, SessionReport, adherence_chart

FONT_FILES = (Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"),)


class _Doc:
    def __init__(self, title: str) -> None:
        from fpdf import FPDF

        self.pdf = FPDF(format="A4")
        self.pdf.set_title(title)
        self.pdf.set_creator("handctl clinic")
        self.pdf.set_auto_page_break(True, margin=15)
        self.pdf.add_page()
        self.unicode = False
        for font in FONT_FILES:
            if font.is_file():
                self.pdf.add_font("body", fname=str(font))
                self.unicode = True
                break
        self.family = "body" if self.unicode else "Helvetica"
        self.heading(title, 16)

    def text(self, value: Any) -> str:
        s = str(value)
        return s if self.unicode else s.encode("latin-1", "replace").decode("latin-1")

    def heading(self, text: str, size: int = 13) -> None:
        self.pdf.set_font(self.family, size=size)
        self.pdf.multi_cell(0, size * 0.55, self.text(text), new_x="LMARGIN", new_y="NEXT")
        self.pdf.ln(1.5)
        self.pdf.set_font(self.family, size=10)

    def line(self, text: str) -> None:
        self.pdf.set_font(self.family, size=10)
        self.pdf.multi_cell(0, 5, self.text(text), new_x="LMARGIN", new_y="NEXT")

    def table(self, header: list[str], rows: list[list[Any]]) -> None:
        if not rows:
            return
        from fpdf.fonts import FontFace

        self.pdf.set_font(self.family, size=8.5)
        heading = FontFace(emphasis=None, fill_color=(228, 233, 240))   # no bold face is loaded
        with self.pdf.table(first_row_as_headings=True, line_height=4.6, headings_style=heading) as table:
            for values in [header, *rows]:
                row = table.row()
                for v in values:
                    row.cell(self.text(v))
        self.pdf.ln(3)

    def chart(self, svg: str) -> None:
        self.pdf.image(io.BytesIO(svg.encode("utf-8")), w=150)
        self.pdf.ln(2)

    def bytes(self) -> bytes:
        return bytes(self.pdf.output())


def session_pdf(r: SessionReport) -> bytes:
    s = r.session
    doc = _Doc(f"Session report: {s['script']} - patient {r.patient['code']}")
    doc.line(f"Started {s['started']}; ended: {s['ending']}; reps {s['reps_done']} of {s['planned_reps']}; "
             f"reversals {s['reversals']}; pauses {s['pauses']}; session time {float(s['session_s']) / 60:.1f} min")
    doc.line(f"Pain: {s['pain'] if s['pain'] is not None else 'not scored'}")
    if s["comment"]:
        doc.line(f"Comment: {s['comment']}")
    if r.problem:
        doc.line(f"The log could not be read: {r.problem}")
    doc.heading("ROM reached per joint (degrees)")
    doc.table(["joint", "lowest", "highest"], [[j, f"{lo:.1f}", f"{hi:.1f}"] for j, (lo, hi) in r.rom.items()])
    sets = r.set_rows()
    if sets:
        doc.heading("Reps per set")
        doc.table(["block", "set", "planned", "completed", "reversals"],
                  [[x["block"], x["set"], x["planned"], x["completed"], x["reversals"]] for x in sets])
    if r.reversals:
        doc.heading("Reversals")
        doc.table(["time s", "joint", "angle", "load", "threshold", "in a row"],
                  [[e.get("session_s"), e.get("joint"), e.get("angle_deg"), e.get("load"), e.get("threshold"),
                    e.get("in_a_row")] for e in r.reversals])
    if r.notes:
        doc.heading("Notes per rep")
        doc.table(["rep", "pain", "comment", "by"],
                  [[n["rep_index"] + 1, "" if n["pain"] is None else n["pain"], n["comment"], n["author"]] for n in r.notes])
    return doc.bytes()


def period_pdf(r: PeriodReport) -> bytes:
    doc = _Doc(f"Progress report: patient {r.patient['code']}, {r.since} to {r.until}")
    t = r.totals
    doc.line(f"{t['sessions']} sessions, {t['reps']} reps, {t['minutes']} minutes, {t['reversals']} reversals")
    if r.adherence is not None and r.program is not None:
        frac = r.adherence.fraction
        doc.line(f"Program {r.program['title']}: adherence "
                 + (f"{frac * 100:.0f}% ({r.adherence.done} of {r.adherence.prescribed:.1f} sessions)" if frac is not None
                    else "nothing prescribed yet"))
    first_last = r.first_last()
    if first_last:
        doc.heading("ROM: highest angle, first and last session (degrees)")
        doc.table(["joint", "first", "last", "change"], [[j, f"{a:.1f}", f"{b:.1f}", f"{b - a:+.1f}"] for j, a, b in first_last])
    for chart in r.rom_charts:
        doc.chart(chart.svg)
    if r.reversal_chart is not None:
        doc.chart(r.reversal_chart.svg)
    if r.pain_chart is not None:
        doc.chart(r.pain_chart.svg)
    if r.adherence is not None and r.adherence.weeks:
        doc.chart(adherence_chart(r.adherence).svg)
    doc.heading("Sessions")
    doc.table(["day", "script", "reps", "ending", "reversals", "pain"],
              [[s["day"], s["script"], f"{s['reps_done']}/{s['planned_reps']}", s["ending"], s["reversals"],
                "" if s["pain"] is None else s["pain"]] for s in r.history.sessions])
    return doc.bytes()
