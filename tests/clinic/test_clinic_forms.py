"""Bad input in every form: one clear message on the page, nothing saved half-way."""
from __future__ import annotations

import html

import pytest
from clinic_helpers import SHORT, csrf_of, make_app, profile

from controller.clinic.web import MAX_BODY


@pytest.fixture
def app(tmp_path):
    client, cfg = make_app(tmp_path)
    yield client, cfg
    client.close()
    cfg.db.close()


def counts(db):
    return {t: db.value(f"SELECT COUNT(*) AS n FROM {t}") for t in ("patients", "profiles", "scripts", "programs",
                                                                    "program_items", "audit")}


def submit(client, path, fields, files=None):
    token = csrf_of(client.get("/patients").text)
    return client.post(path, data={"csrf": token, **fields}, files=files)


def message(page):
    start = page.index('role="alert"')
    return html.unescape(page[page.index(">", start) + 1:page.index("</p>", start)])


BAD_PROFILES = [
    # out-of-range ROM for any joint
    ('patient: CODE\nrom: {"*": [0, 600]}\n', "line 2: ROM for *: 600° is outside any joint's range"),
    # a joint the hand lacks
    ('patient: CODE\nrom: {"*": [0, 60], index.abd: [0, 10]}\n', "line 2: index has no joint 'abd'"),
    # a ROM this hand cannot reach at all (index.pip's range on the default hand ends at 110°)
    ('patient: CODE\nrom: {"*": [0, 60], index.pip: [120, 130]}\n', "index.pip"),
    ("patient: CODE\nrom: [0, 60\n", "malformed YAML"),               # broken YAML
    ("patient: CODE\nmax_speed: fast\n", "line 2:"),
    ("rom: {}\n", "not a patient profile"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_PROFILES)
def test_a_bad_profile_is_one_message_and_no_patient(app, text, expected):
    client, cfg = app
    before = counts(cfg.db)
    r = submit(client, "/patients/new", {"code": "p-1", "name": "N", "notes": "", "profile": text})
    assert r.status_code == 400
    assert r.text.count('role="alert"') == 1 and expected in message(r.text)
    assert "Traceback" not in r.text and str(cfg.runs.files) not in r.text
    assert counts(cfg.db) == before
    assert 'value="p-1"' in r.text and text.splitlines()[-1] in html.unescape(r.text)   # what was typed is shown again


def test_a_profile_naming_another_patient_is_refused_at_its_line(app):
    client, cfg = app
    assert submit(client, "/patients/new", {"code": "p-1", "name": "", "notes": "", "profile": profile("CODE")}).status_code == 303
    before = counts(cfg.db)
    r = submit(client, "/patients/1/profile", {"profile": profile("p-2")})
    assert r.status_code == 400 and "line 1: patient must be 'p-1'" in message(r.text)
    assert counts(cfg.db) == before


def test_bad_codes_names_and_a_duplicate_patient(app):
    client, cfg = app
    r = submit(client, "/patients/new", {"code": "../etc", "name": "", "notes": "", "profile": profile("CODE")})
    assert r.status_code == 400 and "a patient code is" in message(r.text)
    assert submit(client, "/patients/new", {"code": "p-1", "name": "", "notes": "", "profile": profile("CODE")}).status_code == 303
    before = counts(cfg.db)
    r = submit(client, "/patients/new", {"code": "p-1", "name": "", "notes": "", "profile": profile("CODE")})
    assert r.status_code == 400 and "exists already" in message(r.text)
    r = submit(client, "/patients/1/edit", {"name": "x" * 500, "notes": ""})
    assert r.status_code == 400 and "at most 120 characters" in message(r.text)
    assert counts(cfg.db) == before


BAD_SCRIPTS = [
    (SHORT.replace("to: full_fist", "to: {index.abd: 20}"), "index has no joint 'abd'"),
    (SHORT.replace("to: full_fist", "to: fistt"), "unknown pose 'fistt'"),
    (SHORT.replace("reps: 2\n    sets: 2", "reps: -1\n    sets: 2"), "line"),
    ("name: x\n", "not a session script"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_SCRIPTS)
def test_a_bad_script_is_one_message_and_nothing_saved(app, text, expected):
    client, cfg = app
    before = counts(cfg.db)
    r = submit(client, "/scripts", {"script": text})
    assert r.status_code == 400 and r.text.count('role="alert"') == 1 and expected in message(r.text)
    assert counts(cfg.db) == before


def test_a_huge_upload_is_refused_before_it_is_read_and_an_oversized_script_by_its_size(app):
    client, cfg = app
    before = counts(cfg.db)
    token = csrf_of(client.get("/scripts").text)
    huge = b"#" * (MAX_BODY + 10)
    r = client.post("/scripts", data={"csrf": token}, files={"upload": ("big.yaml", huge, "text/yaml")})
    assert r.status_code == 413 and "the upload is over 1024 KiB" in message(r.text)
    big = SHORT + "#" * (300 << 10) + "\n"                 # under the request limit, over a script's 256 KiB
    r = client.post("/scripts", data={"csrf": token}, files={"upload": ("big.yaml", big.encode(), "text/yaml")})
    assert r.status_code == 400 and "at most 256 KiB" in message(r.text)
    r = client.post("/scripts", data={"csrf": token, "script": big})
    assert r.status_code == 400 and "a session script is at most 256 KiB" in message(r.text)
    assert counts(cfg.db) == before


def test_bad_program_fields_save_no_program(app):
    client, cfg = app
    submit(client, "/patients/new", {"code": "p-1", "name": "", "notes": "", "profile": profile("CODE")})
    submit(client, "/scripts", {"script": SHORT})
    before = counts(cfg.db)
    base = {"title": "t", "start_day": "2026-01-05", "weeks": "6", "notes": "", "script_id_0": "1", "per_week_0": "3",
            "from_week_0": "1", "to_week_0": "6"}
    for change, expected in (({"start_day": "5/1/2026"}, "a day is written YYYY-MM-DD"),
                             ({"weeks": "0"}, "weeks must be from 1 to 104"),
                             ({"per_week_0": "99"}, "times per week must be from 1 to 28"),
                             ({"to_week_0": "9"}, "the last week must be from 1 to 6"),
                             ({"script_id_0": "77"}, "not in the library"),
                             ({"script_id_0": ""}, "at least one script")):
        r = submit(client, "/patients/1/program", {**base, **change})
        assert r.status_code == 400 and expected in message(r.text), (change, message(r.text))
    assert counts(cfg.db) == before


def test_bad_pain_scores_are_refused(app, tmp_path):
    from clinic_helpers import synthetic_log

    from controller.clinic.importer import import_log

    client, cfg = app
    import_log(cfg.db, synthetic_log(tmp_path / "a.jsonl", "p-1", reps=2))
    for pain, expected in (("11", "from 0 to 10"), ("bad", "a whole number")):
        r = submit(client, "/sessions/1", {"pain": pain, "comment": "x"})
        assert r.status_code == 400 and expected in message(r.text)
    assert cfg.db.one("SELECT pain, comment FROM sessions") == {"pain": None, "comment": ""}
