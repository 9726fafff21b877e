"""The clinic's pages: one handler per page or form, each a plain function run off the event loop.

Every handler gets the request, who is asking and the form (for a POST, CSRF already checked). A
form with a problem is shown again with what was typed and one message, and nothing is saved; a
form that passes is saved in one transaction and answered with a redirect (so a reload never sends
it twice). Pages name patients by their number in the database only; a patient's name appears in
the page, never in a URL.
"""
from __future__ import annotations

import asyncio
import datetime as _dt
import json
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, RedirectResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from controller.clinic import forms, history, programs, records, reports, users
from controller.clinic.charts import bar_chart, rom_charts
from controller.clinic.web import (
    BROWSER_COOKIE,
    LOGIN_COOKIE,
    BodyLimit,
    ClinicConfig,
    Forbidden,
    HostCheck,
    Who,
    browser_csrf,
    check_csrf,
    check_origin,
    form_message,
    log_error,
    set_security_headers,
    who,
)
from controller.errors import UserError

HERE = Path(__file__).resolve().parent
STREAM_HZ = 20.0
HISTORY_TABLE_ROWS = 20
Handler = Callable[[Request, Who, Any], Response]


def build_app(cfg: ClinicConfig) -> Starlette:
    """The Starlette app of the clinic described by ``cfg``."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(HERE / "templates")), autoescape=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["clock"] = lambda s: f"{int(float(s) // 60)}:{int(float(s) % 60):02d}"
    env.filters["deg"] = lambda v: f"{float(v):.1f}°"

    def render(person: Who | None, name: str, status: int = 200, **ctx: Any) -> HTMLResponse:
        ctx.setdefault("message", "")
        busy = cfg.runs.busy()
        body = env.get_template(name).render(person=person, csrf=person.csrf if person else "", busy=busy,
                                             users_on=users.count_users(cfg.db) > 0, **ctx)
        return HTMLResponse(body, status_code=status)

    def error_page(status: int, message: str, person: Who | None = None) -> HTMLResponse:
        return render(person, "error.html", status=status, title="Not possible", error=message)

    async def limit_page(status: int, message: str) -> Response:
        response = error_page(status, message)
        set_security_headers(response)
        return response

    def call(fn: Handler, request: Request, form: Any, open_page: bool) -> Response:
        person = who(cfg, request)
        new_browser = None
        if person is None and cfg.loopback and users.count_users(cfg.db) == 0 and request.method == "GET":
            new_browser = secrets.token_urlsafe(32)
            person = Who("local", browser_csrf(cfg, new_browser))
        if person is None and open_page:
            browser = request.cookies.get(BROWSER_COOKIE) or secrets.token_urlsafe(32)
            person = Who("", browser_csrf(cfg, browser))
            if BROWSER_COOKIE not in request.cookies:
                new_browser = browser
        if person is None:
            if request.method == "GET":
                return RedirectResponse("/login", status_code=303)
            raise Forbidden(403, "log in first")
        if form is not None:
            check_csrf(cfg, request, person, form)
        try:
            response = fn(request, person, form)
        except Forbidden:
            raise
        except UserError as err:
            response = error_page(400, form_message(err), person)
        if new_browser is not None:
            response.set_cookie(BROWSER_COOKIE, new_browser, httponly=True, samesite="strict", secure=cfg.secure_cookies)
        return response

    def page(fn: Handler, open_page: bool = False) -> Callable[[Request], Any]:
        async def endpoint(request: Request) -> Response:
            try:
                form = None
                if request.method == "POST":
                    check_origin(cfg, request)
                    form = await request.form(max_files=2, max_fields=400, max_part_size=cfg.max_body)
                response = await run_in_threadpool(call, fn, request, form, open_page)
            except Forbidden as err:
                response = error_page(err.status, err.message)
            except Exception as err:       # a bug: a general page, the kind and place on stderr
                response = error_page(500, f"something went wrong on the server (reference {log_error(err)}); "
                                           f"nothing was saved half-way")
            set_security_headers(response)
            return response
        return endpoint

    def pid_of(request: Request) -> int:
        return int(request.path_params["pid"])

    # -- login --------------------------------------------------------------------------------
    def login_page(request: Request, person: Who, form: Any) -> Response:
        if form is None:
            return render(person, "login.html", title="Log in")
        row = users.authenticate(cfg.db, str(form.get("name", "")), str(form.get("password", "")))
        if row is None:
            return render(person, "login.html", status=400, title="Log in",
                          message="wrong name or password (or too many tries: wait a minute)")
        token, _login = users.open_login(cfg.db, row)
        response = RedirectResponse("/", status_code=303)
        response.set_cookie(LOGIN_COOKIE, token, max_age=int(users.LOGIN_MAX_S), httponly=True, samesite="strict",
                            secure=cfg.secure_cookies)
        return response

    def logout(request: Request, person: Who, form: Any) -> Response:
        if person.login is not None:
            users.close_login(cfg.db, person.login)
        response = RedirectResponse("/login", status_code=303)
        response.delete_cookie(LOGIN_COOKIE)
        return response

    # -- today and patients ----------------------------------------------------------------------
    def today(request: Request, person: Who, form: Any) -> Response:
        rows = []
        for p in records.patients(cfg.db):
            due = [d for d in programs.due_today(cfg.db, int(p["id"])) if d.due_today > 0]
            if due:
                rows.append((p, due))
        return render(person, "today.html", title="Today", due=rows, day=_dt.date.today().isoformat(),
                      running=cfg.runs.current)

    def patient_list(request: Request, person: Who, form: Any) -> Response:
        archived = request.query_params.get("archived") == "1"
        return render(person, "patients.html", title="Patients", patients=records.patients(cfg.db, archived),
                      archived=archived)

    def patient_new(request: Request, person: Who, form: Any) -> Response:
        values = {"code": "", "name": "", "notes": "", "profile": ""}
        if form is None:
            values["profile"] = records.PROFILE_TEMPLATE.format(code="CODE")
            return render(person, "patient_form.html", title="New patient", values=values, new=True)
        values = {k: str(form.get(k, "")) for k in values}
        try:
            code = forms.code(values["code"])
            values["profile"] = values["profile"].replace("patient: CODE", f"patient: {code}", 1)
            forms.profile_text(values["profile"], code, cfg.hand)
            pid = records.create_patient(cfg.db, code, forms.text(values["name"], "name", forms.MAX_NAME),
                                         forms.text(values["notes"], "notes"), values["profile"], person.name)
        except UserError as err:
            return render(person, "patient_form.html", status=400, title="New patient", values=values, new=True,
                          message=form_message(err), field=str(getattr(err, "field", "")), line=err.line)
        return RedirectResponse(f"/patients/{pid}", status_code=303)

    def patient_page(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        p = records.patient(cfg.db, pid)
        h = history.history(cfg.db, pid)
        program = programs.active_program(cfg.db, pid)
        adherence = programs.adherence(cfg.db, program) if program is not None else None
        charts = rom_charts(history.trend(h), len(h.sessions))
        rev = bar_chart([float(s["reversals"]) for s in h.sessions], "reversals per session") if h.sessions else None
        return render(person, "patient.html", title=f"Patient {p['code']}", p=p, profile=records.current_profile(cfg.db, pid),
                      program=program, items=programs.items(cfg.db, int(program["id"])) if program else [],
                      due=programs.due_today(cfg.db, pid), adherence=adherence,
                      adherence_chart=reports.adherence_chart(adherence) if adherence and adherence.weeks else None,
                      charts=charts, reversal_chart=rev, sessions=list(reversed(h.sessions))[:HISTORY_TABLE_ROWS],
                      total=len(h.sessions), scripts=records.scripts(cfg.db))

    def patient_edit(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        p = records.patient(cfg.db, pid)
        values = {"name": p["name"], "notes": p["notes"]}
        if form is None:
            return render(person, "patient_edit.html", title=f"Edit patient {p['code']}", p=p, values=values)
        values = {k: str(form.get(k, "")) for k in values}
        try:
            records.update_patient(cfg.db, pid, forms.text(values["name"], "name", forms.MAX_NAME),
                                   forms.text(values["notes"], "notes"), person.name)
        except UserError as err:
            return render(person, "patient_edit.html", status=400, title=f"Edit patient {p['code']}", p=p,
                          values=values, message=form_message(err))
        return RedirectResponse(f"/patients/{pid}", status_code=303)

    def patient_archive(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        records.set_archived(cfg.db, pid, str(form.get("archived", "1")) == "1", person.name)
        return RedirectResponse(f"/patients/{pid}", status_code=303)

    def profile_edit(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        p = records.patient(cfg.db, pid)
        current = records.current_profile(cfg.db, pid)
        text = str(current["yaml"]) if current else records.PROFILE_TEMPLATE.format(code=p["code"])
        if form is None:
            return render(person, "profile_form.html", title=f"Profile of {p['code']}", p=p, text=text, line=None)
        upload = form.get("upload")
        text = str(form.get("profile", ""))
        try:
            if isinstance(upload, UploadFile) and upload.filename:
                raw = upload.file.read(forms.MAX_FILE_BYTES + 1)
                if len(raw) > forms.MAX_FILE_BYTES:
                    raise forms.FormError("profile", f"the file is over {forms.MAX_FILE_BYTES // 1024} KiB; a profile "
                                                     f"is at most {forms.MAX_FILE_BYTES // 1024} KiB")
                text = raw.decode("utf-8", "replace")
            forms.profile_text(text, str(p["code"]), cfg.hand)
            records.save_profile(cfg.db, pid, text, person.name)
        except UserError as err:
            return render(person, "profile_form.html", status=400, title=f"Profile of {p['code']}", p=p, text=text,
                          message=form_message(err), line=err.line)
        return RedirectResponse(f"/patients/{pid}", status_code=303)

    def program_edit(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        p = records.patient(cfg.db, pid)
        library = records.scripts(cfg.db)
        current = programs.active_program(cfg.db, pid)
        rows = [{"script_id": str(i["script_id"]), "per_week": str(i["per_week"]), "from_week": str(i["from_week"]),
                 "to_week": str(i["to_week"])} for i in (programs.items(cfg.db, int(current["id"])) if current else [])]
        values = {"title": current["title"] if current else "Home program",
                  "start_day": current["start_day"] if current else _dt.date.today().isoformat(),
                  "weeks": str(current["weeks"]) if current else "6", "notes": current["notes"] if current else ""}
        blank = {"script_id": "", "per_week": "", "from_week": "", "to_week": ""}
        if form is None:
            return render(person, "program_form.html", title=f"Program of {p['code']}", p=p, values=values,
                          rows=[*rows, blank, blank], library=library)
        values = {k: str(form.get(k, "")) for k in values}
        rows = [{k: str(form.get(f"{k}_{n}", "")) for k in blank} for n in range(12) if f"script_id_{n}" in form]
        try:
            title = forms.text(values["title"], "title", forms.MAX_NAME) or "Program"
            start = forms.day(values["start_day"], "start_day")
            weeks = forms.integer(values["weeks"], "weeks", 1, programs.MAX_WEEKS, "weeks")
            items = []
            for n, row in enumerate(rows):
                if not row["script_id"]:
                    continue
                items.append(forms.ItemForm(
                    forms.integer(row["script_id"], f"script_id_{n}", 1, 10**9, "the script"),
                    forms.integer(row["per_week"] or "1", f"per_week_{n}", 1, programs.MAX_PER_WEEK, "times per week"),
                    forms.integer(row["from_week"] or "1", f"from_week_{n}", 1, weeks, "the first week"),
                    forms.integer(row["to_week"] or str(weeks), f"to_week_{n}", 1, weeks, "the last week")))
            programs.save_program(cfg.db, pid, title, start, weeks, forms.text(values["notes"], "notes"), items,
                                  person.name)
        except UserError as err:
            return render(person, "program_form.html", status=400, title=f"Program of {p['code']}", p=p, values=values,
                          rows=[*rows, blank], library=library, message=form_message(err))
        return RedirectResponse(f"/patients/{pid}", status_code=303)

    def patient_history(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        h = history.history(cfg.db, pid)
        charts = rom_charts(history.trend(h), len(h.sessions))
        rev = bar_chart([float(s["reversals"]) for s in h.sessions], "reversals per session") if h.sessions else None
        return render(person, "history.html", title=f"History of {h.patient['code']}", p=h.patient,
                      sessions=list(reversed(h.sessions)), charts=charts, reversal_chart=rev, joints=h.joints(), rom=h.rom)

    def period(request: Request) -> tuple[str | None, str | None]:
        since = request.query_params.get("since") or None
        until = request.query_params.get("until") or None
        return (forms.day(since, "since") if since else None, forms.day(until, "until") if until else None)

    def period_report(request: Request, person: Who, form: Any) -> Response:
        since, until = period(request)
        r = reports.period_report(cfg.db, pid_of(request), since, until)
        return render(person, "period_report.html", title=f"Progress report {r.patient['code']}", r=r,
                      adherence_chart=reports.adherence_chart(r.adherence) if r.adherence and r.adherence.weeks else None)

    def period_pdf(request: Request, person: Who, form: Any) -> Response:
        from controller.clinic.pdf import period_pdf as make

        since, until = period(request)
        r = reports.period_report(cfg.db, pid_of(request), since, until)
        return Response(make(r), media_type="application/pdf",
                        headers={"Content-Disposition": f'inline; filename="progress-{r.patient["id"]}.pdf"'})

    # -- sessions -------------------------------------------------------------------------------
    def plan(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        p = records.patient(cfg.db, pid)
        try:
            script_id = forms.integer(str(form.get("script_id", "")), "script_id", 1, 10**9, "the script")
            preview = cfg.runs.preview(pid, script_id)
        except UserError as err:
            return error_page(400, cfg.runs.shown(form_message(err)), person)
        return render(person, "plan.html", title=f"Plan for {p['code']}", p=p, preview=preview, script_id=script_id)

    def start(request: Request, person: Who, form: Any) -> Response:
        pid = pid_of(request)
        try:
            script_id = forms.integer(str(form.get("script_id", "")), "script_id", 1, 10**9, "the script")
            cfg.runs.start(pid, script_id, person.name)
        except UserError as err:
            return error_page(409, form_message(err), person)
        return RedirectResponse("/live", status_code=303)

    def live(request: Request, person: Who, form: Any) -> Response:
        run = cfg.runs.current
        return render(person, "live.html", title="Session", run=run,
                      patient=records.patient(cfg.db, run.patient_id) if run else None)

    def live_status(request: Request, person: Who, form: Any) -> Response:
        run = cfg.runs.current
        return JSONResponse(run.snapshot() if run is not None else {"version": 0, "status": {}, "ended": True})

    def control(request: Request, person: Who, form: Any) -> Response:
        action = str(form.get("action", ""))
        try:
            cfg.runs.control(action, person.name)
        except UserError as err:
            if request.headers.get("x-csrf-token"):
                return JSONResponse({"error": form_message(err)}, status_code=409)
            return error_page(409, form_message(err), person)
        if request.headers.get("x-csrf-token"):
            return JSONResponse({"ok": action})
        return RedirectResponse("/live", status_code=303)

    def rep_note(request: Request, person: Who, form: Any) -> Response:
        run = cfg.runs.current
        if run is None or run.session_id is None:
            return error_page(409, "no session is running", person)
        try:
            rep = str(form.get("rep_index", "")).strip()
            rep_index = (forms.integer(rep, "rep_index", 0, 10**6, "the rep") if rep
                         else int(run.status.get("rep_index", 0)))
            pain = forms.optional_pain(str(form.get("pain", "")))
            comment = forms.text(str(form.get("comment", "")), "comment")
            if pain is None and not comment:
                raise forms.FormError("pain", "give a pain score or a comment")
            with cfg.db.transaction():
                cfg.db.execute("INSERT INTO rep_notes (session_id, rep_index, pain, comment, created, author) "
                               "VALUES (?, ?, ?, ?, ?, ?)",
                               (run.session_id, rep_index, pain, comment, users.now_iso(), person.name))
                users.record(cfg.db, person.name, "rep.note", f"session {run.session_id}", f"rep {rep_index + 1}")
        except UserError as err:
            if request.headers.get("x-csrf-token"):
                return JSONResponse({"error": form_message(err)}, status_code=400)
            return error_page(400, form_message(err), person)
        if request.headers.get("x-csrf-token"):
            return JSONResponse({"ok": rep_index})
        return RedirectResponse("/live", status_code=303)

    def session_page(request: Request, person: Who, form: Any) -> Response:
        sid = int(request.path_params["sid"])
        r = reports.session_report(cfg.db, sid, cfg.runs.shown)
        values = {"pain": "" if r.session["pain"] is None else str(r.session["pain"]), "comment": r.session["comment"]}
        if form is not None:
            values = {"pain": str(form.get("pain", "")), "comment": str(form.get("comment", ""))}
            try:
                pain = forms.optional_pain(values["pain"])
                comment = forms.text(values["comment"], "comment")
                with cfg.db.transaction():
                    cfg.db.execute("UPDATE sessions SET pain = ?, comment = ? WHERE id = ?", (pain, comment, sid))
                    users.record(cfg.db, person.name, "session.notes", f"session {sid}")
            except UserError as err:
                return render(person, "session.html", status=400, title="Session", r=r, values=values,
                              message=form_message(err))
            return RedirectResponse(f"/sessions/{sid}", status_code=303)
        return render(person, "session.html", title="Session", r=r, values=values)

    def session_report(request: Request, person: Who, form: Any) -> Response:
        r = reports.session_report(cfg.db, int(request.path_params["sid"]), cfg.runs.shown)
        return render(person, "session_report.html", title="Session report", r=r)

    def session_pdf(request: Request, person: Who, form: Any) -> Response:
        from controller.clinic.pdf import session_pdf as make

        r = reports.session_report(cfg.db, int(request.path_params["sid"]), cfg.runs.shown)
        return Response(make(r), media_type="application/pdf",
                        headers={"Content-Disposition": f'inline; filename="session-{r.session["id"]}.pdf"'})

    # -- scripts and audit ----------------------------------------------------------------------
    def script_list(request: Request, person: Who, form: Any) -> Response:
        text = ""
        if form is not None:
            upload = form.get("upload")
            text = str(form.get("script", ""))
            try:
                if isinstance(upload, UploadFile) and upload.filename:
                    raw = upload.file.read(forms.MAX_FILE_BYTES + 1)
                    if len(raw) > forms.MAX_FILE_BYTES:
                        raise forms.FormError("script", f"the file is over {forms.MAX_FILE_BYTES // 1024} KiB; a session "
                                                        f"script is at most {forms.MAX_FILE_BYTES // 1024} KiB")
                    text = raw.decode("utf-8", "replace")
                script = forms.script_text(text, cfg.hand)
                records.add_script(cfg.db, text, script, person.name)
            except UserError as err:
                return render(person, "scripts.html", status=400, title="Scripts", scripts=records.scripts(cfg.db),
                              text=text, message=form_message(err), line=err.line)
            return RedirectResponse("/scripts", status_code=303)
        return render(person, "scripts.html", title="Scripts", scripts=records.scripts(cfg.db), text=text, line=None)

    def script_page(request: Request, person: Who, form: Any) -> Response:
        sid = int(request.path_params["sid"])
        if form is not None:
            records.archive_script(cfg.db, sid, person.name)
            return RedirectResponse("/scripts", status_code=303)
        return render(person, "script.html", title="Script", s=records.script(cfg.db, sid))

    def audit(request: Request, person: Who, form: Any) -> Response:
        if not person.admin:
            raise Forbidden(403, "the audit log is for administrators")
        return render(person, "audit.html", title="Audit log", lines=users.audit_lines(cfg.db))

    # -- the live stream -----------------------------------------------------------------------
    async def stream(request: Request) -> Response:
        person = await run_in_threadpool(who, cfg, request)
        if person is None:
            response: Response = Response("log in first", status_code=403)
            set_security_headers(response)
            return response

        async def events() -> Any:
            yield "retry: 1000\n\n"
            sent = -1
            period = 1.0 / STREAM_HZ
            idle = 0.0
            while not cfg_closing[0]:
                run = cfg.runs.current
                version = run.version if run is not None else 0
                if version != sent:
                    sent = version
                    data = run.snapshot() if run is not None else {"version": 0, "status": {}, "ended": True}
                    yield f"data: {json.dumps(data, separators=(',', ':'))}\n\n"
                    idle = 0.0
                elif idle > 10.0:
                    yield ": keep-alive\n\n"
                    idle = 0.0
                await asyncio.sleep(period)
                idle += period

        response = StreamingResponse(events(), media_type="text/event-stream",
                                     headers={"X-Accel-Buffering": "no"})
        set_security_headers(response)
        return response

    cfg_closing = [False]

    async def not_found(request: Request, exc: Exception) -> Response:
        response = error_page(404, "there is no such page")
        set_security_headers(response)
        return response

    routes = [
        Route("/login", page(login_page, open_page=True), methods=["GET", "POST"]),
        Route("/logout", page(logout), methods=["POST"]),
        Route("/", page(today)),
        Route("/patients", page(patient_list)),
        Route("/patients/new", page(patient_new), methods=["GET", "POST"]),
        Route("/patients/{pid:int}", page(patient_page)),
        Route("/patients/{pid:int}/edit", page(patient_edit), methods=["GET", "POST"]),
        Route("/patients/{pid:int}/archive", page(patient_archive), methods=["POST"]),
        Route("/patients/{pid:int}/profile", page(profile_edit), methods=["GET", "POST"]),
        Route("/patients/{pid:int}/program", page(program_edit), methods=["GET", "POST"]),
        Route("/patients/{pid:int}/history", page(patient_history)),
        Route("/patients/{pid:int}/report", page(period_report)),
        Route("/patients/{pid:int}/report.pdf", page(period_pdf)),
        Route("/patients/{pid:int}/plan", page(plan), methods=["POST"]),
        Route("/patients/{pid:int}/start", page(start), methods=["POST"]),
        Route("/live", page(live)),
        Route("/live/status", page(live_status)),
        Route("/live/stream", stream),
        Route("/live/control", page(control), methods=["POST"]),
        Route("/live/rep-note", page(rep_note), methods=["POST"]),
        Route("/sessions/{sid:int}", page(session_page), methods=["GET", "POST"]),
        Route("/sessions/{sid:int}/report", page(session_report)),
        Route("/sessions/{sid:int}/report.pdf", page(session_pdf)),
        Route("/scripts", page(script_list), methods=["GET", "POST"]),
        Route("/scripts/{sid:int}", page(script_page), methods=["GET", "POST"]),
        Route("/audit", page(audit)),
        Mount("/static", StaticFiles(directory=str(HERE / "static")), name="static"),
    ]
    middleware = [Middleware(HostCheck, hosts=cfg.hosts, page=limit_page),
                  Middleware(BodyLimit, limit=cfg.max_body, page=limit_page)]
    app = Starlette(routes=routes, middleware=middleware, exception_handlers={404: not_found, 405: not_found})
    app.state.closing = cfg_closing
    return app
