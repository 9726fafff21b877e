"""`handctl session`: load, check, plan, then run a session on the realtime loop, logging every rep.

The runner wires the parts together and owns the terminal: the notices (what the profile limits), a
live progress line (block, set, rep, time left, a bar), keys (p pause/resume, s skip block, q stop)
and signals (SIGUSR1 pause/resume, SIGUSR2 skip; SIGINT/SIGTERM/SIGHUP/SIGQUIT end the run the one
way of controller/play/ending.py: ramp to rest, torque off, the log's ``session_end`` with the
ending as its reason, its exit code). A
resumed session (``--resume LOG``) appends to the same log after checking that the script and profile
are byte-for-byte the ones the log was started with (sha256).
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import os
import select
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO, cast

from controller.errors import BusFault, UserError
from controller.formats.filenames import safe_stem
from controller.rehab.events import Event, EventKind, Fault, Rep, Reversal, SessionStart
from controller.rehab.executor import Controls, Progress, SessionSource, reversal_settings
from controller.rehab.limits import HandView
from controller.rehab.log import FORMAT, VERSION, LogContents, SessionLog, read_log, resume_point
from controller.rehab.planner import Plan, plan_session
from controller.rehab.profile import Profile, file_sha256, load_profile
from controller.rehab.script import SessionScript, load_script

if TYPE_CHECKING:
    from controller.model.hand import HandModel
    from controller.play.config import PlaySetup
    from controller.play.ending import SignalEndings
    from controller.play.loop import LoopConfig, LoopResult, RealtimeLoop

BAR_WIDTH = 24


@dataclass
class SessionOptions:
    script: str | None
    profile: str | None
    port: str | None = None
    protocol: str | None = None
    baud: int | None = None
    hand: str | None = None
    calibration: str | None = None
    log_dir: str = "logs"
    resume: str | None = None
    speed: float | None = None
    rate: float | None = None
    check: bool = False
    sim_faults: str | None = None
    keys: bool = True
    bench: bool = False          # servos not strung with tendons: no slack check
    # --view: opens the live 3D view (setup, title) -> controller.physics.viewer.LiveView; the session
    # command passes it in (rehab sits below the commands and does not import them)
    view: Callable[[Any, str], Any] | None = None
    # A program that drives the session itself (the clinic): its own controls (pause, resume, skip,
    # stop), a status feed every ``status_period_s`` (from the loop's thread: keep it quick), every event
    # as it is logged, and the path of a new log instead of one named in ``log_dir``.
    controls: Controls | None = None
    on_status: Callable[[Progress], None] | None = None
    status_period_s: float = 0.25
    on_event: Callable[[Event], None] | None = None
    log_file: str | None = None


@dataclass
class Prepared:
    script: SessionScript
    profile: Profile
    hand_model: HandModel
    plan: Plan
    resume_log: LogContents | None
    start_rep: int
    elapsed_s: float


def _note(text: str, stream: TextIO) -> None:
    print(text, file=stream)


def prepare(opts: SessionOptions, err: TextIO | None = None) -> Prepared:
    """Load everything, check the resume log, and plan; UserError on any bad input."""
    err = err if err is not None else sys.stderr
    from controller.model.hand import load_hand
    from controller.rehab.gestures import gesture_loader

    log = None
    script_path, profile_path, hand_path = opts.script, opts.profile, opts.hand
    speed = opts.speed
    if opts.resume is not None:
        log = read_log(opts.resume)
        for note in log.notes:
            _note(f"handctl: note: {note}", err)
        start = log.start
        script_path = script_path or start.get("script")
        profile_path = profile_path or start.get("profile")
        hand_path = hand_path or start.get("hand")
        logged_speed = float(start.get("speed_factor", 1.0))
        if speed is not None and abs(speed - logged_speed) > 1e-12:
            raise UserError(f"--speed {speed:g} differs from the logged session's x{logged_speed:g}; a resume keeps "
                            f"the plan it started with (leave --speed out)", opts.resume, 1)
        speed = logged_speed
    if script_path is None:
        raise UserError("give a session SCRIPT (or --resume LOG)")
    if profile_path is None:
        raise UserError("give the patient's --profile PROFILE (a session never runs without one)")
    script = load_script(script_path)
    profile = load_profile(profile_path)
    if log is not None:
        start = log.start
        for what, path, digest, key in (("script", script_path, script.sha256, "script_sha256"),
                                        ("profile", profile_path, profile.sha256, "profile_sha256")):
            if start.get(key) != digest:
                raise UserError(f"{what} {path} has changed since the session started (sha256 "
                                f"{str(start.get(key))[:12]}… in the log, {digest[:12]}… now); a resume needs "
                                f"the same {what}", opts.resume, 1)
    hand = load_hand(hand_path)
    if log is not None and log.start.get("hand_sha256") not in (None, file_sha256(hand.source)):
        _note(f"handctl: warning: the hand config {hand.source} has changed since the session started", err)
    plan = plan_session(script, profile, HandView.of(hand), speed or 1.0, gesture_loader(hand))
    start_rep, elapsed = 0, 0.0
    if log is not None:
        point = resume_point(log)
        if point.last_reason == "completed":
            raise UserError("this session is already complete; nothing to resume", opts.resume)
        if point.next_rep >= len(plan.reps):
            raise UserError("every rep of this session is done; nothing to resume", opts.resume)
        start_rep, elapsed = point.next_rep, point.elapsed_s
    return Prepared(script, profile, hand, plan, log, start_rep, elapsed)


def describe_plan(prep: Prepared, out: TextIO) -> None:
    plan = prep.plan
    for notice in plan.notices:
        print(f"{notice.file}:{notice.line}: note: {notice.message}" if notice.line is not None
              else f"{notice.file}: note: {notice.message}", file=out)
    print(f"handctl: session {prep.script.name} for profile {prep.profile.name}: {len(plan.reps)} reps in "
          f"{len(plan.blocks)} blocks, about {_clock(plan.planned_s)}"
          + (f" (x{plan.speed_factor:g} speed)" if plan.speed_factor != 1.0 else ""), file=out)
    if prep.profile.notes.strip():
        print(f"handctl: profile notes: {' '.join(prep.profile.notes.split())}", file=out)
    for b in plan.blocks:
        sets = "+".join(str(n) for n in b.reps_per_set)
        print(f"  block {b.index + 1} {b.name!r} ({b.kind}): reps per set {sets}", file=out)
    if prep.start_rep:
        rep = plan.reps[prep.start_rep]
        print(f"handctl: resuming at block {rep.block_name!r} set {rep.set} rep {rep.rep} "
              f"({prep.start_rep} of {len(plan.reps)} reps done, {_clock(prep.elapsed_s)} used)", file=out)


def _clock(seconds: float) -> str:
    seconds = max(0, round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


def _start_event(prep: Prepared, kind: str, opts: SessionOptions, where: str) -> SessionStart:
    plan = prep.plan
    rev = reversal_settings(plan)
    return {
        "event": kind, "format": FORMAT, "version": VERSION,
        "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "script": prep.script.source, "script_sha256": prep.script.sha256, "script_name": prep.script.name,
        "profile": prep.profile.source, "profile_sha256": prep.profile.sha256, "patient": prep.profile.name,
        "hand": prep.hand_model.source, "hand_sha256": file_sha256(prep.hand_model.source),
        "speed_factor": plan.speed_factor, "bus": where,
        "planned_reps": len(plan.reps), "planned_s": round(plan.planned_s, 2),
        "timer_s": prep.script.timer_s,
        "blocks": [{"index": b.index, "name": b.name, "kind": b.kind, "sets": b.sets,
                    "reps_per_set": b.reps_per_set, "cut_by_timer": b.cut_by_timer} for b in plan.blocks],
        "servos": {str(k): v for k, v in plan.hand.servo_channels.items()},
        "thresholds": {str(k): v for k, v in (rev.thresholds if rev else {}).items()},
        "notices": [str(n) for n in plan.notices],
        "next_rep": prep.start_rep, "elapsed_s": round(prep.elapsed_s, 2),
    }


def _drop_if_empty(path: Path) -> None:
    try:
        if path.stat().st_size == 0:
            path.unlink()
    except OSError:
        pass


def _new_log_path(log_dir: str, name: str) -> Path:
    folder = Path(log_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"--log: cannot create {folder}: {err.strerror}") from None
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    name = safe_stem(name)   # a name from the script is one file-name component, never a path
    path = folder / f"{name}-{stamp}.jsonl"
    n = 1
    while os.path.lexists(path):
        n += 1
        path = folder / f"{name}-{stamp}-{n}.jsonl"
    return path


# -- terminal: progress line, keys, signals -------------------------------------------------------
class ProgressView:
    """One in-place line on a TTY (at most 4 per second); one line per rep elsewhere."""

    def __init__(self, stream: TextIO, plan: Plan) -> None:
        self.stream = stream
        self.plan = plan
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.shown = False

    def line(self, p: Progress) -> str:
        filled = round(p.fraction * BAR_WIDTH)
        bar = "█" * filled + "·" * (BAR_WIDTH - filled)
        rep = p.rep
        if rep is None:
            where = "done"
        else:
            block = self.plan.blocks[rep.block]
            reps = block.reps_per_set[rep.set - 1] if rep.set - 1 < len(block.reps_per_set) else "?"
            where = (f"block {rep.block + 1}/{len(self.plan.blocks)} {rep.block_name}  set {rep.set}/{block.sets}  "
                     f"rep {rep.rep}/{reps}")
        state = "PAUSED (p resumes)" if p.paused else ("stopping" if p.stopping else p.step_label)
        return f"{where}  [{bar}] {p.fraction * 100:3.0f}%  {_clock(p.remaining_s)} left  {state}"

    def tick(self, p: Progress) -> None:
        if not self.tty:
            return
        self.stream.write("\r" + self.line(p) + "\x1b[K")
        self.stream.flush()
        self.shown = True

    def event(self, event: Event) -> None:
        kind = event.get("event")
        text = None
        if kind == EventKind.REP.value and not self.tty:
            rep = cast(Rep, event)
            state = "done" if rep.get("completed") else rep.get("reason", "left")
            text = (f"rep {rep['rep_index'] + 1}/{len(self.plan.reps)}: {rep.get('block_name')} set {rep.get('set')} "
                    f"rep {rep.get('rep')} {state}")
        elif kind == EventKind.REVERSAL.value:
            rev = cast(Reversal, event)
            text = (f"reversal: {rev.get('joint')} at {rev.get('angle_deg')}° load {rev.get('load')} "
                    f"(threshold {rev.get('threshold')}), {rev.get('in_a_row')} in a row")
        elif kind in ("pause", "resume", "skip", "stop"):
            text = {"pause": "paused", "resume": "resumed", "skip": "skipping the block", "stop": "stopping"}[kind]
        elif kind == EventKind.FAULT.value:
            fault = cast(Fault, event)
            text = f"fault: servo {fault.get('servo')}: {', '.join(fault.get('errors', []))}"
        if text is not None:
            self.clear()
            print(f"handctl: {text}", file=self.stream)

    def clear(self) -> None:
        if self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = False


@contextlib.contextmanager
def keyboard(controls: Controls, enabled: bool) -> Iterator[bool]:
    """Read p/s/q from a terminal stdin in cbreak mode on a thread; restore the terminal after."""
    stdin = sys.stdin
    if not enabled or stdin is None or not stdin.isatty():
        yield False
        return
    import termios
    import tty

    fd = stdin.fileno()
    saved = termios.tcgetattr(fd)
    stop = threading.Event()

    def read_keys() -> None:
        while not stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.1)
            if not ready:
                continue
            try:
                data = os.read(fd, 1)
            except OSError:      # the terminal hung up
                return
            if not data:         # end of input (the terminal closed): no more keys
                return
            key = data.decode("ascii", "replace").lower()
            action = {"p": "pause", " ": "pause", "s": "skip", "q": "stop"}.get(key)
            if action:
                controls.request(action)

    tty.setcbreak(fd)
    thread = threading.Thread(target=read_keys, name="rehab-keys", daemon=True)
    thread.start()
    try:
        yield True
    finally:
        stop.set()
        thread.join(timeout=1.0)
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


@contextlib.contextmanager
def control_signals(controls: Controls) -> Iterator[None]:
    """SIGUSR1 toggles pause, SIGUSR2 skips the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old1 = signal.signal(signal.SIGUSR1, lambda *_: controls.request("pause"))
    old2 = signal.signal(signal.SIGUSR2, lambda *_: controls.request("skip"))
    try:
        yield
    finally:
        signal.signal(signal.SIGUSR1, old1)
        signal.signal(signal.SIGUSR2, old2)


# -- the run --------------------------------------------------------------------------------------
def run_session(opts: SessionOptions, out: TextIO | None = None) -> int:
    """Run a session; the exit code of its ending (controller/play/ending.py)."""
    from controller.play.ending import run_command

    stream = out if out is not None else sys.stderr
    return run_command(lambda endings: _run_session(opts, stream, endings), stream)


@dataclass
class _Run:
    """What one session run shares between its bring-up, the loop and its wrap-up."""

    prep: Prepared
    opts: SessionOptions
    out: TextIO
    setup: PlaySetup
    config: LoopConfig
    view: ProgressView
    live: Any                  # the --view window (controller.physics.viewer.LiveView), or None
    controls: Controls
    log: SessionLog
    started: bool = False      # the session began (its start event is logged)

    def emit(self, event: Event) -> None:
        self.log.write(event)
        self.view.event(event)
        if self.opts.on_event is not None:
            self.opts.on_event(event)


def _run_session(opts: SessionOptions, out: TextIO, endings: SignalEndings) -> int:
    prep = prepare(opts, out)
    describe_plan(prep, out)
    if opts.check:
        return 0
    from controller.play.ending import Stopped
    from controller.play.loop import LoopConfig

    setup = _session_setup(prep, opts, out)
    plan = prep.plan
    config = LoopConfig(rate_hz=opts.rate or setup.bus.rate_hz, feedback_every=setup.bus.feedback_every,
                        handle_signals=False)   # stop signals: `endings`, handed to the loop below
    if prep.resume_log is not None:
        log_path = Path(prep.resume_log.path)
    elif opts.log_file is not None:
        log_path = Path(opts.log_file)
        if os.path.lexists(log_path):
            raise UserError(f"{log_path} exists; a new session log is never written over another")
    else:
        log_path = _new_log_path(opts.log_dir, prep.script.name)
    view = ProgressView(out, plan)
    live = opts.view(setup, f"handctl session: {prep.script.name}") if opts.view is not None else None
    controls = opts.controls if opts.controls is not None else Controls()
    run = _Run(prep, opts, out, setup, config, view, live, controls, SessionLog(log_path))
    try:
        source, exit_code = _run_on_bus(run, endings)
    except Stopped:
        if not run.started and prep.resume_log is None:
            _drop_if_empty(log_path)    # the signal came during bring-up: no session, no log
        raise
    finally:
        view.clear()
        run.log.close()
        if live is not None:
            live.close()
    if run.log.error:
        print(f"handctl: warning: {log_path}: {run.log.error}", file=out)
    done = sum(1 for e in read_log(log_path).reps if e.get("completed"))
    print(f"handctl: session ended ({source.end_reason}): {done} of {len(plan.reps)} reps completed; "
          f"log {log_path}; report: handctl report {log_path} --out DIR", file=out)
    return exit_code


def _session_setup(prep: Prepared, opts: SessionOptions, out: TextIO) -> PlaySetup:
    """The hand's play setup, its warnings and notes said, stopping at the session's rest posture."""
    import dataclasses

    from controller.play.config import load_play_setup

    setup = load_play_setup(prep.hand_model, opts.calibration)
    for problem in setup.warnings:
        print(f"handctl: warning: {problem}", file=out)
    for note in [*setup.notes, setup.bench() if opts.bench else None]:
        if note:
            print(f"handctl: note: {note}", file=out)
    # The loop's own stop ramp (Ctrl-C, SIGTERM, faults) goes to a rest posture inside the profile.
    # A session ends by moving to that rest posture itself, so the loop need not ramp again after it.
    setup.safety = dataclasses.replace(setup.safety, rest_pose=tuple(prep.plan.rest_posture), on_finish="stay")
    return setup


def _run_on_bus(run: _Run, endings: SignalEndings) -> tuple[SessionSource, int]:
    """Open the bus, log the session's start and run the loop on it; the source and the exit code."""
    from controller.play.loop import RealtimeLoop
    from controller.play.target import target_bus

    prep, opts, out, plan = run.prep, run.opts, run.out, run.prep.plan
    exit_code = 0
    with target_bus(prep.hand_model, run.setup.mapping, opts.port, opts.protocol, opts.baud,
                    sim_faults=opts.sim_faults) as (bus, where):
        run.setup.say_nominal(opts.port, out)
        endings.settle()    # from here the session's own end handles every signal
        run.started = True
        run.emit(_start_event(prep, "session_resume" if prep.resume_log is not None else "session_start", opts, where))
        print(f"handctl: log {run.log.path}; running on {where} at {run.config.rate_hz:g} Hz "
              f"(keys: p pause/resume, s skip block, q stop; Ctrl-C stops)", file=out)
        source = SessionSource(plan, run.emit, reversal_settings(plan), run.controls, prep.start_rep,
                               prep.elapsed_s, status=_status_feed(run), status_period_s=opts.status_period_s)
        loop_source: Any = source
        if run.live is not None:       # the view's label: the exercise, set and rep running now
            run.live.label = lambda: run.view.line(source.progress())
            loop_source = run.live.wrap(source)
        loop = RealtimeLoop(prep.hand_model, bus, run.setup.mapping, run.config, safety=run.setup.safety_policy())
        with keyboard(run.controls, opts.keys), control_signals(run.controls), \
                endings.listen(lambda ending: loop.request_stop(ending.value)):
            result = _run_loop(loop, loop_source, source, run.view)
        run.view.clear()
        for note in result.notes:
            print(f"handctl: note: {note}", file=out)
        if not source.ended:
            source.finish(result.stop_reason)
            exit_code = result.exit_code
    return source, exit_code


def _status_feed(run: _Run) -> Callable[[Progress], None]:
    """The progress line, and the program's status feed when one is given."""
    feed = run.opts.on_status
    if feed is None:
        return run.view.tick

    def both(progress: Progress) -> None:
        run.view.tick(progress)
        feed(progress)
    return both


def _run_loop(loop: RealtimeLoop, loop_source: Any, source: SessionSource, view: ProgressView) -> LoopResult:
    """Run the loop; if it raises (the hand is already safe), log how the run ended, then re-raise."""
    from controller.play.ending import Ending, is_vanished

    try:
        return loop.run(loop_source)
    except BaseException as err:
        view.clear()
        if not isinstance(err, BusFault):
            ending = Ending.ERROR      # a bug: the loop made the hand safe; log it, then the traceback
        elif is_vanished(err):
            ending = Ending.VANISHED
        else:
            ending = Ending.FAULT
        source.finish(ending.value, str(err) or type(err).__name__)
        raise
