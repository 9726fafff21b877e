"""Zenoh sessions for ``handctl serve`` and ``Hand.connect``: peer mode, explicit endpoints, multicast
scouting off unless asked, the ``Security`` settings (controller/live/security.py) applied and, for
serve, its access control. The [net] extra (eclipse-zenoh) is imported here only.

Zenoh's errors (``zenoh.ZError``, with Rust source locations) become one line: ``ValueError`` for
what a server cannot listen on or a config it cannot use, ``ConnectionError`` for a client that
reached nothing, or reached something that refused it.
"""
from __future__ import annotations

import json
import re
import socket
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from controller.extras import missing_extra
from controller.live.security import ENDPOINT_HOST_RE, Security, access_control, zenoh_settings
from controller.live.wire import Keys

ENDPOINT_RE = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")
PORT_RE = re.compile(r":(\d+)(?:[#?].*)?$")
RUST_LOCATION_RE = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def zenoh_module(what: str = "handctl serve") -> ModuleType:
    try:
        import zenoh
    except ImportError:
        raise missing_extra(what, "eclipse-zenoh", "net") from None
    return zenoh


def check_endpoint(endpoint: str, flag: str = "endpoint") -> str:
    """``tcp/127.0.0.1:7447`` and the like (Zenoh locators, a port in 1..65535); ValueError otherwise."""
    if not isinstance(endpoint, str) or not ENDPOINT_RE.match(endpoint):
        raise ValueError(f"{flag}: {endpoint!r} is not a Zenoh endpoint (expected e.g. tcp/127.0.0.1:7447)")
    port = PORT_RE.search(endpoint)
    if not endpoint.startswith("unixsock-stream/") and (port is None or not 0 < int(port.group(1)) <= 65535):
        raise ValueError(f"{flag}: {endpoint!r} needs a port in 1..65535 (e.g. tcp/127.0.0.1:7447)")
    return endpoint


def zenoh_message(err: BaseException) -> str:
    """A Zenoh error as one short line, without its Rust source locations."""
    text = RUST_LOCATION_RE.sub("", str(err)).strip().rstrip(".")
    return " ".join(text.split())[:300]


def open_session(listen: Sequence[str] = (), connect: Sequence[str] = (), scouting: bool = False,
                 what: str = "handctl serve", security: Security | None = None, serve_keys: Keys | None = None,
                 connect_timeout_s: float | None = None) -> Any:
    """An open peer session listening on / connecting to exactly the endpoints given.

    ``serve_keys``: this session serves that hand (its TLS listen side, its access control).
    ``connect_timeout_s``: a client's session fails (ConnectionError) if no endpoint answers in time."""
    zenoh = zenoh_module(what)
    sec = security or Security()
    serving = serve_keys is not None
    config = _base_config(zenoh, sec)
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps([check_endpoint(e, "--listen") for e in listen]))
    config.insert_json5("connect/endpoints", json.dumps([check_endpoint(e, "--connect") for e in connect]))
    config.insert_json5("scouting/multicast/enabled", json.dumps(bool(scouting)))
    if not scouting:
        config.insert_json5("scouting/gossip/enabled", "false")
    if connect_timeout_s is not None:
        config.insert_json5("connect/timeout_ms", json.dumps(max(1, int(connect_timeout_s * 1000))))
        config.insert_json5("connect/exit_on_failure", "true")
    for key, value in zenoh_settings(sec, serving).items():
        config.insert_json5(key, json.dumps(value))
    if serve_keys is not None and not _has_access_control(config):
        config.insert_json5("access_control", json.dumps(access_control(serve_keys)))
    try:
        return zenoh.open(config)
    except zenoh.ZError as err:
        if serving or not connect:
            where = ", ".join(listen) or ", ".join(connect)
            raise ValueError(f"cannot open the Zenoh session on {where}: {zenoh_message(err)}") from None
        raise ConnectionError(unreachable(connect[0], err)) from None


def _base_config(zenoh: Any, sec: Security) -> Any:
    if sec.config_file is None:
        return zenoh.Config()
    try:
        return zenoh.Config.from_file(sec.config_file)
    except (zenoh.ZError, ValueError, OSError) as err:
        raise ValueError(f"{sec.config_file}: not a Zenoh config ({zenoh_message(err)})") from None


def _has_access_control(config: Any) -> bool:
    """The user's own Zenoh config enables access control: theirs is kept (docs/live.md)."""
    try:
        return bool(json.loads(config.get_json("access_control")).get("enabled"))
    except (ValueError, TypeError, AttributeError):
        return False


def unreachable(endpoint: str, err: BaseException) -> str:
    """Why a client's session to ``endpoint`` failed: nothing listens there, or something does but
    refused this session (its credentials or certificate)."""
    m = ENDPOINT_HOST_RE.match(endpoint)
    port = PORT_RE.search(endpoint)
    if m is None or port is None or m.group("proto") not in ("tcp", "tls", "ws"):
        return f"no Zenoh router or serve answered at {endpoint} ({zenoh_message(err)})"
    host = m.group("addr").rsplit(":", 1)[0].strip("[]")
    try:
        with socket.create_connection((host, int(port.group(1))), timeout=1.0):
            pass
    except OSError as probe:
        return (f"no router at {endpoint}: nothing accepts connections there "
                f"({probe.strerror or type(probe).__name__}); is handctl serve running with that --listen?")
    return (f"{endpoint} accepts connections but refused this Zenoh session: a wrong user or password, "
            f"a certificate it does not trust, or not a Zenoh endpoint")
