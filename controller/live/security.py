"""Who may reach a served hand: TLS, user/password authentication and access control on Zenoh's own
mechanisms, for ``handctl serve`` and ``Hand.connect`` alike.

``Security`` holds what one side is given (certificate files, a user and password, the accepted
users' file, a Zenoh config file); ``check`` refuses what cannot work (a missing file, a TLS flag
without a TLS endpoint, mTLS without a CA) in one line; ``zenoh_settings`` turns it into the Zenoh
config keys. ``exposure`` says which endpoints reach beyond this machine and whether they are
authenticated *and* encrypted: serve refuses such an endpoint otherwise, unless ``insecure``.
``access_control`` is the rule set serve always installs: peers may do exactly what the hand's
keys need (commands in, state out, its info) and nothing on any other key.
"""
from __future__ import annotations

import ipaddress
import os
import re
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.live.wire import Keys

MAX_FILE = 1024 * 1024          # a certificate, a key or a users' file is far smaller than this
ENDPOINT_HOST_RE = re.compile(r"^(?P<proto>[a-z-]+)/(?P<addr>[^#?]*)")
ENCRYPTED = ("tls", "quic")
LOCAL_ONLY = ("unixsock-stream",)


@dataclass(frozen=True)
class Security:
    """What one side of a Zenoh session is given to prove who it is and to check the other.

    ``tls_ca`` verifies the other side's certificate; ``tls_cert``/``tls_key`` are this side's
    (serve: what it listens with; a client: what it shows with mTLS). ``mtls`` (serve): only
    clients whose certificate the CA signed get in. ``user``/``password``: what this side presents;
    ``users_file`` (serve): the ``user:password`` lines it accepts. ``config_file``: a Zenoh JSON5
    config that handctl's settings go on top of. ``insecure`` (serve): allow a network endpoint
    without authentication and encryption, warned."""

    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    mtls: bool = False
    user: str | None = None
    password: str | None = None
    users_file: str | None = None
    config_file: str | None = None
    insecure: bool = False

    @property
    def authenticates(self) -> bool:
        """serve: every peer must prove who it is (a password it was given, or a CA-signed certificate)."""
        return self.users_file is not None or self.mtls


def check(sec: Security, listen: Sequence[str], connect: Sequence[str], serving: bool) -> None:
    """ValueError (one line) for settings that cannot work; files are checked to exist and be small
    regular files, so a typo is said here and not as a Zenoh error."""
    for flag, path in (("tls_ca", sec.tls_ca), ("tls_cert", sec.tls_cert), ("tls_key", sec.tls_key),
                       ("users_file", sec.users_file), ("config_file", sec.config_file)):
        if path is not None:
            _check_file(path, _flag(flag, serving), pem=flag.startswith("tls_"))
    if (sec.tls_cert is None) != (sec.tls_key is None):
        raise ValueError(f"{_flag('tls_cert', serving)} and {_flag('tls_key', serving)} go together "
                         f"(a certificate and its private key)")
    if (sec.user is None) != (sec.password is None):
        raise ValueError(f"{_flag('user', serving)} needs a password, and a password a user")
    if sec.user is not None and not re.match(r"^[^:\s]{1,64}$", sec.user):
        raise ValueError(f"{_flag('user', serving)}: 1..64 characters, no ':' or spaces")
    if sec.password is not None and not 0 < len(sec.password) <= 256:
        raise ValueError("the password must have 1..256 characters")
    if sec.users_file is not None:
        users_in(sec.users_file)
    endpoints = [*listen, *connect]
    tls_used = any(_proto(e) in ENCRYPTED for e in endpoints)
    tls_given = sec.tls_cert or sec.tls_ca or sec.mtls
    if tls_given and not tls_used:
        raise ValueError("TLS settings are given but no endpoint is tls/ or quic/ (e.g. tls/127.0.0.1:7447): "
                         "nothing would be encrypted")
    if serving:
        if sec.mtls and sec.tls_ca is None:
            raise ValueError("--mtls needs --tls-ca (the CA that signed the clients' certificates)")
        if any(_proto(e) in ENCRYPTED for e in listen) and sec.tls_cert is None:
            raise ValueError("a tls/ or quic/ --listen endpoint needs --tls-cert and --tls-key")
    elif tls_used and sec.tls_ca is None:
        raise ValueError("a tls/ or quic/ endpoint needs tls_ca (the CA that signed the server's certificate)")


def _flag(name: str, serving: bool) -> str:
    if not serving:
        return name
    return {"users_file": "--users", "config_file": "--zenoh-config"}.get(name, "--" + name.replace("_", "-"))


def _check_file(path: str, flag: str, pem: bool) -> None:
    try:
        st = os.stat(path)
    except OSError as err:
        raise ValueError(f"{flag} {path}: {err.strerror or err}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{flag} {path}: not a regular file")
    if st.st_size > MAX_FILE:
        raise ValueError(f"{flag} {path}: {st.st_size} bytes (at most {MAX_FILE}); not a certificate or key file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(MAX_FILE)
    except OSError as err:
        raise ValueError(f"{flag} {path}: {err.strerror or err}") from None
    if pem and b"-----BEGIN " not in head:
        raise ValueError(f"{flag} {path}: not a PEM file (expected -----BEGIN ...; see docs/live.md for the "
                         f"openssl commands that make them)")


def users_in(path: str) -> list[str]:
    """The user names of a users' file (``user:password`` per line, as Zenoh reads it); ValueError with
    FILE:LINE on a line that is not one."""
    names = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for n, line in enumerate(fh, 1):
            text = line.rstrip("\n")
            if not text.strip():
                continue
            user, sep, password = text.partition(":")
            if not sep or not user or not password or any(c.isspace() for c in user):
                raise ValueError(f"{path}:{n}: expected user:password (a user name without spaces, a colon, "
                                 f"the password)")
            names.append(user)
    if not names:
        raise ValueError(f"{path}: no user:password line; nobody could connect")
    return names


def _proto(endpoint: str) -> str:
    m = ENDPOINT_HOST_RE.match(endpoint)
    return m.group("proto") if m else ""


def is_loopback(endpoint: str) -> bool:
    """An endpoint that only this machine can reach: 127.0.0.0/8, ::1, localhost, a unix socket."""
    m = ENDPOINT_HOST_RE.match(endpoint)
    if m is None:
        return False
    if m.group("proto") in LOCAL_ONLY:
        return True
    addr = m.group("addr")
    host = addr.rsplit(":", 1)[0] if ":" in addr else addr
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False      # a host name: it may resolve to anything


def exposure(sec: Security, listen: Sequence[str], connect: Sequence[str]) -> list[str]:
    """serve's endpoints that reach beyond this machine without both authentication and encryption,
    each with why (empty: nothing to refuse)."""
    out = []
    for flag, endpoints in (("--listen", listen), ("--connect", connect)):
        for e in endpoints:
            if is_loopback(e):
                continue
            if _proto(e) not in ENCRYPTED:
                out.append(f"{flag} {e} is not encrypted (use tls/ or quic/ with --tls-cert, --tls-key)")
            elif flag == "--listen" and not sec.authenticates:
                out.append(f"{flag} {e} lets any peer in (give --users FILE or --mtls)")
            elif flag == "--connect" and sec.tls_ca is None:
                out.append(f"{flag} {e} does not verify whom it connects to (give --tls-ca)")
    return out


def access_control(keys: Keys) -> dict[str, Any]:
    """Zenoh's ACL for a served hand: default deny; peers may put commands, subscribe to the state and
    query the info (its own, or ``handctl/*/info`` to list the hands), and nothing else; the
    server may publish its state, answer for its info and declare its own subscribers."""
    cmds = [keys.pose, keys.play]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": "commands_in", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": cmds},
            {"id": "state_subscribe_in", "messages": ["declare_subscriber"], "flows": ["ingress"],
             "permission": "allow", "key_exprs": [keys.state]},
            {"id": "info_query_in", "messages": ["query"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [keys.info, "handctl/*/info"]},
            {"id": "state_out", "messages": ["put"], "flows": ["egress"], "permission": "allow",
             "key_exprs": [keys.state]},
            {"id": "info_out", "messages": ["reply", "declare_queryable"], "flows": ["egress"],
             "permission": "allow", "key_exprs": [keys.info]},
            {"id": "commands_declared_out", "messages": ["declare_subscriber"], "flows": ["egress"],
             "permission": "allow", "key_exprs": cmds},
        ],
        "subjects": [{"id": "every_peer"}],
        "policies": [{"rules": ["commands_in", "state_subscribe_in", "info_query_in", "state_out", "info_out",
                                "commands_declared_out"], "subjects": ["every_peer"]}],
    }


def zenoh_settings(sec: Security, serving: bool) -> dict[str, Any]:
    """The Zenoh config keys (``insert_json5`` paths) for these settings."""
    out: dict[str, Any] = {}
    tls: dict[str, Any] = {}
    if sec.tls_ca is not None:
        tls["root_ca_certificate"] = _abs(sec.tls_ca)
    if sec.tls_cert is not None and sec.tls_key is not None:
        if serving:
            tls["listen_certificate"], tls["listen_private_key"] = _abs(sec.tls_cert), _abs(sec.tls_key)
        tls["connect_certificate"], tls["connect_private_key"] = _abs(sec.tls_cert), _abs(sec.tls_key)
    if (sec.mtls if serving else sec.tls_cert is not None):
        tls["enable_mtls"] = True
    for key, value in tls.items():
        out[f"transport/link/tls/{key}"] = value
    if sec.user is not None:
        out["transport/auth/usrpwd/user"] = sec.user
        out["transport/auth/usrpwd/password"] = sec.password
    if sec.users_file is not None:
        out["transport/auth/usrpwd/dictionary_file"] = _abs(sec.users_file)
    return out


def _abs(path: str) -> str:
    return str(Path(path).resolve())
