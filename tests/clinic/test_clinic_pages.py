"""The clinic's pages in-process (no server): patients, profiles, programs, what is due, history, reports."""
from __future__ import annotations

import datetime as _dt

import pytest
from clinic_helpers import SHORT, csrf_of, make_app, profile, synthetic_log

from controller.clinic import programs
from controller.clinic.forms import ItemForm
from controller.clinic.importer import import_log


@pytest.fixture
def app(tmp_path):
    client, cfg = make_app(tmp_path)
    yield client, cfg
    client.close()
    cfg.db.close()


def post(client, path, fields, files=None):
    page = client.get(path if not path.endswith(("/plan", "/start", "/archive")) else "/")
    data = {"csrf": csrf_of(page.text), **fields}
    return client.post(path, data=data, files=files)


def new_patient(client, code="p-100", name="Ada Example", text=None):
    return post(client, "/patients/new", {"code": code, "name": name, "notes": "left hand",
                                          "profile": text if text is not None else profile("CODE")})


def add_script(client, text=SHORT):
    return post(client, "/scripts", {"script": text})


def test_a_patient_is_created_with_a_profile_and_shown_by_number_not_name(app):
    client, cfg = app
    r = new_patient(client)
    assert r.status_code == 303, r.text
    where = r.headers["location"]
    assert where.startswith("/patients/") and "Ada" not in where
    page = client.get(where)
    assert page.status_code == 200 and "Ada Example" in page.text and "p-100" in page.text
    assert cfg.db.one("SELECT yaml FROM profiles")["yaml"].startswith("patient: p-100\n")
    listing = client.get("/patients").text
    assert "Ada Example" in listing
    hrefs = [h for h in listing.split('href="')[1:]]
    assert not any("Ada" in h.split('"')[0] for h in hrefs)


def test_editing_archiving_and_a_new_profile_version(app):
    client, cfg = app
    pid = int(new_patient(client).headers["location"].rsplit("/", 1)[1])
    assert post(client, f"/patients/{pid}/edit", {"name": "Ada B.", "notes": "week 3"}).status_code == 303
    assert cfg.db.one("SELECT name, notes FROM patients")["name"] == "Ada B."
    r = post(client, f"/patients/{pid}/profile", {"profile": profile("p-100", rom_max=70)})
    assert r.status_code == 303
    assert cfg.db.value("SELECT COUNT(*) AS n FROM profiles") == 2
    post(client, f"/patients/{pid}/archive", {"archived": "1"})
    assert "p-100" not in client.get("/patients").text and "p-100" in client.get("/patients?archived=1").text
    actions = [r["action"] for r in cfg.db.query("SELECT action FROM audit ORDER BY id")]
    assert actions == ["patient.create", "patient.edit", "profile.edit", "patient.archive"]


def test_a_program_says_what_is_due_today_and_adherence(app):
    client, cfg = app
    pid = int(new_patient(client).headers["location"].rsplit("/", 1)[1])
    assert add_script(client).status_code == 303
    sid = cfg.db.value("SELECT id FROM scripts")
    today = _dt.date.today()
    start = today - _dt.timedelta(days=7)            # week 2 today
    r = post(client, f"/patients/{pid}/program", {"title": "Flexor repair", "start_day": start.isoformat(), "weeks": "6",
                                                  "notes": "", "script_id_0": str(sid), "per_week_0": "7",
                                                  "from_week_0": "1", "to_week_0": "6"})
    assert r.status_code == 303, r.text
    due = programs.due_today(cfg.db, pid)
    assert [(d.script, d.per_week, d.done_this_week, d.due_today) for d in due] == [("short", 7, 0, 1)]
    assert "p-100" in client.get("/").text and "short" in client.get("/").text
    # one session done today (imported from its log): nothing due today any more, adherence counts it
    synthetic_log(cfg.runs.logs / "x.jsonl", "p-100", reps=2, script="short",
                  started=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")) if cfg.runs.logs.mkdir(parents=True) is None else None
    import_log(cfg.db, cfg.runs.logs / "x.jsonl")
    assert [d.due_today for d in programs.due_today(cfg.db, pid)] == [0]
    adherence = programs.adherence(cfg.db, programs.active_program(cfg.db, pid))
    assert adherence.done == 1 and adherence.prescribed == pytest.approx(7 + 7 * 1 / 7)
    assert "Flexor repair" in client.get(f"/patients/{pid}").text


def test_progression_weeks_decide_which_script_is_due(app, tmp_path):
    client, cfg = app
    pid = int(new_patient(client).headers["location"].rsplit("/", 1)[1])
    add_script(client)
    add_script(client, SHORT.replace("name: short", "name: later"))
    first, later = [r["id"] for r in cfg.db.query("SELECT id FROM scripts ORDER BY id")]
    today = _dt.date.today()
    programs.save_program(cfg.db, pid, "stages", today.isoformat(), 4, "",
                          [ItemForm(first, 3, 1, 2), ItemForm(later, 5, 3, 4)], "t")
    assert [d.script for d in programs.due_today(cfg.db, pid, today)] == ["short"]
    assert [d.script for d in programs.due_today(cfg.db, pid, today + _dt.timedelta(days=15))] == ["later"]
    assert programs.due_today(cfg.db, pid, today + _dt.timedelta(days=29)) == []       # the program is over


def test_history_session_page_notes_and_reports(app):
    client, cfg = app
    pid = int(new_patient(client).headers["location"].rsplit("/", 1)[1])
    cfg.runs.logs.mkdir(parents=True)
    for day, hi in (("2026-01-05", 50.0), ("2026-01-07", 55.0), ("2026-01-09", 61.0)):
        import_log(cfg.db, synthetic_log(cfg.runs.logs / f"{day}.jsonl", "p-100", reps=3, started=f"{day}T09:00:00+00:00",
                                         rom_hi=hi, reversals=1))
    page = client.get(f"/patients/{pid}/history").text
    assert page.count("<svg") >= 2 and "index: mcp 60° (+11°)" in page      # the ROM chart's title: last, change
    sid = cfg.db.value("SELECT id FROM sessions ORDER BY started DESC LIMIT 1")
    r = post(client, f"/sessions/{sid}", {"pain": "4", "comment": "mild ache at the end"})
    assert r.status_code == 303
    assert cfg.db.one("SELECT pain, comment FROM sessions WHERE id = ?", (sid,)) == {"pain": 4, "comment": "mild ache at the end"}
    report = client.get(f"/sessions/{sid}/report").text
    assert "mild ache at the end" in report and "index.pip" in report and "Reversals" in report
    pdf = client.get(f"/sessions/{sid}/report.pdf")
    assert pdf.status_code == 200 and pdf.headers["content-type"] == "application/pdf" and pdf.content.startswith(b"%PDF")
    period = client.get(f"/patients/{pid}/report?since=2026-01-06&until=2026-01-31")
    assert period.status_code == 200 and "2 sessions" in period.text
    ppdf = client.get(f"/patients/{pid}/report.pdf?since=2026-01-01&until=2026-01-31")
    assert ppdf.status_code == 200 and ppdf.content.startswith(b"%PDF") and len(ppdf.content) > 2000


def test_the_plan_is_shown_as_session_check_prints_it(app):
    client, cfg = app
    pid = int(new_patient(client).headers["location"].rsplit("/", 1)[1])
    add_script(client)
    sid = cfg.db.value("SELECT id FROM scripts")
    page = post(client, f"/patients/{pid}/plan", {"script_id": str(sid)})
    assert page.status_code == 200, page.text
    assert "session short for profile p-100: 6 reps in 2 blocks" in page.text
    assert "will be limited to 80°" in page.text
    assert str(cfg.runs.files) not in page.text          # the clinic's folders are not shown
