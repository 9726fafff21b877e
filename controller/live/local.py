"""``LocalHand``: the realtime loop of ``play`` in a background thread, driven by live commands.

The same ``RealtimeLoop`` as ``handctl play`` (safety policy, startup ramp, slew limit, calibrated
clamp) plays a ``LiveSource``. Startup: the loop reads the hand and ramps from where it is to the
rest pose; ``Hand.open`` returns once the loop runs. Every feedback read becomes a ``HandState``
(in a helper thread, so callbacks never delay a tick). A fault makes the hand safe in the loop
thread (ramp to rest or hold, torque off per ``safety:``), then the caller's next call raises the
``BusFault``. ``close()`` ramps to rest and turns torque off, as ``play`` does on Ctrl-C. A stop
signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) does the same for every open hand before the signal's
own disposition applies (controller/live/signals.py); so does the interpreter's exit (atexit).
"""
from __future__ import annotations

import atexit
import contextlib
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from controller import __version__
from controller.bus.base import Bus
from controller.errors import BusFault
from controller.live import checks
from controller.live.api import LiveHand, Motionish, StateCallback
from controller.live.rt import helper_priority
from controller.live.signals import GUARD, stop_signals_blocked
from controller.live.source import LiveSource
from controller.live.state import HandState
from controller.play.loop import Feedback, LoopConfig, LoopResult, RealtimeLoop
from controller.transmission.coupled import coupled_servos, warn_unformable

STARTUP_WAIT_S = 5.0     # open() waits this long at most for the loop's first read
_DONE = object()


def reads_rate(rate_hz: float, feedback_every: int, min_reads_hz: float | None) -> tuple[float, str]:
    """The loop's rate for reads at ``min_reads_hz`` at least (a state is a read: a loop that reads
    less often cannot publish that often), and the one line that says so when it had to rise."""
    if min_reads_hz is None or rate_hz / feedback_every >= min_reads_hz:
        return rate_hz, ""
    raised = min(10_000.0, min_reads_hz * feedback_every)
    every = f"every {feedback_every} ticks" if feedback_every > 1 else "every tick"
    return raised, (f"loop at {raised:g} Hz, not {rate_hz:g}: a state is a read ({every}), and --state-hz "
                    f"{min_reads_hz:g} needs {min_reads_hz:g} reads a second")


class LocalHand(LiveHand):
    """See the module docstring; made by ``Hand.open``."""

    def __init__(self, setup: Any, stack: contextlib.ExitStack, bus: Bus, what: str, config: LoopConfig,
                 recorder: Any = None) -> None:
        self.setup = setup
        self._coupled = coupled_servos(setup.specs)
        self.model = setup.hand
        self.channels = checks.channels_of(self.model)
        self.what = what
        self.config = config
        self._stack = stack
        self.loop = RealtimeLoop(self.model, bus, setup.mapping, config, safety=setup.safety_policy(),
                                 recorder=recorder)
        self.source = LiveSource(self.model, list(setup.safety.rest_pose))
        self.loop.on_feedback = self._feedback
        self.result: LoopResult | None = None
        self._error: BaseException | None = None
        self._raised = False
        self._closing = False
        self._closed = False
        self._closed_by = "close()"        # what closed it, for the refusal after
        self._lock = threading.Lock()
        self._started = threading.Event()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._callbacks: list[StateCallback] = []
        self._callback_errors: set[str] = set()
        self._latest: HandState | None = None
        self.rate_rule = ""                # why the loop runs at its rate, when not as asked (serve)
        self._thread = threading.Thread(target=self._run, name="handctl-loop", daemon=True)
        self._dispatcher = threading.Thread(target=self._dispatch, name="handctl-state", daemon=True)

    # -- starting --------------------------------------------------------------------------------
    @classmethod
    def start(cls, hand: str | os.PathLike[str] | None = None, port: str | None = None, protocol: str | None = None,
              rate_hz: float | None = None, calibration: str | os.PathLike[str] | None = None, *,
              baud: int | None = None, feedback_every: int | None = None, record: str | os.PathLike[str] | None = None,
              force: bool = False, sim_faults: str | None = None, rt: bool = False, cpu: int | None = None,
              wrap_bus: Callable[[Bus], Bus] | None = None, min_reads_hz: float | None = None) -> LocalHand:
        """Load the hand, open the bus (or start the emulator), start the loop; see ``Hand.open``.
        ``rt``/``cpu``: SCHED_FIFO and CPU pinning for the loop's thread, as ``play --rt`` (noted if
        refused). ``wrap_bus`` puts an instrument between the loop and the bus (benchmarks).
        ``min_reads_hz`` (serve's ``--state-hz``): the loop runs fast enough to read that often
        (``reads_rate``), said in ``info()["rate_rule"]``."""
        from controller.play.config import load_play_setup
        from controller.play.recorder import Recorder
        from controller.play.target import target_bus

        GUARD.install()   # the main thread's handler first: a signal during bring-up ends as before
        if rate_hz is not None:
            rate = checks.number("rate_hz", rate_hz, "Hz")
            if not 0 < rate <= 10_000:
                raise ValueError(f"rate_hz: {rate:g} is out of range (expected 0 < rate_hz <= 10000)")
        setup = load_play_setup(hand, calibration)
        every = feedback_every or setup.bus.feedback_every
        rate, rule = reads_rate(float(rate_hz or setup.bus.rate_hz), every, min_reads_hz)
        config = LoopConfig(rate_hz=rate, feedback_every=every, handle_signals=False, rt=rt, cpu=cpu)
        stack = contextlib.ExitStack()
        try:
            bus, what = stack.enter_context(target_bus(setup.hand, setup.mapping, port, protocol, baud,
                                                       sim_faults=sim_faults))
            if wrap_bus is not None:
                bus = wrap_bus(bus)
            recorder = None
            if record is not None:
                recorder = Recorder(record, setup.mapping.ids, setup.hand.kinematics.u_from_theta_tick, force)
                stack.callback(recorder.close)
            self = cls(setup, stack, bus, what, config, recorder)
            self.rate_rule = rule
        except BaseException:
            stack.close()
            raise
        try:
            self._begin()
        except BaseException:
            self.loop.request_stop("stopped")   # interrupted while starting: the loop ends (safely) first
            if self._thread.is_alive():
                self._thread.join()
            self._finish()
            raise
        return self

    def _begin(self) -> None:
        GUARD.register(self)            # from here a stop signal ends this hand safely first
        with stop_signals_blocked():    # the helper threads never take a stop signal: the main thread does
            self._dispatcher.start()
            self._thread.start()
        atexit.register(self._at_exit)
        deadline = time.monotonic() + STARTUP_WAIT_S
        while not self._started.wait(0.01) and self._thread.is_alive() and time.monotonic() < deadline:
            pass
        if not self._started.is_set():
            self._thread.join()
            self._raised = True
            if self._error is not None:
                raise self._error
            raise BusFault("the realtime loop did not start")

    # -- the loop's thread --------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self.result = self.loop.run(self.source)
        except BaseException as err:   # kept for the caller: the loop made the hand safe first
            self.result = getattr(err, "result", None)
            self._error = err
        finally:
            self._queue.put(_DONE)

    def _feedback(self, fb: Feedback) -> None:
        """Loop thread: hand the read to the state thread (a queue put, nothing else)."""
        self._queue.put((fb, *self.source.sampled_at(fb.t)))

    # -- the state thread ---------------------------------------------------------------------------
    def _dispatch(self) -> None:
        if self.config.rt:
            helper_priority(self.config.rt_priority)
        while True:
            item = self._queue.get()
            if item is _DONE:
                final = self._final_state()
                if final is not None:
                    self._latest = final
                    self._notify(final)
                return
            state = self._state_of(*item)
            self._latest = state
            self._started.set()
            self._notify(state)

    def _state_of(self, fb: Feedback, commanded: Sequence[float], seq: int, cmd_t: float | None) -> HandState:
        channels = self.channels
        return HandState(
            t=fb.t, joints=dict(zip(channels, fb.theta_deg, strict=True)),
            commanded=dict(zip(channels, commanded, strict=True)),
            goals=dict(fb.goals), present=dict(fb.positions), load=dict(fb.load),
            temperature_c=dict(fb.temperature_c), seq=seq, cmd_t=cmd_t,
            phase="stopping" if self._closing else "running", missed=self.loop.missed_deadlines)

    def _final_state(self) -> HandState | None:
        last = self._latest
        if last is None:
            return None
        fault = servo = None
        err = self._error
        if isinstance(err, BusFault):
            fault, servo = err.message, err.servo_id
        elif err is not None:
            fault = f"{type(err).__name__}: {err}"
        return HandState(t=last.t, joints=last.joints, commanded=last.commanded, goals=last.goals,
                         present=last.present, load=last.load, temperature_c=last.temperature_c, fault=fault,
                         fault_servo=servo, seq=last.seq, cmd_t=last.cmd_t, phase="stopped",
                         missed=self.loop.missed_deadlines, extra=last.extra)

    def _notify(self, state: HandState) -> None:
        for callback in list(self._callbacks):
            try:
                callback(state)
            except Exception as err:   # a callback's bug must not stop the others
                key = f"{getattr(callback, '__qualname__', callback)}: {type(err).__name__}"
                if key not in self._callback_errors:
                    self._callback_errors.add(key)
                    print(f"handctl: warning: state callback {key}: {err} (said once)", file=sys.stderr)

    # -- the API --------------------------------------------------------------------------------------
    def _check(self) -> None:
        """Raise the loop's fault (once it has stopped the hand), or refuse a closed hand; during
        the end a stop signal began, the main thread waits for it (its disposition follows)."""
        GUARD.wait_if_ending()
        self._raise_error()
        if self._closed or self._closing:
            raise RuntimeError(f"this hand is closed ({self._closed_by})")

    def _raise_error(self) -> None:
        err = self._error
        if err is not None and not self._thread.is_alive():
            self._raised = True
            raise err

    def set_pose(self, joints: Mapping[str, float], duration: float | None = None) -> int:
        values = checks.joint_command(joints, self.channels)
        d = checks.duration(duration)
        self._check()
        desired = self.source.merged(values)
        if self._coupled:        # a posture a coupled servo cannot form: warned, with what it forms
            theta = self.source.constrain(desired)
            warn_unformable(self._coupled, dict(zip(self.channels, theta, strict=True)),
                            {self.channels[i] for i in values})
        return self.source.set_pose(desired, d)

    def set_u(self, u: Mapping[str, float]) -> int:
        values = checks.u_command(u, self.channels)
        self._check()
        kin = self.model.kinematics
        base = kin.u_from_theta_tick(self.source.merged({}))
        for i, x in values.items():
            base[i] = x
        return self.source.set_pose(list(kin.theta_deg_tick(base)), None)

    def play(self, motion: Motionish, wait: bool = True) -> int:
        from controller.model.pose import Pose

        loaded = self.load_motion(motion)
        self._check()
        seq, done = self.source.play(loaded, Pose(self.model, loaded.given))
        if wait:
            while not done.wait(0.02):
                self._check()
            self._check()
        return seq

    def load_motion(self, motion: Motionish) -> Any:
        return load_live_motion(motion, self.model)

    @property
    def rest(self) -> dict[str, float]:
        """The rest pose (deg by channel), where close, faults and the watchdog ramp to."""
        return {ch: float(x) for ch, x in zip(self.channels, self.setup.safety.rest_pose, strict=True)}

    @property
    def stop_ramp_s(self) -> float:
        return float(self.setup.safety.stop_ramp_s)

    @property
    def rate_hz(self) -> float:
        return float(self.config.rate_hz)

    def stop(self) -> int:
        self._check()
        return self.source.stop()

    def state(self) -> HandState:
        self._raise_error()
        state = self._latest
        if state is None:
            raise RuntimeError("no feedback yet")
        return state

    def last_state(self) -> HandState | None:
        """The latest state, fault or not (never raises)."""
        return self._latest

    @property
    def playing(self) -> bool:
        return self.source.playing

    def on_state(self, callback: StateCallback) -> None:
        if not callable(callback):
            raise ValueError(f"on_state takes a callable, got {type(callback).__name__}")
        self._callbacks.append(callback)

    def info(self) -> dict[str, Any]:
        mapping = self.setup.mapping
        return {
            "channels": list(self.channels),
            "limits": {ch: [float(lo), float(hi)] for ch, lo, hi in
                       zip(self.channels, self.model.theta_min_deg, self.model.theta_max_deg, strict=True)},
            "max_speed_dps": {ch: float(v) for ch, v in zip(self.channels, self.model.max_speed_dps, strict=True)},
            "servos": [{"id": sid, "min_ticks": lo, "max_ticks": hi}
                       for sid, lo, hi in zip(mapping.ids, mapping.min_ticks, mapping.max_ticks, strict=True)],
            "coupled": [c.as_info() for c in self._coupled],
            "rate_hz": self.config.rate_hz, "version": __version__, "hand": str(self.model.source),
            "bus": self.what, "rate_rule": self.rate_rule,
        }

    # -- the end --------------------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        """Begin the ramp to rest without waiting (the signal guard's first step)."""
        self._closed_by = f"{reason} by a signal"
        self._closing = True
        self.loop.request_stop(reason)

    def wait_stopped(self, timeout: float) -> bool:
        """Whether the loop has ended (hand at rest, torque off or held), waiting ``timeout`` at most."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def close(self, reason: str = "stopped") -> None:
        """Ramp to rest and turn torque off (as ``play`` on Ctrl-C), then release the bus. Raises the
        loop's fault if the caller has not seen it yet."""
        GUARD.wait_if_ending()
        with self._lock:
            if self._closed:
                return
            self._closing = True
        self.loop.request_stop(reason)
        self._thread.join()
        self._finish()
        if self._error is not None and not self._raised:
            self._raise_error()

    def _finish(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        atexit.unregister(self._at_exit)
        GUARD.unregister(self)
        if self._dispatcher is not threading.current_thread():   # close() may come from a state callback
            self._dispatcher.join(timeout=2.0)
        self._stack.close()

    def _at_exit(self) -> None:
        with contextlib.suppress(BaseException):
            self.close()

    def __enter__(self) -> LocalHand:
        return self


def load_live_motion(motion: Motionish, model: Any) -> Any:
    """A Motion from a Motion, a gesture/sequence path, or a library name (ValueError: none such)."""
    if hasattr(motion, "sample") and hasattr(motion, "duration"):
        return motion
    if not isinstance(motion, (str, os.PathLike)):
        raise ValueError(f"play takes a gesture or sequence (a path, a library name or a Motion), "
                         f"got {type(motion).__name__}")
    from controller.motion.library import GestureNotFound, is_path_reference, resolve
    from controller.motion.load import load_motion

    ref = os.fspath(motion)
    if not is_path_reference(ref) and not Path(ref).is_file():
        try:
            ref = resolve(ref, os.getcwd())
        except GestureNotFound as err:
            raise ValueError(str(err)) from None
    return load_motion(ref, model)
