"""A session on the hand in a child process of the clinic, the way ``handctl serve`` runs its loop.

The child runs ``handctl session``'s own runner (the same loop, limits, log and endings) with the
clinic's controls, a status feed and every logged event passed up a pipe; the parent sends pause,
resume, skip and stop. Why a process: the web server's requests then share no GIL with the
realtime loop, and the session outlives a page that closes. If the parent dies (even by SIGKILL)
the pipe ends; the child then sends itself SIGHUP, so the session ends the one way a hung-up
terminal session ends (controller/play/ending.py): the loop's ramp to rest, then torque off or hold
as the hand's ``safety:`` says, and ``session_end`` with reason ``hung_up`` in the log.

Messages child → parent: ``("started", log_path, info)``, ``("status", dict)`` at ``status_hz``,
``("event", dict)`` for each logged event but traces, ``("line", text)`` for the runner's messages,
``("done", exit_code, message)``. Parent → child: ``("control", action)``.
"""
from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO, cast

from controller.errors import BusFault, UserError
from controller.rehab.executor import REQUESTS, Progress

STATUS_HZ = 20.0
START_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class RunSpec:
    """What the child needs to run one session (plain data: it crosses a process boundary)."""

    script: str
    profile: str
    log_file: str
    hand: str | None = None
    port: str | None = None
    protocol: str | None = None
    baud: int | None = None
    calibration: str | None = None
    speed: float | None = None
    sim_faults: str | None = None
    status_hz: float = STATUS_HZ
    env: dict[str, str] = field(default_factory=dict)


def progress_dict(p: Progress, plan_blocks: list[dict[str, Any]]) -> dict[str, Any]:
    """A ``Progress`` as JSON-ready data for the live view."""
    rep = p.rep
    out: dict[str, Any] = {
        "paused": p.paused, "stopping": p.stopping, "step": p.step_label, "session_s": round(p.session_s, 1),
        "remaining_s": round(p.remaining_s, 1), "fraction": round(p.fraction, 4), "reps_done": p.reps_done,
        "reps_planned": p.reps_planned, "reversals": p.reversals, "posture_deg": p.posture_deg,
        "feedback_deg": p.feedback_deg, "reached_deg": {j: list(v) for j, v in p.reached_deg.items()},
        "load": p.load, "t": round(time.time(), 3),
    }
    if rep is not None:
        block = plan_blocks[rep.block] if rep.block < len(plan_blocks) else {}
        per_set = block.get("reps_per_set", [])
        out.update(rep_index=rep.index, block=rep.block + 1, blocks=len(plan_blocks), block_name=rep.block_name,
                   set=rep.set, sets=block.get("sets", 0), rep=rep.rep,
                   reps_in_set=per_set[rep.set - 1] if rep.set - 1 < len(per_set) else 0)
    return out


class _Lines(io.TextIOBase):
    """The runner's text output as lines up the pipe."""

    def __init__(self, put: Callable[[tuple[Any, ...]], None]) -> None:
        self._put = put
        self._buf = ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self._buf += text
        while "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            line = line.strip("\r")
            if line.strip():
                self._put(("line", line))
        return len(text)


def _child_main(conn: Any, spec: RunSpec) -> None:
    """The child: the session on the main thread, the pipe's reader and the sender on two threads."""
    os.environ.update(spec.env)
    from controller.rehab.executor import Controls
    from controller.rehab.runner import SessionOptions, run_session

    outbox: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
    controls = Controls()
    latest: list[Progress | None] = [None]
    blocks: list[dict[str, Any]] = []
    sent_start = threading.Event()
    finished = threading.Event()

    def on_event(event: Any) -> None:           # the loop's thread: a queue put, nothing else
        kind = event.get("event")
        if kind in ("session_start", "session_resume") and not sent_start.is_set():
            blocks.extend(event.get("blocks", []))
            outbox.put(("started", spec.log_file, {"thresholds": event.get("thresholds", {}),
                                                   "servos": event.get("servos", {}), "bus": event.get("bus", ""),
                                                   "planned_reps": event.get("planned_reps", 0),
                                                   "planned_s": event.get("planned_s", 0)}))
            sent_start.set()
        if kind != "trace":
            outbox.put(("event", dict(event)))

    def on_status(p: Progress) -> None:         # the loop's thread: keep the newest only
        latest[0] = p

    def read_pipe() -> None:
        try:
            while True:
                kind, *body = conn.recv()
                if kind == "control" and body and body[0] in REQUESTS:
                    controls.request(body[0])
        except (EOFError, OSError):
            if not finished.is_set():
                # the clinic is gone: end as a hung-up terminal session does (ramp to rest, torque off)
                os.kill(os.getpid(), signal.SIGHUP)

    def send() -> None:
        period = 1.0 / spec.status_hz
        shown = None
        while True:
            try:
                item = outbox.get(timeout=period)
            except queue.Empty:
                item = ()
            p = latest[0]
            try:
                if p is not None and p is not shown:
                    shown = p
                    conn.send(("status", progress_dict(p, blocks)))
                if item is None:
                    return
                if item:
                    conn.send(item)
            except (OSError, ValueError):
                return

    reader = threading.Thread(target=read_pipe, name="clinic-pipe-in", daemon=True)
    sender = threading.Thread(target=send, name="clinic-pipe-out", daemon=True)
    reader.start()
    sender.start()
    lines = _Lines(outbox.put)
    opts = SessionOptions(script=spec.script, profile=spec.profile, port=spec.port, protocol=spec.protocol,
                          baud=spec.baud, hand=spec.hand, calibration=spec.calibration, speed=spec.speed,
                          sim_faults=spec.sim_faults, keys=False, controls=controls, on_status=on_status,
                          status_period_s=1.0 / spec.status_hz, on_event=on_event, log_file=spec.log_file)
    code, message = 1, ""
    try:
        code = run_session(opts, cast(TextIO, lines))
    except UserError as err:
        message = str(err)
    except BusFault as err:
        code, message = 3, f"bus fault, stopped safely: {err}"
    except BaseException as err:     # a bug: the loop made the hand safe; say what it was
        message = f"{type(err).__name__}: {err}"
    finished.set()
    signal.signal(signal.SIGHUP, signal.SIG_IGN)   # the run is over: a late hang-up has nothing to end
    outbox.put(("done", code, message))
    outbox.put(None)
    sender.join(timeout=5.0)


class SessionWorker:
    """The parent's side: start the child, send controls, receive its status and events."""

    def __init__(self, spec: RunSpec, on_message: Callable[[tuple[Any, ...]], None]) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.spec = spec
        self._conn, child = ctx.Pipe()
        self._child_conn = child
        self._proc = ctx.Process(target=_child_main, args=(child, spec), name="handctl-clinic-session", daemon=False)
        self._on_message = on_message
        self._lock = threading.Lock()
        self.started = threading.Event()
        self.done = threading.Event()
        self.exit_code: int | None = None
        self.message = ""
        self._reader = threading.Thread(target=self._read, name="clinic-session-pipe", daemon=True)

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def start(self) -> None:
        """Start the child; return once its session has begun (or raise what stopped it)."""
        self._proc.start()
        self._child_conn.close()
        self._reader.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.started.is_set() and not self.done.is_set():
            if time.monotonic() > deadline:
                self.kill()
                raise BusFault("the session did not start within a minute")
            self.started.wait(0.05)
        if not self.started.is_set():
            self._proc.join(timeout=10)
            raise UserError(self.message or f"the session ended before it began (exit {self.exit_code})")

    def _read(self) -> None:
        try:
            while True:
                message = self._conn.recv()
                if message[0] == "done":
                    self.exit_code, self.message = int(message[1]), str(message[2])
                self._on_message(message)      # before ``started`` is set: the caller finds the row made
                if message[0] == "started":
                    self.started.set()
                if message[0] == "done":
                    break
        except (EOFError, OSError):
            if self.exit_code is None:
                self.message = self.message or "the session's process ended without a word"
        finally:
            self.done.set()
            with contextlib.suppress(Exception):
                self._proc.join(timeout=10)

    def request(self, action: str) -> None:
        if action not in REQUESTS:
            raise ValueError(action)
        with self._lock:
            try:
                self._conn.send(("control", action))
            except (OSError, ValueError):
                raise UserError("the session has ended") from None

    def wait(self, timeout: float | None = None) -> bool:
        return self.done.wait(timeout)

    def kill(self) -> None:
        """Only for a child that never started: end its process."""
        with contextlib.suppress(Exception):
            self._proc.kill()
            self._proc.join(timeout=5)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._conn.close()
