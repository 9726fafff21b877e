"""Who may reach the 3D view: every request's Host and Origin checked before viser sees it.

The page is served by viser from its own bundled client, bound to 127.0.0.1; nothing is fetched
from the internet. ``ViewAccess``: a request's ``Host`` must be a loopback name (localhost,
127.0.0.1, [::1]) with the view's port, and its ``Origin``, when it has one, ``http://`` and the
same; names given with ``--view-allow-host`` are accepted too. Anything else is HTTP 403: a page of
another site cannot read the hand's state through a cross-site websocket, nor through DNS
rebinding. ``import_viser`` hooks the check into viser's websocket server (viser 1.1) or refuses.
"""
from __future__ import annotations

import http
import importlib
import re
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from controller.errors import UserError
from controller.extras import missing_extra


def import_viser() -> Any:
    try:
        import viser
    except ImportError:
        raise missing_extra("the 3D view", "viser", "view") from None
    _guard_viser()
    return viser


LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
_HOST_NAME = re.compile(r"^(?:[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?)(?:\.[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?)*$"
                        r"|^\[[0-9a-f:.]+\]$")


def host_name(text: str) -> str:
    """A name for ``--view-allow-host``: a DNS name, an IPv4 address or a bracketed IPv6 one,
    lower case; UserError for anything else (a port, a scheme, a wildcard)."""
    name = text.strip().lower()
    if len(name) > 253 or not _HOST_NAME.match(name):
        raise UserError(f"--view-allow-host: {text[:60]!r} is not a host name; expected a name such as "
                        f"myhost.local, an address such as 192.168.1.5 or [fe80::1] (no port, no scheme)")
    return name


@dataclass(frozen=True)
class ViewAccess:
    """Which names a browser may reach the view by: the loopback ones and ``extra``, each only with
    the port the request came in on. ``refusal`` says why a request is refused, or None."""

    extra: tuple[str, ...] = ()

    @property
    def names(self) -> frozenset[str]:
        return frozenset(LOOPBACK_NAMES) | frozenset(self.extra)

    def refusal(self, hosts: Sequence[str], origins: Sequence[str], port: int) -> str | None:
        """``hosts``/``origins``: every Host and Origin header of the request; ``port``: the view's."""
        if len(hosts) != 1 or not self._ours(hosts[0], port):
            return "Host"
        if len(origins) > 1:
            return "Origin"
        if origins:
            scheme, sep, rest = origins[0].partition("://")
            if scheme.lower() != "http" or not sep or not self._ours(rest, port):
                return "Origin"
        return None

    def _ours(self, authority: str, port: int) -> bool:
        name, sep, number = authority.strip().lower().rpartition(":")
        if not sep or (":" in name and not name.endswith("]")):    # no port (or a bare IPv6 address: refused)
            name, number = authority.strip().lower(), "80"
        return name in self.names and number.isdigit() and int(number) == port


_ACCESS_LOCK = threading.Lock()      # one view is built at a time: its rule is the one in _BUILDING
_BUILDING: list[ViewAccess] = []


class _Delegate:
    """A stand-in for a module that answers some names itself and hands every other to the module."""

    def __init__(self, inner: Any, **own: Any) -> None:
        self._inner = inner
        self.__dict__.update(own)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def _guard_viser() -> None:
    """Make viser's server (``viser.infra._infra``, viser 1.1) open its websocket server through
    ``_guarded_serve``, which checks every request first; done once. If viser is not built that way
    the view is refused: it is never served unchecked."""
    infra: Any = importlib.import_module("viser.infra._infra")
    current: Any = getattr(infra, "websockets", None)
    if isinstance(current, _Delegate):
        return
    package = getattr(current, "asyncio", None)
    module = getattr(package, "server", None)
    serve = getattr(module, "serve", None)
    if serve is None:
        raise UserError("the 3D view cannot check its requests' Host and Origin with this viser (expected viser "
                        "1.1); refusing to serve it")
    infra.websockets = _Delegate(current, asyncio=_Delegate(package, server=_Delegate(module, serve=_guarded(serve))))


def _guarded(serve: Callable[..., Any]) -> Callable[..., Any]:
    def guarded_serve(*args: Any, **kwargs: Any) -> Any:
        """``websockets.asyncio.server.serve`` with the rule of the view being built checked first on
        every request (HTTP and websocket alike), and no Server header."""
        access = _BUILDING[-1] if _BUILDING else ViewAccess()
        inner = kwargs.get("process_request")

        def process_request(connection: Any, request: Any) -> Any:
            port = int(connection.local_address[1])
            refused = access.refusal(request.headers.get_all("Host"), request.headers.get_all("Origin"), port)
            if refused is not None:
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"Forbidden: {refused} not allowed\n")
            return inner(connection, request) if inner is not None else None

        kwargs["process_request"] = process_request
        kwargs["server_header"] = None
        return serve(*args, **kwargs)
    return guarded_serve


@contextmanager
def building(access: ViewAccess) -> Iterator[None]:
    """While a viewer's server starts: its requests are checked by ``access`` (one view at a time)."""
    with _ACCESS_LOCK:
        _BUILDING.append(access)
        try:
            yield
        finally:
            _BUILDING.pop()
