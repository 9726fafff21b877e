"""Shared bits of the live tests: the shipped hand, reading servos back through the vendor SDK,
collecting states, and the zenoh skip."""
from __future__ import annotations

import csv
import importlib.util
import secrets
import shutil
import socket
import subprocess
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "configs" / "hand.yaml"
IDS = tuple(range(1, 16))
TORQUE_ENABLE = 64          # XL330 control table (Protocol 2.0)

needs_zenoh = pytest.mark.skipif(importlib.util.find_spec("zenoh") is None,
                                 reason="eclipse-zenoh (the [net] extra) is not installed")
needs_openssl = pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl makes the test certificates")


def sdk_torque(port: str, ids: Sequence[int] = IDS, asks: int = 5) -> dict[int, int | None]:
    """Torque Enable of each servo, read through dynamixel-sdk (None: no reply to any of ``asks``).

    The SDK waits about 34 ms for a reply, a real servo's latency; on a loaded machine the emulator's
    process can be scheduled later than that, so a read that got no reply is asked again (a reply's
    value is never assumed)."""
    from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

    ph = PortHandler(port)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    try:
        pk = PacketHandler(2.0)
        out: dict[int, int | None] = {}
        for sid in ids:
            out[sid] = None
            for _ in range(asks):
                value, comm, _ = pk.read1ByteTxRx(ph, sid, TORQUE_ENABLE)
                if comm == COMM_SUCCESS:
                    out[sid] = value
                    break
        return out
    finally:
        ph.closePort()


class States:
    """Every state a hand reports, and a way to wait for one that satisfies a condition."""

    def __init__(self) -> None:
        self.items: list = []
        self._cond = threading.Condition()

    def __call__(self, state) -> None:
        with self._cond:
            self.items.append(state)
            self._cond.notify_all()

    def wait_for(self, pred: Callable[[object], bool], timeout: float = 30.0):
        """The first state (from now on or already seen since ``start``) for which ``pred`` holds."""
        with self._cond:
            seen = 0
            while True:
                for s in self.items[seen:]:
                    if pred(s):
                        return s
                seen = len(self.items)
                if not self._cond.wait(timeout):
                    raise AssertionError("no such state came")

    def count(self) -> int:
        with self._cond:
            return len(self.items)


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Served:
    """``handctl serve`` in a process of its own on an emulator of the test's, on loopback."""

    def __init__(self, tmp_path: Path, *args: str, name: str = "h1", emulator: object = None,
                 env: dict[str, str] | None = None, endpoint: str | None = None) -> None:
        self.tmp_path = tmp_path
        self.args = args
        self.name = name
        self.emu = emulator
        self.endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
        self.stats_path = tmp_path / f"serve-{name}.json"
        self.lines: list[str] = []
        self._ready = threading.Event()
        self.proc = None

    def __enter__(self) -> Served:
        import subprocess
        import sys

        cmd = [sys.executable, "-m", "controller", "serve", "--name", self.name, "--listen", self.endpoint,
               "--port", self.emu.port, "--stats", str(self.stats_path), *self.args]
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._ready.wait(60) or self.proc.poll() is not None:
            self.stop()
            raise AssertionError("serve did not come up:\n" + "".join(self.lines))
        return self

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            if "handctl: serving" in line:
                self._ready.set()
        self._ready.set()

    def stop(self, sig: int | None = None) -> int:
        import signal

        if self.proc.poll() is None:
            self.proc.send_signal(sig or signal.SIGTERM)
        code = self.proc.wait(timeout=60)
        self._reader.join(timeout=10)
        return code

    def stats(self) -> dict:
        import json

        return json.loads(self.stats_path.read_text())

    @property
    def stderr(self) -> str:
        return "".join(self.lines)

    def __exit__(self, *exc: object) -> None:
        self.stop()


class RawClient:
    """A bare Zenoh peer on the served hand's keys: raw payloads out, parsed states in. ``token`` is
    a client token of its own for ``command`` (raw ``pose.put`` payloads carry none unless written in)."""

    def __init__(self, endpoint: str, name: str = "h1", security: object = None, wait: bool = True) -> None:
        import json

        from controller.live.net import open_session
        from controller.live.wire import Keys

        self.keys = Keys(name)
        self.token = secrets.token_urlsafe(24)
        self.session = open_session(connect=[endpoint], security=security)
        self.raw: list[bytes] = []
        self.states = States()
        def on_state(sample: object) -> None:
            data = sample.payload.to_bytes()
            self.raw.append(data)
            self.states(json.loads(data))

        self._sub = self.session.declare_subscriber(self.keys.state, on_state)
        import zenoh

        # blocking, not dropping, when the link is congested: every message sent is one the server sees
        block = zenoh.CongestionControl.BLOCK
        self.pose = self.session.declare_publisher(self.keys.pose, congestion_control=block)
        self.play = self.session.declare_publisher(self.keys.play, congestion_control=block)
        if wait:
            self.states.wait_for(lambda s: True)

    def command(self, message: dict, key: str = "pose", token: str | None = None) -> None:
        """``message`` with this client's token (or ``token``) as JSON on cmd/pose (or cmd/play)."""
        import json

        payload = json.dumps({**message, "token": token or self.token}).encode()
        (self.pose if key == "pose" else self.play).put(payload)

    def close(self) -> None:
        self.session.close()

    def __enter__(self) -> RawClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# one of each kind of malformed command, with the kind serve counts it as (the last: a 10 MB payload)
MALFORMED = [
    ("not_json", b"{joints: index.mcp}"),
    ("not_object", b"[1, 2, 3]"),
    ("unknown_channel", b'{"joints": {"index.knuckle": 10}}'),
    ("bad_value", b'{"joints": {"index.mcp": NaN}}'),
    ("bad_value", b'{"joints": {"index.mcp": 1e308}}'),
    ("bad_value", b'{"joints": {"index.mcp": "ten"}}'),
    ("unknown_field", b'{"joints": {"index.mcp": 10}, "speed": 3}'),
    ("too_large", b'{"joints": {"index.mcp": 10}, "pad": "' + b"x" * (10 * 1024 * 1024) + b'"}'),
]


def make_certs(where: Path, ca_name: str = "ca") -> dict[str, str]:
    """A CA, a server certificate for localhost / 127.0.0.1 and a client certificate (CN policy), made
    with openssl as docs/live.md shows; ``{ca, ca_key, server, server_key, client, client_key}``."""
    where.mkdir(parents=True, exist_ok=True)
    out = {k: str(where / f"{ca_name}-{k}.pem") for k in ("ca", "ca_key", "server", "server_key", "client",
                                                           "client_key")}

    def run(*cmd: str) -> None:
        subprocess.run(["openssl", *cmd], check=True, capture_output=True, cwd=where)

    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    run("req", "-x509", *ec, "-keyout", out["ca_key"], "-out", out["ca"], "-days", "2", "-subj", "/CN=handctl test CA")
    for who, subj, ext in (("server", "/CN=localhost", "subjectAltName=DNS:localhost,IP:127.0.0.1"),
                           ("client", "/CN=policy", "subjectAltName=DNS:policy\nextendedKeyUsage=clientAuth")):
        csr, extfile = where / f"{ca_name}-{who}.csr", where / f"{ca_name}-{who}.ext"
        extfile.write_text(ext + "\n")
        run("req", *ec, "-keyout", out[f"{who}_key"], "-out", str(csr), "-subj", subj)
        run("x509", "-req", "-in", str(csr), "-CA", out["ca"], "-CAkey", out["ca_key"], "-CAcreateserial",
            "-out", out[who], "-days", "2", "-extfile", str(extfile))
    return out
