"""In-process API: `Emulator(...)` runs the server in its own process and talks to it over a pipe.

    with Emulator(protocol="dynamixel", model="XL330-M288", ids=range(1, 16)) as emu:
        port = emu.port            # pty path for the vendor SDK
        emu.servo(3)["present_position"]

The child process is forked (fast start) where the platform allows it, otherwise spawned. Stopping
sends a stop command, joins the child and, if it hangs, terminates then kills it: no zombies, no
leaked ptys. An emulator still running when the interpreter exits is stopped the same way.

The child leaves the stop signals to its parent: a terminal hang-up, `timeout` or a service manager
signals the whole process group (or cgroup), and the parent — a controller ramping its hand to
rest on this emulator — needs it to keep serving until it stops it. So the child ignores SIGINT,
SIGHUP and SIGQUIT, and SIGTERM while its parent lives (it ends on SIGTERM once the parent is gone:
that is its parent-death signal). The parent blocks those signals across the fork, so the child
never runs a handler it inherited before its own are set.
"""
from __future__ import annotations

import atexit
import multiprocessing as mp
import os
import signal
import sys
import weakref
from collections.abc import Iterable
from typing import Any, ClassVar

from firmware_sim.options import Plant, SimOptions, default_plant
from firmware_sim.yamlfile import SimConfigError

START_TIMEOUT_S = 10.0
CALL_TIMEOUT_S = 10.0
# the signals that end a controller's run: its own to handle, never the emulator's
PARENT_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT})


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGTERM this process when its parent dies (even by SIGKILL), so a killed
    controller never leaves an emulator serving a pty nobody reads. Elsewhere: best effort only."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            print(f"firmware_sim: prctl(PR_SET_PDEATHSIG) failed: errno {ctypes.get_errno()}", file=sys.stderr)
    if os.getppid() != parent_pid:   # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


def _leave_signals_to_parent(parent_pid: int | None) -> None:
    """The child's dispositions (module docstring); the signals arrive blocked from the parent."""
    def on_term(_signum: int, _frame: object) -> None:
        if parent_pid is None or os.getppid() != parent_pid:
            raise SystemExit(0)        # the parent is gone: stop serving (the finally closes the pty)

    for sig in PARENT_SIGNALS - {signal.SIGTERM}:
        signal.signal(sig, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, on_term)
    if parent_pid is not None:
        _die_with_parent(parent_pid)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, PARENT_SIGNALS)


def _child_main(opts: SimOptions, conn: Any, parent_pid: int | None = None) -> None:
    """Entry point of the server process."""
    _leave_signals_to_parent(parent_pid)
    from firmware_sim.server import Server

    try:
        server = Server(opts)
    except (SimConfigError, OSError) as exc:
        conn.send(("err", str(exc)))
        conn.close()
        return
    conn.send(("ok", server.path))
    try:
        server.serve(control=conn)
    finally:
        server.close()
        conn.close()


class EmulatorError(RuntimeError):
    """The emulator could not start or a control command failed."""


class Emulator:
    """A firmware emulator in its own process, bound to a pty (`.port`)."""

    _running: ClassVar[weakref.WeakSet[Emulator]] = weakref.WeakSet()

    @classmethod
    def running_instances(cls) -> list[Emulator]:
        """Emulators started and not stopped (tests use this to fail on a leaked emulator)."""
        return [e for e in cls._running if e._proc is not None]

    def __init__(self, protocol: str = "dynamixel", model: str | None = None,
                 ids: Iterable[int] | str | None = None, hand: str | os.PathLike | None = None,
                 faults: str | None = None, seed: int = 0, wire_timing: bool = False,
                 baud: int = 1_000_000, link: str | None = None, trace: str | os.PathLike | None = None,
                 step_mode: bool = False, strict_baud: bool = True, plant: Plant | str | None = None,
                 objects: Iterable[str] = (), side: str | None = None,
                 calibration: str | os.PathLike | None = None) -> None:
        if protocol not in ("dynamixel", "feetech"):
            raise ValueError(f"protocol {protocol!r}, expected dynamixel or feetech")
        self.options = SimOptions(
            protocol=protocol, model=model, ids=SimOptions.normalize_ids(ids, protocol),
            baud=int(baud), hand=os.fspath(hand) if hand is not None else None, link=link,
            calibration=os.fspath(calibration) if calibration is not None else None,
            faults=faults, seed=int(seed), trace=os.fspath(trace) if trace is not None else None,
            wire_timing=bool(wire_timing), step_mode=bool(step_mode), strict_baud=bool(strict_baud),
            plant=Plant(plant) if plant is not None else default_plant(hand is not None),
            objects=list(objects), side=str(side) if side is not None else None)
        if not self.options.ids and not self.options.hand:
            raise ValueError("give ids=... or hand=...")
        # validate faults and files here so errors surface in the caller, not in the child
        from firmware_sim.server import build_bus

        build_bus(self.options)
        self._proc: Any = None
        self._conn: Any = None
        self.port: str = ""

    # --- lifecycle --------------------------------------------------------------------------
    def start(self) -> Emulator:
        if self._proc is not None:
            return self
        methods = mp.get_all_start_methods()
        fork = "fork" in methods and sys.platform.startswith("linux")
        ctx = mp.get_context("fork") if fork else mp.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        proc = ctx.Process(target=_child_main, args=(self.options, child, os.getpid()), daemon=True,
                           name="firmware_sim")
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, PARENT_SIGNALS)   # until the child's are set
        try:
            proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        child.close()
        if not parent.poll(START_TIMEOUT_S):
            proc.kill()
            proc.join()
            raise EmulatorError("emulator process did not start")
        status, value = parent.recv()
        if status != "ok":
            proc.join(1.0)
            raise EmulatorError(value)
        self._proc, self._conn, self.port = proc, parent, value
        Emulator._running.add(self)
        _stop_at_exit()
        return self

    def stop(self) -> None:
        proc, conn = self._proc, self._conn
        if proc is None:
            return
        self._proc = self._conn = None
        Emulator._running.discard(self)
        try:
            conn.send(("stop",))
            if conn.poll(2.0):
                conn.recv()
        except (BrokenPipeError, EOFError, OSError):
            pass
        proc.join(2.0)
        if proc.is_alive():
            proc.terminate()
            proc.join(1.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
        conn.close()

    close = stop

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:
        if getattr(self, "_proc", None) is not None:
            self.stop()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    # --- control ----------------------------------------------------------------------------
    def _call(self, *msg: Any) -> Any:
        if self._conn is None:
            raise EmulatorError("emulator is not running (use `with Emulator(...) as emu:` or .start())")
        self._conn.send(msg)
        if not self._conn.poll(CALL_TIMEOUT_S):
            raise EmulatorError(f"emulator did not answer {msg[0]!r}")
        status, value = self._conn.recv()
        if status != "ok":
            raise EmulatorError(value)
        return value

    def joint_angles(self) -> dict[str, float]:
        """Joint angles (degrees) of the simulated hand, by channel name (`index.mcp`, ...)."""
        return self._call("joint_angles")

    def tendons(self) -> dict[int, dict[str, float]]:
        """Per servo id: tendon excursion (mm), stretch (mm), tension (N), snapped flag."""
        return self._call("tendons")

    def servo(self, servo_id: int) -> dict[str, Any]:
        """Every register of that servo by name, plus physics state (shaft_ticks, load_nm, ...)."""
        return self._call("servo", int(servo_id))

    def ids(self) -> list[int]:
        return self._call("ids")

    def set_register(self, servo_id: int, name: str, value: float) -> None:
        """Poke a register or physical state (present_position, present_temperature, ...)."""
        self._call("set_register", int(servo_id), str(name), value)

    def inject(self, spec: str) -> None:
        """Add faults at run time (same syntax as --faults)."""
        from firmware_sim.faults import FaultSet

        FaultSet(self.options.seed).add(spec)      # raise SimConfigError here on a bad spec
        self._call("inject", spec)

    def clear_faults(self) -> None:
        self._call("clear_faults")

    @property
    def step_mode(self) -> bool:
        return self._call("step_mode")

    @step_mode.setter
    def step_mode(self, on: bool) -> None:
        self._call("step_mode", bool(on))

    def advance(self, dt: float) -> float:
        """Step-mode only: advance simulated time by dt seconds; returns the new time."""
        return self._call("advance", float(dt))

    def now(self) -> float:
        """Simulated time in seconds since start."""
        return self._call("now")

    def stats(self) -> dict[str, int]:
        return self._call("stats")

    def events(self) -> list[str]:
        return self._call("events")


_AT_EXIT = False


def _stop_at_exit() -> None:
    """Stop the emulators still running when the interpreter exits, through their pipes. Registered
    after multiprocessing's own exit handler, so it runs first (that one would only send SIGTERM,
    which a child ignores while its parent lives, and then wait for it)."""
    global _AT_EXIT
    if not _AT_EXIT:
        _AT_EXIT = True
        atexit.register(_stop_running)


def _stop_running() -> None:
    for emu in Emulator.running_instances():
        emu.stop()
