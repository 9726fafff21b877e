"""Who may use the clinic: loopback by default, logins with expiry off it, CSRF, hosts, error pages, audit."""
from __future__ import annotations

import pytest
from clinic_helpers import csrf_of, make_app, profile

from controller.clinic import security, users
from controller.clinic.server import ServeOptions, check_exposure, is_loopback, parse_listen
from controller.clinic.web import LOGIN_COOKIE
from controller.errors import UserError

PASSWORD = "correct horse battery"


def test_passwords_are_scrypt_hashes_and_tokens_are_stored_hashed(tmp_path):
    stored = security.hash_password(PASSWORD)
    assert stored.startswith("scrypt$16384$8$1$") and PASSWORD not in stored
    assert security.verify_password(PASSWORD, stored) and not security.verify_password("wrong", stored)
    assert not security.verify_password(PASSWORD, "md5$x")          # a malformed hash never matches
    with pytest.raises(UserError, match="at least 10 characters"):
        security.check_password_rules("short")


def test_without_users_a_loopback_clinic_is_open_and_still_checks_csrf(tmp_path):
    client, cfg = make_app(tmp_path)
    page = client.get("/patients")
    assert page.status_code == 200 and "local" in page.text
    r = client.post("/patients/new", data={"code": "p-1", "name": "", "notes": "", "profile": profile("p-1")})
    assert r.status_code == 403 and "reload the page" in r.text          # no token: refused
    r = client.post("/patients/new", data={"csrf": "forged", "code": "p-1", "name": "", "notes": "", "profile": profile("p-1")})
    assert r.status_code == 403
    token = csrf_of(page.text)
    r = client.post("/patients/new", data={"csrf": token, "code": "p-1", "name": "", "notes": "", "profile": profile("p-1")},
                    headers={"Origin": "http://evil.example"})
    assert r.status_code == 403 and "another site" in r.text
    assert cfg.db.value("SELECT COUNT(*) AS n FROM patients") == 0
    r = client.post("/patients/new", data={"csrf": token, "code": "p-1", "name": "", "notes": "", "profile": profile("p-1")},
                    headers={"Origin": "http://127.0.0.1:8600"})
    assert r.status_code == 303
    assert cfg.db.one("SELECT who, action FROM audit") == {"who": "local", "action": "patient.create"}
    client.close()


def test_an_unknown_host_is_refused(tmp_path):
    client, _cfg = make_app(tmp_path)
    r = client.get("/patients", headers={"Host": "rebound.example"})
    assert r.status_code == 400 and "does not serve under" in r.text
    for rebound in ("rebound.example:8600", "[::2]:8600", "127.0.0.1.rebound.example"):
        assert client.get("/patients", headers={"Host": rebound}).status_code == 400, rebound
    client.close()


def test_loopback_names_with_a_port_and_the_ipv6_literal_are_served(tmp_path):
    client, _cfg = make_app(tmp_path, hosts=["127.0.0.1", "localhost", "::1"])   # as clinic serve makes them
    for host in ("127.0.0.1:8600", "localhost:8600", "LOCALHOST", "[::1]:8600", "[::1]"):
        assert client.get("/patients", headers={"Host": host}).status_code == 200, host
    client.close()


def test_with_users_every_page_needs_a_login_and_a_login_expires(tmp_path):
    client, cfg = make_app(tmp_path, user=("anna", PASSWORD))
    r = client.get("/patients")
    assert r.status_code == 303 and r.headers["location"] == "/login"
    assert client.get("/live/status").status_code == 303
    assert client.get("/live/stream").status_code == 403
    login = client.get("/login")
    token = csrf_of(login.text)
    bad = client.post("/login", data={"csrf": token, "name": "anna", "password": "nope"})
    assert bad.status_code == 400 and "wrong name or password" in bad.text
    ok = client.post("/login", data={"csrf": token, "name": "anna", "password": PASSWORD})
    assert ok.status_code == 303
    cookie = ok.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie.replace("Strict", "strict")
    value = client.cookies.get(LOGIN_COOKIE)
    assert value and cfg.db.value("SELECT token_hash FROM logins") == security.token_hash(value)
    assert client.get("/patients").status_code == 200
    # the login's token, not the browser's, guards its forms
    page = client.get("/patients/new")
    assert client.post("/patients/new", data={"csrf": token, "code": "p", "name": "", "notes": "",
                                              "profile": profile("p")}).status_code == 403
    assert client.post("/patients/new", data={"csrf": csrf_of(page.text), "code": "p", "name": "", "notes": "",
                                              "profile": profile("p")}).status_code == 303
    # idle too long, or past the most a login lasts: gone
    import time
    assert users.find_login(cfg.db, value, clock=time.time() + users.LOGIN_IDLE_S + 5) is None
    assert client.get("/patients").status_code == 303
    audit = [(r["who"], r["action"]) for r in cfg.db.query("SELECT who, action FROM audit ORDER BY id")]
    assert ("anna", "login") in audit and ("anna", "patient.create") in audit
    client.close()


def test_five_wrong_passwords_lock_the_name_for_a_minute(tmp_path):
    client, cfg = make_app(tmp_path, user=("anna", PASSWORD))
    t = 1000.0
    for _ in range(users.MAX_FAILURES):
        assert users.authenticate(cfg.db, "anna", "wrong", clock=t) is None
    assert users.authenticate(cfg.db, "anna", PASSWORD, clock=t + 1) is None             # locked
    assert users.authenticate(cfg.db, "anna", PASSWORD, clock=t + users.LOCK_S + 1) is not None
    assert users.authenticate(cfg.db, "nobody", PASSWORD) is None
    client.close()


def test_logout_ends_the_login(tmp_path):
    client, cfg = make_app(tmp_path, user=("anna", PASSWORD))
    token = csrf_of(client.get("/login").text)
    client.post("/login", data={"csrf": token, "name": "anna", "password": PASSWORD})
    page = client.get("/patients")
    assert client.post("/logout", data={"csrf": csrf_of(page.text)}).status_code == 303
    assert cfg.db.value("SELECT COUNT(*) AS n FROM logins") == 0
    assert client.get("/patients").status_code == 303
    client.close()


def test_pages_send_a_strict_content_security_policy_and_no_caching(tmp_path):
    client, _cfg = make_app(tmp_path)
    r = client.get("/patients")
    csp = r.headers["content-security-policy"]
    assert "script-src 'self'" in csp and "default-src 'none'" in csp and "unsafe-inline" not in csp
    assert r.headers["cache-control"] == "no-store" and r.headers["referrer-policy"] == "same-origin"
    assert "<script>" not in r.text and " style=" not in r.text and "http://" not in r.text.replace(
        'xmlns="http://www.w3.org/2000/svg"', "")
    client.close()


def test_error_pages_show_no_server_detail_and_no_patient_data(tmp_path, capsys, monkeypatch):
    client, _cfg = make_app(tmp_path)
    page = client.get("/patients/new")
    client.post("/patients/new", data={"csrf": csrf_of(page.text), "code": "p-1", "name": "Secret Name", "notes": "",
                                       "profile": profile("p-1")})
    missing = client.get("/patients/999")
    assert missing.status_code == 400 and "no such patient" in missing.text
    assert client.get("/no/such/page").status_code == 404

    from controller.clinic import history

    def broken(*a, **k):
        raise RuntimeError("Secret Name at /var/lib/clinic.db")
    monkeypatch.setattr(history, "history", broken)
    r = client.get("/patients/1")
    assert r.status_code == 500 and "something went wrong" in r.text
    assert "Secret Name" not in r.text and "clinic.db" not in r.text and "Traceback" not in r.text
    err = capsys.readouterr().err
    assert "RuntimeError" in err and "Secret Name" not in err
    client.close()


def test_off_loopback_the_clinic_needs_users_and_tls_or_a_proxy(tmp_path):
    from controller.clinic.schema import open_database

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and not is_loopback("0.0.0.0")
    assert parse_listen("[::1]:8600") == ("::1", 8600)
    with pytest.raises(UserError, match="expected HOST:PORT"):
        parse_listen("8600")
    db = open_database(str(tmp_path / "c.db"))
    opts = ServeOptions(db=str(tmp_path / "c.db"), listen="0.0.0.0:8600")
    check_exposure(ServeOptions(db="x"), "127.0.0.1", db)                          # loopback: fine
    with pytest.raises(UserError, match="add a user first"):
        check_exposure(opts, "0.0.0.0", db)
    users.add_user(db, "anna", PASSWORD)
    with pytest.raises(UserError, match="give --tls-cert and --tls-key"):
        check_exposure(opts, "0.0.0.0", db)
    with pytest.raises(UserError, match="give the name browsers use with --name HOST"):
        check_exposure(ServeOptions(db="x", listen="0.0.0.0:8600", behind_proxy=True), "0.0.0.0", db)
    check_exposure(ServeOptions(db="x", listen="0.0.0.0:8600", behind_proxy=True, names=["clinic.example"]), "0.0.0.0", db)
    db.close()
