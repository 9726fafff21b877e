"""Shared helpers for the clinic tests: files, a clinic app in-process, a clinic server as a process.

(A plain module, imported by the tests, rather than a conftest: test folders have no __init__.py.)"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
import urllib.parse
import urllib.request
from http.cookiejar import CookieJar
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
HAND = str(ROOT / "configs" / "hand.yaml")

# A short session: 4 reps of a fist at 300°/s, 0.1 s holds (a few seconds on the emulator).
SHORT = """\
name: short
speed: 300
hold: 0.1
rest: 0.1
blocks:
  - name: fist
    exercise: cycle
    to: full_fist
    reps: 2
    sets: 2
  - name: hook
    exercise: cycle
    to: hook
    reps: 2
"""
# Long enough to pause, resume and stop in the middle (40 reps, ~40 s if left alone).
LONG = """\
name: long
speed: 120
hold: 0.3
rest: 0.1
blocks:
  - name: fist
    exercise: cycle
    to: full_fist
    reps: 20
  - name: hook
    exercise: cycle
    to: hook
    reps: 20
"""


def profile(code: str, rom_max: float = 80) -> str:
    return textwrap.dedent(f"""\
        patient: {code}
        rom: {{"*": [0, {rom_max}], "*.pip": [0, 60], "*.dip": [0, 50]}}
        max_speed: 300
        load_reversal: {{threshold: 40%, hold: 0.2, reduce_to: 80%, stop_after: 5}}
        """)


def write(folder: Path, name: str, text: str) -> str:
    path = Path(folder) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def needs_web() -> None:
    pytest.importorskip("starlette", reason="the [clinic] extra (starlette) is not installed")
    pytest.importorskip("jinja2", reason="the [clinic] extra (jinja2) is not installed")
    pytest.importorskip("python_multipart", reason="the [clinic] extra (python-multipart >= 0.0.13) is not installed")
    pytest.importorskip("httpx", reason="httpx (Starlette's test client) is not installed: the [clinic-test] extra")


def make_app(tmp_path: Path, loopback: bool = True, user: tuple[str, str] | None = None,
             hosts: list[str] | None = None) -> tuple[Any, Any]:
    """The clinic app in-process (no server, no hand started) and its config: for page tests."""
    needs_web()
    from starlette.testclient import TestClient

    from controller.clinic import users
    from controller.clinic.pages import build_app
    from controller.clinic.runs import Runs
    from controller.clinic.schema import open_database
    from controller.clinic.web import ClinicConfig
    from controller.model.hand import load_hand

    tmp_path.mkdir(parents=True, exist_ok=True)
    db = open_database(str(tmp_path / "clinic.db"))
    if user is not None:
        users.add_user(db, user[0], user[1], admin=True)
    runs = Runs(db, tmp_path / "files", HAND)
    cfg = ClinicConfig(db=db, runs=runs, hand=load_hand(HAND), hosts=hosts or ["127.0.0.1", "localhost"], loopback=loopback)
    client = TestClient(build_app(cfg), base_url="http://127.0.0.1:8600", follow_redirects=False)
    return client, cfg


CSRF = re.compile(r'name="csrf" (?:value|content)="([^"]+)"')


def csrf_of(html: str) -> str:
    m = CSRF.search(html)
    assert m, "no CSRF token in the page"
    return m.group(1)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Served:
    """``handctl clinic serve`` as a process on a free loopback port; ``stop()`` ends it."""

    def __init__(self, tmp_path: Path, *args: str, db: str | None = None) -> None:
        self.port = free_port()
        self.db = db or str(tmp_path / "clinic.db")
        self.url = f"http://127.0.0.1:{self.port}"
        self.errfile = open(tmp_path / f"serve-{self.port}.err", "w+")
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen([sys.executable, "-m", "controller", "clinic", "serve", "--db", self.db,
                                      "--listen", f"127.0.0.1:{self.port}", "--hand", HAND, *args],
                                     stdout=subprocess.DEVNULL, stderr=self.errfile, cwd=tmp_path, env=env)
        self.jar = CookieJar()
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(self.jar))
        deadline = time.monotonic() + 60
        while True:
            assert self.proc.poll() is None, f"the clinic exited: {self.stderr}"
            assert time.monotonic() < deadline, f"the clinic did not start: {self.stderr}"
            try:
                with self.opener.open(self.url + "/", timeout=5) as reply:
                    if reply.status == 200:
                        break
            except OSError:
                time.sleep(0.2)

    @property
    def stderr(self) -> str:
        self.errfile.flush()
        self.errfile.seek(0)
        return self.errfile.read()

    def get(self, path: str) -> str:
        with self.opener.open(self.url + path, timeout=30) as reply:
            return reply.read().decode()

    def post(self, path: str, fields: dict[str, str]) -> str:
        data = urllib.parse.urlencode(fields).encode()
        request = urllib.request.Request(self.url + path, data=data, headers={"Origin": self.url})
        with self.opener.open(request, timeout=60) as reply:
            return reply.read().decode()

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        finally:
            self.errfile.close()

    def __enter__(self) -> Served:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(Exception):
                self.stop()
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if not self.errfile.closed:
            self.errfile.close()


def wait_for(predicate: Any, timeout: float = 30.0, what: str = "the condition") -> Any:
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def synthetic_log(path: Path, patient: str, reps: int, started: str = "2026-01-05T09:00:00+00:00",
                  script: str = "cpm-fist", end: str | None = "completed", done: int | None = None,
                  reversals: int = 0, rom_hi: float = 60.0, traces: bool = True) -> Path:
    """A session log written with the session's own writer: ``reps`` reps of which ``done`` completed,
    one trace second per rep, ``reversals`` reversal events, a ``session_end`` with ``end`` (None: killed)."""
    from controller.names import CHANNELS
    from controller.rehab.log import FORMAT, VERSION, SessionLog

    joints = list(CHANNELS)           # a whole-hand exercise, as cpm-fist's reps are
    done = reps if done is None else done
    with SessionLog(path, fsync=False) as log:
        log.write({"event": "session_start", "format": FORMAT, "version": VERSION, "started": started,
                   "script": f"sessions/{script}.yaml", "script_sha256": "a" * 64, "script_name": script,
                   "profile": f"profiles/{patient}.yaml", "profile_sha256": "b" * 64, "patient": patient,
                   "hand": "configs/hand.yaml", "hand_sha256": "c" * 64, "speed_factor": 1.0, "bus": "test",
                   "planned_reps": reps, "planned_s": reps * 2.0, "timer_s": None,
                   "blocks": [{"index": 0, "name": "cpm", "kind": "cycle", "sets": 1, "reps_per_set": [reps],
                               "cut_by_timer": 0}],
                   "servos": {str(i + 1): c for i, c in enumerate(CHANNELS)}, "thresholds": {"5": 0.25},
                   "notices": [], "next_rep": 0, "elapsed_s": 0.0, "wall": 1.0})
        t = 0.0
        for i in range(reps):
            where = {"rep_index": i, "block": 0, "block_name": "cpm", "set": 1, "rep": i + 1}
            log.write({"event": "rep_start", **where, "session_s": t})
            if traces:
                log.write({"event": "trace", "rep_index": i, "block": 0, "t": [t + k / 10 for k in range(10)],
                           "load": {j: [0.1] * 10 for j in joints}, "deg": {j: [30.0] * 10 for j in joints}})
            if i < reversals:
                log.write({"event": "reversal", "servo": 5, "joint": "index.pip", "angle_deg": 40.0,
                           "commanded_deg": 41.0, "load": 0.3, "threshold": 0.25, "in_a_row": 1, "session_s": t + 1,
                           "rep_index": i, "block_name": "cpm", "set": 1, "rep": i + 1})
            rep = {"event": "rep", **where, "completed": i < done, "t_start": t, "t_end": t + 2.0,
                   "rom_fraction": 1.0, "speed_dps": 30.0,
                   "target_deg": {j: [0.0, rom_hi] for j in joints},
                   "rom_deg": {j: [0.5 + k % 3, rom_hi - 1.0 - k % 3 + i * 0.001] for k, j in enumerate(joints)},
                   "peak_load": {j: 0.12 for j in joints}, "reversals": int(i < reversals), "pauses": 0, "faults": [],
                   "motion_s": 1.5, "hold_s": 0.4, "rest_s": 0.1}
            if i >= done:
                rep["reason"] = "stopped"
            log.write(rep)
            t += 2.0
        if end is not None:
            log.write({"event": "session_end", "reason": end, "reps_completed": done, "next_rep": reps,
                       "session_s": t})
    return path
