"""The session on the clinic's hand: plan it, start it in a worker, control it, follow it, import it.

One hand, one writer: the clinic runs one session at a time and refuses a second with the name of
the one running; a real port is also locked by the session's own bus (the port lock of ``play``),
so a terminal ``handctl session`` on the same port is refused as well. The session's log is
imported when it starts (its row then exists for notes) and again when it ends; the status the
worker sends is kept for the live view with a version number that changes with each update.
"""
from __future__ import annotations

import collections
import contextlib
import datetime as _dt
import io
import secrets
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.clinic import records
from controller.clinic.db import Database
from controller.clinic.importer import import_log
from controller.clinic.users import record
from controller.clinic.worker import RunSpec, SessionWorker
from controller.errors import UserError
from controller.formats.filenames import safe_stem

STOP_WAIT_S = 60.0
EVENT_KINDS = ("reversal", "pause", "resume", "skip", "stop", "fault", "session_end", "rep")


@dataclass
class Preview:
    """The plan of a session as ``session --check`` prints it, and the files it would run."""

    lines: list[str]
    script_path: str
    profile_path: str
    script_name: str
    reps: int
    planned_s: float


@dataclass
class Running:
    """One session under way (or just ended), as the live view shows it."""

    patient_id: int
    patient_code: str
    script: str
    who: str
    log_file: str
    worker: SessionWorker | None = None
    session_id: int | None = None
    status: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    version: int = 0
    events: collections.deque[dict[str, Any]] = field(default_factory=lambda: collections.deque(maxlen=50))
    lines: list[str] = field(default_factory=list)
    ended: bool = False
    exit_code: int | None = None
    message: str = ""
    end_reason: str = ""
    started_wall: float = field(default_factory=time.time)

    def snapshot(self) -> dict[str, Any]:
        """What the live view's stream sends."""
        return {"version": self.version, "status": self.status, "ended": self.ended, "end_reason": self.end_reason,
                "message": self.message, "session_id": self.session_id, "script": self.script,
                "events": list(self.events)[-8:], "thresholds": self.info.get("thresholds_by_joint", {})}


class Runs:
    """The clinic's hand and the one session on it."""

    def __init__(self, db: Database, files: str | Path, hand: str | None, port: str | None = None,
                 protocol: str | None = None, baud: int | None = None, calibration: str | None = None,
                 sim_faults: str | None = None, status_hz: float = 20.0) -> None:
        self.db = db
        self.files = Path(files)
        self.hand = hand
        self.port, self.protocol, self.baud, self.calibration = port, protocol, baud, calibration
        self.sim_faults = sim_faults
        self.status_hz = status_hz
        self._lock = threading.Lock()
        self.current: Running | None = None
        self.changed = threading.Condition()

    @property
    def logs(self) -> Path:
        return self.files / "logs"

    # -- the plan -------------------------------------------------------------------------------
    def preview(self, patient_id: int, script_id: int, speed: float | None = None) -> Preview:
        from controller.rehab.runner import SessionOptions, describe_plan, prepare

        patient = records.patient(self.db, patient_id)
        profile = records.current_profile(self.db, patient_id)
        if profile is None:
            raise UserError("this patient has no profile yet; write one first")
        script = records.script(self.db, script_id)
        profile_path = records.run_file(self.files, "profiles", str(patient["code"]), str(profile["yaml"]))
        script_path = records.run_file(self.files, "scripts", str(script["name"]), str(script["yaml"]))
        out = io.StringIO()
        prep = prepare(SessionOptions(script=script_path, profile=profile_path, hand=self.hand, speed=speed), out)
        describe_plan(prep, out)
        lines = [self.shown(line) for line in out.getvalue().splitlines() if line.strip()]
        return Preview(lines, script_path, profile_path, prep.script.name, len(prep.plan.reps), prep.plan.planned_s)

    def shown(self, text: str) -> str:
        """A message as a page shows it: the clinic's own folder left out of file names."""
        return text.replace(str(self.files.resolve()) + "/", "").replace(str(self.files) + "/", "")

    # -- starting and controlling ---------------------------------------------------------------
    def busy(self) -> str | None:
        run = self.current
        if run is None or run.ended:
            return None
        started = _dt.datetime.fromtimestamp(run.started_wall).strftime("%H:%M")
        return (f"the hand is busy: session {run.script!r} for patient {run.patient_code} is running "
                f"(started {started} by {run.who})")

    def start(self, patient_id: int, script_id: int, who: str, speed: float | None = None) -> Running:
        with self._lock:
            busy = self.busy()
            if busy is not None:
                raise UserError(busy)
            preview = self.preview(patient_id, script_id, speed)
            patient = records.patient(self.db, patient_id)
            if patient["archived"]:
                raise UserError("this patient is archived; restore the patient to run a session")
            self.logs.mkdir(parents=True, exist_ok=True)
            stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            log_file = str(self.logs / f"{safe_stem(preview.script_name)}-{stamp}-{secrets.token_hex(3)}.jsonl")
            run = Running(patient_id, str(patient["code"]), preview.script_name, who, log_file)
            spec = RunSpec(script=preview.script_path, profile=preview.profile_path, log_file=log_file, hand=self.hand,
                           port=self.port, protocol=self.protocol, baud=self.baud, calibration=self.calibration,
                           speed=speed, sim_faults=self.sim_faults, status_hz=self.status_hz)
            run.worker = SessionWorker(spec, lambda message: self._message(run, message))
            self.current = run
            try:
                run.worker.start()
            except BaseException as err:
                run.ended = True
                run.message = self.shown(str(err))
                self.current = None
                raise UserError(self.shown(str(err))) from None
            record(self.db, who, "session.start", f"session {run.session_id}",
                   f"patient {patient_id}, script {preview.script_name}")
            return run

    def control(self, action: str, who: str) -> None:
        run = self.current
        if run is None or run.ended or run.worker is None:
            raise UserError("no session is running")
        words = {"pause": "pause_on", "resume": "resume", "skip": "skip", "stop": "stop"}
        if action not in words:
            raise UserError(f"unknown action {action!r}")
        run.worker.request(words[action])
        record(self.db, who, f"session.{action}", f"session {run.session_id}")

    def _message(self, run: Running, message: tuple[Any, ...]) -> None:
        """The worker's pipe thread: one message from the child."""
        kind = message[0]
        if kind == "status":
            run.status = message[1]
        elif kind == "started":
            info = dict(message[2])
            servos, thresholds = info.get("servos", {}), info.get("thresholds", {})
            info["thresholds_by_joint"] = {servos[k]: v for k, v in thresholds.items() if k in servos}
            run.info = info
            try:
                run.session_id = import_log(self.db, message[1], run.who, running=True).session_id
            except UserError as err:
                run.lines.append(self.shown(str(err)))
        elif kind == "event":
            event = message[1]
            if event.get("event") in EVENT_KINDS:
                run.events.append(event)
            if event.get("event") == "session_end":
                run.end_reason = str(event.get("reason", ""))
        elif kind == "line":
            run.lines.append(self.shown(str(message[1])))
            del run.lines[:-200]
        elif kind == "done":
            run.exit_code, run.message = int(message[1]), self.shown(str(message[2]))
            self._finish(run)
        run.version += 1
        with self.changed:
            self.changed.notify_all()

    def _finish(self, run: Running) -> None:
        try:
            imported = import_log(self.db, run.log_file, run.who, running=False)
            run.session_id = imported.session_id
        except UserError as err:
            run.message = run.message or self.shown(str(err))
        run.ended = True
        record(self.db, run.who, "session.end", f"session {run.session_id}", run.end_reason or f"exit {run.exit_code}")

    def shutdown(self, wait_s: float = STOP_WAIT_S) -> None:
        """Stop a running session (its ramp to rest) and wait for it; then let the worker go."""
        run = self.current
        if run is None or run.worker is None or run.ended:
            return
        with contextlib.suppress(UserError):
            run.worker.request("stop")
        run.worker.wait(wait_s)
        run.worker.close()     # if it still runs, the closed pipe ends it as a hang-up would
        run.worker.wait(10.0)
