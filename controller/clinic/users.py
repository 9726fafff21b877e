"""Users, their logins (server-side, with expiry) and the audit log of who did what.

A login lasts ``LOGIN_IDLE_S`` without a request and ``LOGIN_MAX_S`` at most. Five wrong passwords in
a row lock the name for ``LOCK_S`` (a guesser gets a handful of tries a minute, not thousands).
"""
from __future__ import annotations

import datetime as _dt
import time
from dataclasses import dataclass

from controller.clinic import security
from controller.clinic.db import Database, Row
from controller.errors import UserError

LOGIN_IDLE_S = 2 * 3600.0
LOGIN_MAX_S = 12 * 3600.0
MAX_FAILURES = 5
LOCK_S = 60.0
NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-@")


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Login:
    user_id: int
    name: str
    admin: bool
    csrf: str
    token_hash: str


def check_name(name: str) -> str:
    name = name.strip()
    if not 1 <= len(name) <= 64 or not set(name) <= NAME_CHARS:
        raise UserError("a user name is 1-64 letters, digits, '.', '_', '-' or '@'")
    return name


def count_users(db: Database) -> int:
    return int(db.value("SELECT COUNT(*) AS n FROM users WHERE disabled = 0") or 0)


def add_user(db: Database, name: str, password: str, admin: bool = False) -> int:
    name = check_name(name)
    security.check_password_rules(password)
    with db.transaction():
        if db.one("SELECT id FROM users WHERE name = ?", (name,)) is not None:
            raise UserError(f"user {name!r} exists (use `handctl clinic user passwd` to change the password)")
        uid = db.insert("INSERT INTO users (name, password, admin, created) VALUES (?, ?, ?, ?)",
                        (name, security.hash_password(password), int(admin), now_iso()))
        record(db, "clinic", "user.add", f"user {name}")
    return uid


def set_password(db: Database, name: str, password: str) -> None:
    security.check_password_rules(password)
    with db.transaction():
        row = db.one("SELECT id FROM users WHERE name = ?", (name,))
        if row is None:
            raise UserError(f"no user {name!r}")
        db.execute("UPDATE users SET password = ?, failures = 0, locked_until = 0 WHERE id = ?",
                   (security.hash_password(password), row["id"]))
        db.execute("DELETE FROM logins WHERE user_id = ?", (row["id"],))   # every open login ends
        record(db, "clinic", "user.passwd", f"user {name}")


def disable_user(db: Database, name: str) -> None:
    with db.transaction():
        row = db.one("SELECT id FROM users WHERE name = ?", (name,))
        if row is None:
            raise UserError(f"no user {name!r}")
        db.execute("UPDATE users SET disabled = 1 WHERE id = ?", (row["id"],))
        db.execute("DELETE FROM logins WHERE user_id = ?", (row["id"],))
        record(db, "clinic", "user.disable", f"user {name}")


def authenticate(db: Database, name: str, password: str, clock: float | None = None) -> Row | None:
    """The user row if ``password`` is right and the name is neither disabled nor locked; else None."""
    t = time.time() if clock is None else clock
    row = db.one("SELECT * FROM users WHERE name = ?", (name.strip(),))
    if row is None or row["disabled"]:
        security.verify_password(password, security.dummy_hash())   # the same time as a real check
        return None
    if row["locked_until"] > t:
        return None
    if security.verify_password(password, row["password"]):
        db.execute("UPDATE users SET failures = 0 WHERE id = ?", (row["id"],))
        return row
    failures = int(row["failures"]) + 1
    locked = t + LOCK_S if failures >= MAX_FAILURES else 0.0
    db.execute("UPDATE users SET failures = ?, locked_until = ? WHERE id = ?",
               (0 if locked else failures, locked, row["id"]))
    if locked:
        record(db, name, "login.locked", f"user {name}", f"{MAX_FAILURES} wrong passwords")
    return None


def open_login(db: Database, user: Row, clock: float | None = None) -> tuple[str, Login]:
    """A new login for ``user``: the cookie's token and the login."""
    t = time.time() if clock is None else clock
    token, csrf = security.new_token(), security.new_token()
    digest = security.token_hash(token)
    with db.transaction():
        db.execute("DELETE FROM logins WHERE expires < ?", (t,))
        db.execute("INSERT INTO logins (token_hash, user_id, csrf, created, seen, expires) VALUES (?, ?, ?, ?, ?, ?)",
                   (digest, user["id"], csrf, t, t, t + LOGIN_MAX_S))
        record(db, user["name"], "login", f"user {user['name']}")
    return token, Login(int(user["id"]), str(user["name"]), bool(user["admin"]), csrf, digest)


def find_login(db: Database, token: str, clock: float | None = None) -> Login | None:
    """The login of a cookie's token, if it has not expired (idle or in all); its idle clock restarts."""
    if not token or len(token) > 200:
        return None
    t = time.time() if clock is None else clock
    digest = security.token_hash(token)
    row = db.one("SELECT l.user_id, l.csrf, l.seen, l.expires, u.name, u.admin, u.disabled FROM logins l "
                 "JOIN users u ON u.id = l.user_id WHERE l.token_hash = ?", (digest,))
    if row is None:
        return None
    if row["disabled"] or row["expires"] < t or row["seen"] + LOGIN_IDLE_S < t:
        db.execute("DELETE FROM logins WHERE token_hash = ?", (digest,))
        return None
    if t - row["seen"] > 60:
        db.execute("UPDATE logins SET seen = ? WHERE token_hash = ?", (t, digest))
    return Login(int(row["user_id"]), str(row["name"]), bool(row["admin"]), str(row["csrf"]), digest)


def close_login(db: Database, login: Login) -> None:
    with db.transaction():
        db.execute("DELETE FROM logins WHERE token_hash = ?", (login.token_hash,))
        record(db, login.name, "logout", f"user {login.name}")


def record(db: Database, who: str, action: str, what: str, detail: str = "") -> None:
    """One audit line: ``who`` did ``action`` to ``what`` (ids and codes, never a patient's name)."""
    db.execute("INSERT INTO audit (at, who, action, what, detail) VALUES (?, ?, ?, ?, ?)",
               (now_iso(), who, action, what, detail[:500]))


def audit_lines(db: Database, limit: int = 500) -> list[Row]:
    return db.query("SELECT at, who, action, what, detail FROM audit ORDER BY id DESC LIMIT ?", (limit,))
