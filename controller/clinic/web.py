"""The clinic's web app (Starlette, the ``[clinic]`` extra): who may ask, and the guards every request passes.

- Host check: only the names the clinic serves under (a page on another site cannot reach a loopback
  clinic through DNS rebinding).
- Size: a request body over ``MAX_BODY`` is refused before it is read, with one line on the page.
- Login: with users in the database every page needs one (a server-side login with expiry, the
  cookie ``HttpOnly``, ``SameSite=Strict`` and ``Secure`` over TLS); a loopback clinic without users
  is open to the machine's own browser.
- CSRF: every POST carries the login's token (or, without users, one bound to the browser's cookie)
  and, if the browser sends an ``Origin``, it must be the clinic's own.
- Headers: a strict Content-Security-Policy (no inline script or style, nothing from elsewhere),
  ``no-store`` caching, no referrer to other sites; error pages say what went wrong in general words only.
"""
from __future__ import annotations

import hashlib
import hmac
import secrets
import sys
import traceback
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from controller.clinic import users
from controller.clinic.db import Database
from controller.clinic.forms import FormError
from controller.errors import UserError

if TYPE_CHECKING:
    from starlette.requests import Request
    from starlette.responses import Response

    from controller.clinic.runs import Runs
    from controller.model.hand import HandModel

MAX_BODY = 1 << 20          # a form or an upload; a script or profile is at most 256 KiB
LOGIN_COOKIE = "clinic_login"
BROWSER_COOKIE = "clinic_browser"
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
       "form-action 'self'; frame-ancestors 'none'; base-uri 'none'")


@dataclass
class ClinicConfig:
    db: Database
    runs: Runs
    hand: HandModel
    hosts: list[str]                          # Host names the clinic answers to (no port)
    loopback: bool = True
    secure_cookies: bool = False
    secret: bytes = field(default_factory=lambda: secrets.token_bytes(32))
    max_body: int = MAX_BODY


@dataclass(frozen=True)
class Who:
    """Who is asking: a user's login, or the machine's own browser on an open loopback clinic."""

    name: str
    csrf: str
    login: users.Login | None = None

    @property
    def admin(self) -> bool:
        return self.login is None or self.login.admin


class Forbidden(Exception):
    """A request refused by a guard (status, a message in general words)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


def browser_csrf(cfg: ClinicConfig, browser: str) -> str:
    return hmac.new(cfg.secret, browser.encode("ascii", "replace"), hashlib.sha256).hexdigest()


def who(cfg: ClinicConfig, request: Request) -> Who | None:
    """The login of the request, or the open loopback browser; None: it must log in."""
    if users.count_users(cfg.db) > 0:
        login = users.find_login(cfg.db, request.cookies.get(LOGIN_COOKIE, ""))
        return Who(login.name, login.csrf, login) if login is not None else None
    if cfg.loopback:
        browser = request.cookies.get(BROWSER_COOKIE, "")
        return Who("local", browser_csrf(cfg, browser)) if browser else None
    return None


def check_origin(cfg: ClinicConfig, request: Request) -> None:
    origin = request.headers.get("origin")
    if origin is None:
        return
    if origin == "null":
        raise Forbidden(403, "this form was sent from a page without an origin; it is refused")
    if host_name(origin.split("://", 1)[-1].rsplit("@", 1)[-1]) not in cfg.hosts:
        raise Forbidden(403, "this form was sent from another site; it is refused")


def check_csrf(cfg: ClinicConfig, request: Request, person: Who, form: Any) -> None:
    sent = request.headers.get("x-csrf-token") or (form.get("csrf") if form is not None else None) or ""
    if not isinstance(sent, str) or not sent or not hmac.compare_digest(sent.encode(), person.csrf.encode()):
        raise Forbidden(403, "this form has expired (or came from elsewhere); reload the page and try again")


def set_security_headers(response: Response) -> None:
    h = response.headers
    h.setdefault("Content-Security-Policy", CSP)
    h.setdefault("X-Content-Type-Options", "nosniff")
    h.setdefault("Referrer-Policy", "same-origin")   # "no-referrer" makes a form's Origin "null"
    h.setdefault("X-Frame-Options", "DENY")
    h.setdefault("Cache-Control", "no-store")


def host_name(authority: str) -> str:
    """The name in ``host[:port]``, with an IPv6 literal's brackets removed (``[::1]:8600`` → ``::1``)."""
    if authority.startswith("["):
        return authority[1:].split("]", 1)[0].lower()
    return authority.rsplit(":", 1)[0].lower()


class HostCheck:
    """ASGI middleware: a request whose ``Host`` is not one of the clinic's names is refused (400).

    Starlette's own TrustedHostMiddleware cuts the header at its first colon, so it refuses every
    IPv6 literal (``[::1]:8600``) and would have to be given ``[`` to accept one.
    """

    def __init__(self, app: Any, hosts: list[str], page: Callable[[int, str], Awaitable[Any]]) -> None:
        self.app = app
        self.hosts = {h.lower() for h in hosts}
        self.page = page

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            headers = dict(scope.get("headers") or [])
            name = host_name(headers.get(b"host", b"").decode("latin-1"))
            if name not in self.hosts:
                if scope["type"] == "http":
                    response = await self.page(400, "this page was asked for by a name the clinic does not serve under")
                    await response(scope, receive, send)
                else:
                    await send({"type": "websocket.close", "code": 1008})
                return
        await self.app(scope, receive, send)


class BodyLimit:
    """ASGI middleware: a request body over the limit is refused (413), by its length or as it streams."""

    def __init__(self, app: Any, limit: int, page: Callable[[int, str], Awaitable[Any]]) -> None:
        self.app = app
        self.limit = limit
        self.page = page

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        too_big = f"the upload is over {self.limit // 1024} KiB, more than the clinic takes in one form"
        try:
            if length is not None and int(length) > self.limit:
                await self._refuse(scope, receive, send, too_big)
                return
        except ValueError:
            await self._refuse(scope, receive, send, "the request's length is not a number")
            return
        seen = 0

        async def limited() -> Any:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooBig(too_big)
            return message

        try:
            await self.app(scope, limited, send)
        except _TooBig as err:
            await self._refuse(scope, receive, send, str(err))

    async def _refuse(self, scope: Any, receive: Any, send: Any, message: str) -> None:
        response = await self.page(413, message)
        await response(scope, receive, send)


class _TooBig(Exception):
    pass


def log_error(err: BaseException) -> str:
    """Say an unexpected error on the server's stderr (its kind and where, not its message: that may
    hold data from the request); the reference the page shows."""
    ref = secrets.token_hex(4)
    tb = traceback.extract_tb(err.__traceback__)
    where = f"{tb[-1].filename}:{tb[-1].lineno}" if tb else "?"
    print(f"handctl clinic: error {ref}: {type(err).__name__} at {where}", file=sys.stderr)
    return ref


def form_message(err: UserError) -> str:
    return err.shown() if isinstance(err, FormError) else err.message if err.file is None else str(err)
