"""Suite-wide guards: a test that leaves a servo bus open or a child process (an emulator) running fails.

Modelled on python-can's fixture that fails tests leaking a bus. Each test is compared with the state
just before it ran, so module- or session-scoped fixtures that start an emulator before a test and
stop it after are fine; whatever such a fixture leaks is caught once at the end of the session.
Leaked buses are closed and leaked processes stopped, so one leak does not cascade into other tests.
"""
from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller.bus.base import live_buses

# MuJoCo picks its OpenGL backend once, when first imported: offscreen EGL for the video tests
# (`render --video` sets the same default itself; without EGL they test the matplotlib fallback).
os.environ.setdefault("MUJOCO_GL", "egl")

# Helper processes that the standard library keeps for the whole session on purpose.
_HELPERS = ("resource_tracker", "forkserver", "semaphore_tracker")
_GRACE_S = 2.0


def _children() -> dict[int, str]:
    """Live (non-zombie) child processes of this process: pid -> command line."""
    pid = os.getpid()
    kids: set[int] = set()
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return {}
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as fh:
                kids.update(int(x) for x in fh.read().split())
        except OSError:
            continue
    out: dict[int, str] = {}
    for kid in kids:
        try:
            with open(f"/proc/{kid}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
            if state == "Z":
                continue
            with open(f"/proc/{kid}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        if any(h in cmd for h in _HELPERS):
            continue
        out[kid] = cmd
    return out


def _reap(pids: set[int]) -> None:
    for pid in pids:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


def _leftovers(before_pids: set[int]) -> dict[int, str]:
    """New children still alive after a grace period (an emulator's stop may take a moment)."""
    deadline = time.monotonic() + _GRACE_S
    while True:
        new = {pid: cmd for pid, cmd in _children().items() if pid not in before_pids}
        if not new or time.monotonic() > deadline:
            return new
        _reap(set(new))
        time.sleep(0.02)


def _stop(procs: dict[int, str]) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in procs:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        time.sleep(0.2)
        _reap(set(procs))


def _check(before_buses: set[int], before_pids: set[int], where: str) -> None:
    leaked_buses = [b for b in live_buses() if id(b) not in before_buses]
    for bus in leaked_buses:
        bus.close()
    leaked_procs = _leftovers(before_pids)
    if leaked_procs:
        _stop(leaked_procs)
    problems = []
    if leaked_buses:
        names = ", ".join(f"{type(b).__name__}({getattr(b, 'port_name', '?')})" for b in leaked_buses)
        problems.append(f"left a servo bus open: {names} (close it, or use `with open_bus(...)`)")
    if leaked_procs:
        names = ", ".join(f"pid {pid} ({cmd[:60]})" for pid, cmd in leaked_procs.items())
        problems.append(f"left a child process running (an emulator?): {names}")
    if problems:
        pytest.fail(f"{where} " + "; ".join(problems), pytrace=False)


@pytest.fixture(autouse=True, scope="session")
def _no_leaks_at_session_end() -> Iterator[None]:
    before_pids = set(_children())
    yield
    _check(set(), before_pids, "the test session")


@pytest.fixture(autouse=True)
def _no_leaked_buses_or_processes() -> Iterator[None]:
    before_buses = {id(b) for b in live_buses()}
    before_pids = set(_children())
    yield
    _check(before_buses, before_pids, "this test")


@pytest.fixture
def break_on_call(monkeypatch: pytest.MonkeyPatch):
    """``break_on_call(cls, "method", n, error)``: ``cls.method`` raises ``error`` on its n-th call and
    works normally otherwise (a bug that shows only mid-run). Returns the call counter."""

    def arm(cls: type, name: str, n: int, error: BaseException) -> dict[str, int]:
        real = getattr(cls, name)
        calls = {"n": 0}

        def broken(self: object, *args: object, **kwargs: object) -> object:
            calls["n"] += 1
            if calls["n"] == n:
                raise error
            return real(self, *args, **kwargs)

        monkeypatch.setattr(cls, name, broken)
        return calls

    return arm


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository's root directory."""
    return Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def hand():
    """The default hand (configs/hand.yaml), loaded once."""
    from controller.model.hand import load_hand

    return load_hand(Path(__file__).resolve().parents[1] / "configs" / "hand.yaml")
