"""A therapist's day in headless Chromium (Debian's /usr/bin/chromium, driven by Playwright) on the
emulator: log in, create a patient, prescribe, start a session, pause, resume, note a rep, close and
reopen the page, stop, enter pain and a comment, see it in the history and the chart. Asserts are on
the page's content and the database; screenshots go to $CLINIC_SCREENSHOTS (a CI artefact) or tmp."""
from __future__ import annotations

import datetime as _dt
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from clinic_helpers import HAND, LONG, ROOT, Served, needs_web, profile

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"]   # the page may need nothing from elsewhere
PASSWORD = "a long enough password"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="no Chromium at /usr/bin/chromium")]


def test_a_therapists_day(tmp_path):
    needs_web()
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright (the [clinic-test] extra) is not installed")
    shots = Path(os.environ.get("CLINIC_SCREENSHOTS") or tmp_path / "screenshots")
    shots.mkdir(parents=True, exist_ok=True)
    db_path = str(tmp_path / "clinic.db")
    add = subprocess.run([sys.executable, "-m", "controller", "clinic", "user", "add", "anna", "--db", db_path,
                          "--password-stdin"], input=PASSWORD + "\n", text=True, capture_output=True, cwd=ROOT, timeout=60)
    assert add.returncode == 0, add.stderr
    with Served(tmp_path, db=db_path) as served, sync_api.sync_playwright() as pw:
        profile_dir = tmp_path / "chromium-profile"
        profile_dir.mkdir()
        browser = pw.chromium.launch_persistent_context(str(profile_dir), executable_path=CHROMIUM, headless=True,
                                                        args=FLAGS, viewport={"width": 1024, "height": 1300})
        asked: list[str] = []
        complaints: list[str] = []
        browser.on("request", lambda r: asked.append(r.url))
        browser.on("page", lambda p: p.on("console", lambda m: complaints.append(m.text) if m.type == "error" else None))
        page = browser.new_page()
        try:
            day(page, served.url, shots)
            # the session runs on without a page: close it, open a new one, the view picks up
            page.close()
            page = browser.new_page()
            reopened(page, served.url, shots)
        finally:
            browser.close()
        assert asked and all(u.startswith(served.url) for u in asked), [u for u in asked if not u.startswith(served.url)]
        # the page's own script runs under its CSP: no violation, no error (the typo's 400 is the one expected)
        assert [c for c in complaints if "400" not in c] == [], complaints
    check_database(db_path, tmp_path)


def until(page, selector: str, ok, timeout: float = 10.0) -> str:
    """Poll an element's text from Python (the page's CSP forbids the evaluated strings of wait_for_function)."""
    deadline = time.monotonic() + timeout
    while True:
        text = page.inner_text(selector)
        if ok(text):
            return text
        assert time.monotonic() < deadline, f"{selector}: {text!r}"
        time.sleep(0.05)


def day(page, url: str, shots: Path) -> None:
    page.goto(url + "/")
    assert page.url.endswith("/login")
    page.fill("input[name=name]", "anna")
    page.fill("input[name=password]", PASSWORD)
    page.click("button:has-text('Log in')")
    page.wait_for_selector("h1:has-text('Today')")
    page.click("#new-patient") if page.query_selector("#new-patient") else page.goto(url + "/patients/new")
    page.wait_for_selector("h1:has-text('New patient')")
    page.fill("input[name=code]", "p-7")
    page.fill("input[name=name]", "Ada Lovelace")
    page.fill("textarea[name=profile]", 'patient: p-7\nrom: {"*": [0, 600]}\n')           # a typo first
    page.click("text=Create patient")
    assert "outside any joint's range" in page.inner_text("#message")
    page.fill("textarea[name=profile]", profile("p-7"))
    page.click("text=Create patient")
    page.wait_for_selector("#patient-name")
    assert page.inner_text("#patient-name") == "Ada Lovelace" and "Ada" not in page.url
    patient = page.url
    page.screenshot(path=str(shots / "1-patient.png"), full_page=True)

    page.goto(url + "/scripts")
    page.fill("#script-text", LONG)
    page.click("text=Add script")
    page.wait_for_selector("#scripts a:has-text('long')")

    page.goto(patient + "/program")
    page.fill("input[name=title]", "Flexor repair, protected motion")
    page.fill("input[name=start_day]", _dt.date.today().isoformat())
    page.fill("input[name=weeks]", "6")
    page.select_option("select[name=script_id_0]", label="long")
    page.fill("input[name=per_week_0]", "5")
    page.fill("input[name=from_week_0]", "1")
    page.fill("input[name=to_week_0]", "6")
    page.click("text=Save program")
    page.wait_for_selector("#program")
    assert "Flexor repair" in page.inner_text("#program")

    page.click("text=Due: long")
    page.wait_for_selector("#plan")
    assert "session long for profile p-7: 40 reps in 2 blocks" in page.inner_text("#plan")
    page.screenshot(path=str(shots / "2-plan.png"), full_page=True)
    page.click("#start")
    page.wait_for_selector("#live")
    until(page, "#block", lambda t: "fist" in t, 30)
    # the live view updates at 10 Hz or more (the stream sends every status, 20 per second)
    v0 = int(page.get_attribute("#live", "data-version"))
    time.sleep(1.0)
    v1 = int(page.get_attribute("#live", "data-version"))
    assert v1 - v0 >= 10, f"{v1 - v0} updates in a second"
    assert page.locator("#joints tr").count() == 16            # 15 exercised joints and the header
    page.click("#pause")
    until(page, "#state", lambda t: t == "PAUSED")
    page.screenshot(path=str(shots / "3-paused.png"), full_page=True)
    held = page.inner_text("#left")
    time.sleep(0.5)
    assert page.inner_text("#left") == held                     # the time left stands still while paused
    page.click("#resume")
    until(page, "#state", lambda t: t == "running")
    page.fill("#rep-pain", "3")
    page.fill("#rep-comment", "twinge at full flexion")
    page.click("#rep-save")
    until(page, "#note-said", lambda t: t.startswith("saved for rep"))


def reopened(page, url: str, shots: Path) -> None:
    page.goto(url + "/live")
    until(page, "#state", lambda t: t == "running", 15)
    page.click("#stop")
    until(page, "#state", lambda t: t == "ended: stopped", 60)
    page.screenshot(path=str(shots / "4-stopped.png"), full_page=True)
    page.click("#to-session")
    page.wait_for_selector("#notes")
    page.fill("#pain", "2")
    page.fill("#comment", "Good session; stopped early, tired.")
    page.click("#save-notes")
    page.wait_for_selector("#ending:has-text('stopped')")
    assert page.input_value("#pain") == "2"
    page.click("text=Back to the patient")
    page.wait_for_selector("#sessions")
    rows = page.inner_text("#sessions")
    assert "long" in rows and "stopped" in rows and "2" in rows
    titles = [el.text_content() for el in page.query_selector_all("figure.chart svg text[font-weight=bold]")]
    assert any(t.startswith("index: mcp") for t in titles), titles
    assert "reversals per session" in titles
    page.screenshot(path=str(shots / "5-patient-after.png"), full_page=True)


def check_database(db_path: str, tmp_path: Path) -> None:
    from controller.clinic.schema import open_database
    from controller.rehab.log import read_log

    db = open_database(db_path)
    s = db.one("SELECT * FROM sessions")
    assert (s["ending"], s["pain"], s["comment"], s["running"]) == ("stopped", 2, "Good session; stopped early, tired.", 0)
    assert db.one("SELECT pain, comment, author FROM rep_notes") == {"pain": 3, "comment": "twinge at full flexion",
                                                                      "author": "anna"}
    assert db.value("SELECT name FROM patients") == "Ada Lovelace"
    assert db.value("SELECT COUNT(*) AS n FROM profiles") == 1                  # the refused profile left nothing
    who = {(r["who"], r["action"]) for r in db.query("SELECT who, action FROM audit")}
    assert {("anna", "session.start"), ("anna", "session.pause"), ("anna", "session.resume"), ("anna", "session.stop"),
            ("anna", "session.notes"), ("anna", "rep.note"), ("anna", "program.save")} <= who
    kinds = [e["event"] for e in read_log(s["log_path"]).events]
    assert kinds.count("pause") == 1 and kinds.count("resume") == 1 and kinds[-1] == "session_end"
    # no patient data in the server's log
    err = "\n".join(p.read_text() for p in tmp_path.glob("serve-*.err"))
    assert "Ada" not in err and "Lovelace" not in err
    db.close()
    assert Path(HAND).is_file()
