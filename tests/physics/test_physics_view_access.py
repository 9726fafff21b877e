"""The 3D view answers loopback names only: a foreign ``Host`` (DNS rebinding) or ``Origin`` (a
cross-site websocket) is HTTP 403 for the page and the websocket alike, unless the name was allowed
with ``--view-allow-host``; raw HTTP requests against the local server."""
from __future__ import annotations

import argparse
import base64
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller.commands._flags import view_access
from controller.errors import UserError
from controller.physics.access import ViewAccess, host_name

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hand.yaml"


# ------------------------------------------------------------------------------ the rule alone
@pytest.mark.parametrize(("hosts", "origins", "ok"), [
    (["127.0.0.1:8080"], [], True),
    (["localhost:8080"], ["http://localhost:8080"], True),
    (["[::1]:8080"], ["http://[::1]:8080"], True),
    (["LOCALHOST:8080"], ["HTTP://127.0.0.1:8080"], True),
    (["127.0.0.1:8080"], ["http://127.0.0.1:8080"], True),
    (["evil.example:8080"], [], False),                        # DNS rebinding: the page's own name
    (["evil.example"], [], False),
    (["127.0.0.1:8080"], ["http://evil.example"], False),       # a cross-site websocket
    (["127.0.0.1:8080"], ["http://evil.example:8080"], False),
    (["127.0.0.1:8080"], ["null"], False),                      # a sandboxed frame, a file: page
    (["127.0.0.1:8080"], ["https://127.0.0.1:8080"], False),
    (["127.0.0.1:8080"], ["http://127.0.0.1:8081"], False),     # another local service's page
    (["127.0.0.1:8080"], ["http://127.0.0.1:8080", "http://127.0.0.1:8080"], False),
    (["127.0.0.1:9090"], [], False),                            # another port
    (["127.0.0.1"], [], False),                                 # port 80 implied
    (["::1:8080"], [], False),
    (["127.0.0.1:8080:8080"], [], False),
    (["127.0.0.1.evil.example:8080"], [], False),
    (["127.0.0.1:8080", "evil.example:8080"], [], False),       # two Host headers
    ([], [], False),                                            # none
])
def test_only_loopback_names_with_the_views_port_pass(hosts, origins, ok) -> None:
    assert (ViewAccess().refusal(hosts, origins, 8080) is None) is ok


def test_an_allowed_name_passes_and_nothing_else_is_loosened() -> None:
    access = view_access(["MyHost.local", "myhost.local", "[FE80::1]"])
    assert access.extra == ("myhost.local", "[fe80::1]")
    assert access.refusal(["myhost.local:8080"], ["http://myhost.local:8080"], 8080) is None
    assert access.refusal(["[fe80::1]:8080"], [], 8080) is None
    assert access.refusal(["evil.example:8080"], [], 8080) == "Host"
    assert access.refusal(["myhost.local:8080"], ["http://evil.example:8080"], 8080) == "Origin"


@pytest.mark.parametrize("name", ["*", "evil.example:8080", "http://evil.example", "a b", "", "x" * 300,
                                  "-evil", "evil..example", "[not-v6]"])
def test_a_bad_allow_host_name_is_one_line(name: str) -> None:
    with pytest.raises(UserError, match="--view-allow-host"):
        host_name(name)


# ------------------------------------------------------------------------- against the server
pytest.importorskip("viser", reason="the [view] extra (viser) is not installed")
pytest.importorskip("mujoco", reason="the [view] extra (mujoco) is not installed")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ask(port: int, host: str, origin: str | None = None, websocket: bool = False) -> tuple[int, str]:
    """One raw HTTP/1.1 request to the view: its status code and its headers."""
    lines = ["GET / HTTP/1.1", f"Host: {host}"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    if websocket:
        import viser

        lines += ["Upgrade: websocket", "Connection: Upgrade", "Sec-WebSocket-Version: 13",
                  f"Sec-WebSocket-Key: {base64.b64encode(os.urandom(16)).decode()}",
                  f"Sec-WebSocket-Protocol: viser-v{viser.__version__}"]
    else:
        lines.append("Connection: close")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    head = data.split(b"\r\n\r\n", 1)[0].decode("latin-1")
    return int(head.split()[1]), head


@pytest.fixture(scope="module")
def viewer() -> Iterator[object]:
    """One live view of the default hand, as `play --view` opens it, with myhost.local allowed."""
    from controller.commands._flags import open_live_view
    from controller.play.config import load_play_setup

    args = argparse.Namespace(view=True, view_port=_free_port(), view_allow_host=["myhost.local"])
    live = open_live_view(args, load_play_setup(HAND), "handctl test")
    assert live is not None
    try:
        yield live.viewer
    finally:
        live.close()


def test_the_page_and_the_websocket_answer_loopback_names(viewer) -> None:
    port = viewer.port
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}", f"myhost.local:{port}"):
        assert _ask(port, host)[0] == 200, host
    status, head = _ask(port, f"127.0.0.1:{port}", f"http://127.0.0.1:{port}", websocket=True)
    assert status == 101, head
    assert _ask(port, f"localhost:{port}", f"http://localhost:{port}", websocket=True)[0] == 101


@pytest.mark.parametrize(("host", "origin", "websocket"), [
    ("evil.example:{port}", None, False),                      # DNS rebinding: the page
    ("evil.example:{port}", "http://evil.example:{port}", True),   # DNS rebinding: the websocket
    ("127.0.0.1:{port}", "http://evil.example", True),          # a cross-site websocket
    ("127.0.0.1:{port}", "http://evil.example", False),
    ("127.0.0.1:{port}", "null", True),
    ("127.0.0.1:1", None, False),
])
def test_a_foreign_host_or_origin_is_403_before_viser_sees_it(viewer, host, origin, websocket) -> None:
    port = viewer.port
    status, head = _ask(port, host.format(port=port), origin.format(port=port) if origin else None, websocket)
    assert status == 403, head
    assert "\nserver:" not in head.lower(), head            # nothing about the server in what a peer sees


def test_view_says_where_it_listens_and_refuses_a_foreign_host(tmp_path: Path) -> None:
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "controller", "view", str(ROOT / "gestures" / "one.yaml"),
                             "--port", str(port), "--for", "60", "--allow-host", "myhost.local"],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert line.startswith("handctl: view of one (") and f"at http://127.0.0.1:{port}/" in line, line
        assert f"http://myhost.local:{port}/" in line, line
        deadline = time.monotonic() + 30
        while True:
            try:
                assert _ask(port, f"127.0.0.1:{port}")[0] == 200
                break
            except OSError:
                assert time.monotonic() < deadline, "view did not serve"
                time.sleep(0.2)
        assert _ask(port, f"myhost.local:{port}")[0] == 200
        assert _ask(port, f"evil.example:{port}")[0] == 403
        assert _ask(port, f"127.0.0.1:{port}", "http://evil.example", websocket=True)[0] == 403
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
    assert proc.returncode == 0


@pytest.mark.parametrize(("flags", "words"), [
    (["--allow-host", "*"], "--view-allow-host"),
    (["--for", "1e308"], "--for"),
    (["--speed", "nan"], "--speed"),
    (["--port", "70000"], "--port"),
])
def test_view_refuses_bad_flags_in_one_line(capsys, flags, words) -> None:
    from controller.cli import main

    assert main(["view", str(ROOT / "gestures" / "one.yaml"), *flags]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


def test_a_viser_the_check_cannot_hook_is_refused_not_served_unchecked(monkeypatch) -> None:
    import viser.infra._infra as infra

    from controller.physics.access import import_viser

    monkeypatch.setattr(infra, "websockets", object())      # a viser built some other way
    with pytest.raises(UserError, match="refusing to serve it"):
        import_viser()
