"""The emulator process: a pty, a poll loop, the simulated bus, and a control channel.

`Server(options)` builds the bus and opens a pty in raw mode (keeping a slave fd open so clients
can close and reopen it); `serve(control)` decodes instruction packets from the master side,
executes them on the `SimBus` and writes the replies back — immediately, or with `--wire-timing`
after bytes × 10 / baud plus each servo's Return Delay Time, on one half-duplex line: every packet
the host sends (replyless sync writes too) and every reply occupies it in turn, so a read right
after a write is answered only once both are on the wire. Faults shape the replies.
"""
from __future__ import annotations

import contextlib
import errno
import os
import select
import signal
import termios
import time
import tty
from typing import Any

from firmware_sim import dxl_codec
from firmware_sim.bus import MIN_STEP_S, SimBus, no_pause
from firmware_sim.clock import SimClock
from firmware_sim.control import dispatch
from firmware_sim.faults import FaultSet
from firmware_sim.hand import TendonHand, load_hand_sim
from firmware_sim.options import DEFAULT_MODEL, Plant, SimOptions
from firmware_sim.servo import Servo
from firmware_sim.tables import load_table
from firmware_sim.trace import TraceWriter
from firmware_sim.yamlfile import SimConfigError

IDLE_TICK_S = 0.010        # physics/trace tick when the line is quiet
STALE_INPUT_S = 0.050      # a partial packet with no new bytes for this long is dropped
FORCE_STEP_S = 0.010       # physics steps even on a busy line once it lags this much
DRAIN_QUIET_S = 0.003      # control calls first take in client bytes until the line is this quiet
DRAIN_MAX_S = 0.020        # ... or for at most this long
MAX_INPUT = 1 << 16
ON_TIME_SPIN_S = 0.00015   # with wire timing: wake this early for the reply that ends a transaction, then spin
WIRE_PHYSICS_LEAD_S = 0.0008   # with wire timing: step physics only while replies are due this far ahead
FOLLOW_UP_S = 0.0005       # after a packet with no reply (a sync write), physics waits this long for the
                           # read that usually follows, so a step never holds that read up
YIELD_COSTLY_S = 0.0002    # a yield that kept the emulator off its CPU this long: other programs are busy
YIELD_BACKOFF_S = 1.0      # ... so idle steps run through, without yields, for this long
PR_SET_TIMERSLACK = 29     # prctl option (Linux): how late the kernel may fire this thread's timers

_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
           if name.startswith("B") and name[1:].isdigit()}


def tighten_timer_slack() -> bool:
    """Ask Linux to fire this thread's timeouts on time (1 ns slack instead of the default 50 µs).

    A wire-timed reply is due at a computed instant; with the default slack a ``select`` timeout
    may fire up to 50 µs late, which the client sees as a slower wire. Best effort: False where
    prctl is unavailable."""
    try:
        import ctypes
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


class StepYield:
    """Between the parts of an idle physics step: the CPU to whatever else is ready on it first.

    A pty hands bytes on through a kernel worker thread. While the client works on the other CPU
    (it prepares its next tick while a reply is on its way), that worker can only run on this one,
    and Linux lets it wait until the running step ends: a reply written just before a step of up
    to 1 ms reached the client that much late. A yield between the step's parts (the servos, each
    finger's solve) bounds that wait to one part, at one syscall when nothing else is ready. When
    a yield hands the CPU to another program for longer than ``YIELD_COSTLY_S`` (a loaded machine,
    where every yield could cost a time slice), steps run through again for ``YIELD_BACKOFF_S``."""

    def __init__(self) -> None:
        self.off_until = 0.0

    def __call__(self) -> None:
        start = time.monotonic()
        if start < self.off_until:
            return
        os.sched_yield()
        if time.monotonic() - start > YIELD_COSTLY_S:
            self.off_until = start + YIELD_BACKOFF_S


def build_bus(opts: SimOptions) -> SimBus:
    """Servos (from --ids/--model or the hand config), clock, faults and hand → a SimBus."""
    faults = FaultSet(opts.seed)
    faults.add(opts.faults)
    clock = SimClock(step_mode=opts.step_mode)
    hand = None
    if opts.objects and opts.plant is not Plant.MUJOCO:
        raise SimConfigError("--object needs --plant mujoco (the quasi-static plant has no contact)")
    if opts.plant is Plant.MUJOCO and not opts.hand:
        raise SimConfigError("--plant mujoco needs --hand (the MuJoCo model is built from the hand config)")
    if opts.calibration and not opts.hand:
        raise SimConfigError("--calibration needs --hand (it places the hand's servos)")
    if opts.calibration and not os.path.isfile(opts.calibration):
        raise SimConfigError(f"--calibration {opts.calibration}: no such file")
    if opts.hand:
        hand = load_hand_sim(opts.hand, opts.calibration)
        if opts.plant is Plant.MUJOCO:
            hand = _mujoco_hand(hand, opts)
        protocol = opts.protocol or hand.protocol or "dynamixel"
        if hand.protocol and opts.protocol and hand.protocol != opts.protocol:
            raise SimConfigError(f"--protocol {opts.protocol} but the hand's bus is {hand.protocol}",
                                 opts.hand, hand.protocol_line)
        specs = [(sid, opts.model or model or DEFAULT_MODEL[protocol])
                 for sid, model in hand.servo_models().items()]
        if opts.ids:
            extra = [i for i in opts.ids if i not in dict(specs)]
            specs += [(i, opts.model or DEFAULT_MODEL[protocol]) for i in extra]
    else:
        protocol = opts.protocol or "dynamixel"
        if not opts.ids:
            raise SimConfigError("no servos: give --ids (e.g. 1-15) or --hand")
        specs = [(i, opts.model or DEFAULT_MODEL[protocol]) for i in opts.ids]
    servos = []
    for sid, model in specs:
        table = load_table(model)
        if table.protocol != protocol:
            raise SimConfigError(f"model {model} speaks {table.protocol}, not {protocol}")
        try:
            servos.append(Servo(table, sid, opts.baud))
        except ValueError as exc:
            raise SimConfigError(f"--baud {opts.baud}: {exc}") from None
    if hand is not None:
        hand.place(servos)
    for s in servos:
        s.power_on()                       # just powered on: Present Position within one turn
    return SimBus(protocol, servos, clock, hand=hand, faults=faults)


def _mujoco_hand(hand: TendonHand, opts: SimOptions) -> TendonHand:
    from firmware_sim.mjcf import Side, parse_object
    from firmware_sim.mujoco_plant import MujocoHand, config_side

    objects = []
    for spec in opts.objects:
        try:
            objects.append(parse_object(spec))
        except ValueError as exc:
            raise SimConfigError(f"--object: {exc}") from None
    try:
        side = Side(opts.side) if opts.side is not None else config_side(hand.source)
    except ValueError:
        raise SimConfigError(f"--side {opts.side!r}, expected right or left") from None
    return MujocoHand(hand, objects, side)


def open_pty(link: str | None) -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)
    attrs = termios.tcgetattr(slave)
    attrs[3] &= ~(termios.ECHO | termios.ICANON)
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    os.set_blocking(master, False)
    path = os.ttyname(slave)
    if link:
        try:
            if os.path.islink(link):
                os.unlink(link)
            os.symlink(path, link)
        except OSError as exc:
            os.close(master)
            os.close(slave)
            raise SimConfigError(f"--link {link}: cannot create symlink: {exc.strerror}") from None
    return master, slave, path


def wire_schedule(parts: list[tuple[float, float, bytes]], request_len: int,
                  byte_s: float) -> list[tuple[float, bytes]]:
    """When each reply is complete on the wire, in seconds from now.

    `parts` are (return delay, extra delay from a `late` fault, bytes) in wire order. The request
    itself takes request_len × byte_s to arrive; each servo then waits its Return Delay Time and
    sends its bytes; a late or slow servo holds up the ones after it (half duplex: they wait for
    it). Empty parts (dropped replies) take no wire time. byte_s = 10 / baud, or 0 without
    wire timing.
    """
    t = request_len * byte_s
    out = []
    for rdt, delay, chunk in parts:
        t += rdt + delay
        if not chunk:
            continue
        t += len(chunk) * byte_s
        out.append((t, chunk))
    return out


class Server:
    """One emulator instance bound to a pty."""

    def __init__(self, opts: SimOptions) -> None:
        self.opts = opts
        self.bus = build_bus(opts)
        self.master, self.slave, self.path = open_pty(opts.link)
        self.inbuf = b""
        self.last_rx = 0.0
        self.outq: list[tuple[float, bytes]] = []     # (due monotonic time, bytes), sorted
        self.line_free = 0.0     # with wire timing: when the half-duplex line is next idle (monotonic)
        self.unanswered_at: float | None = None   # when the last packet, one with no reply, came (monotonic)
        self.running = True
        self.trace = None
        if opts.trace:
            self.trace = TraceWriter(opts.trace, self.bus)
        self.stats = {"packets": 0, "replies": 0, "garbage_bytes": 0, "crc_errors": 0, "overflow": 0}

    # --- line -----------------------------------------------------------------------------
    def line_baud(self) -> int | None:
        try:
            speed = termios.tcgetattr(self.slave)[5]
        except termios.error:
            return None
        return _SPEEDS.get(speed)

    def _write(self, data: bytes) -> None:
        try:
            n = os.write(self.master, data)
        except BlockingIOError:
            n = 0
        except OSError as exc:
            if exc.errno in (errno.EIO, errno.EAGAIN):
                n = 0
            else:
                raise
        if n < len(data):
            # the client is not reading and the pty is full: a real wire loses these bytes too
            self.stats["overflow"] += len(data) - n
            self.bus.note(f"output overflow: {len(data) - n} bytes lost")

    def _on_input(self, data: bytes) -> None:
        now = time.monotonic()
        if self.inbuf and now - self.last_rx > STALE_INPUT_S:
            self.inbuf = b""          # a partial packet nobody finished: the servos time it out
        self.last_rx = now
        buf = self.inbuf + data if self.inbuf else data
        if len(buf) > MAX_INPUT:
            buf = buf[-MAX_INPUT:]
        bus = self.bus
        strict = self.opts.strict_baud
        if strict:
            line = self.line_baud()
            bus.line_baud = line
        decode = bus.codec_decode
        wire = self.opts.wire_timing
        while buf:
            used, item = decode(buf)
            if used == 0:
                break
            buf = buf[used:]
            if isinstance(item, dxl_codec.Garbage):
                self.stats["garbage_bytes"] += len(item.data)
                continue
            if item is None:
                continue
            self.stats["packets"] += 1
            if wire:
                # Half duplex: a packet is on the wire after everything sent before it, the host's
                # replyless writes included (a sync write takes its 10 bits a byte too, though the
                # pty took it at once); a reply starts once the request's last byte is in.
                self.line_free = max(self.line_free, now) + item.raw_len * 10.0 / (bus.line_baud or self.opts.baud)
            if not item.crc_ok:
                self.stats["crc_errors"] += 1
            replies = bus.handle(item)
            if replies:
                self._send(replies, item.raw_len)
                self.unanswered_at = None
            else:
                self.unanswered_at = now
        self.inbuf = buf

    def _send(self, replies: list[tuple[int, bytes]], request_len: int) -> None:
        bus = self.bus
        faults = bus.faults
        wire = self.opts.wire_timing
        self.stats["replies"] += len(replies)
        if not wire and (faults is None or not faults.faults):
            self._write(replies[0][1] if len(replies) == 1 else b"".join(r[1] for r in replies))
            return
        parts: list[tuple[float, float, bytes]] = []
        for sid, reply in replies:
            delay = 0.0
            prefix = b""
            data: bytes | None = reply
            if faults is not None and faults.faults:
                data, delay, prefix = faults.on_reply(sid, reply, bus.now)
            servo = bus.by_id.get(sid)
            rdt = servo.return_delay_s if (wire and servo is not None) else 0.0
            parts.append((rdt, delay, prefix + (data or b"")))
        byte_s = 10.0 / (bus.line_baud or self.opts.baud) if wire else 0.0
        now = time.monotonic()
        if wire:
            lead = max(0.0, self.line_free - now)    # until the request's last byte is on the wire
            schedule = [(lead + offset, chunk) for offset, chunk in wire_schedule(parts, 0, byte_s)]
            if schedule:
                self.line_free = now + schedule[-1][0]
        else:
            schedule = wire_schedule(parts, request_len, byte_s)
        immediate: list[bytes] = []
        for offset, chunk in schedule:
            if offset <= 0.0 and not self.outq:
                immediate.append(chunk)
            else:
                self.outq.append((now + offset, chunk))
        if immediate:
            self._write(b"".join(immediate))
        self.outq.sort(key=lambda x: x[0])

    def _flush_due(self) -> None:
        now = time.monotonic()
        ready = []
        while self.outq and self.outq[0][0] <= now:
            ready.append(self.outq.pop(0)[1])
        if ready:
            self._write(b"".join(ready))

    def read_input(self, timeout: float) -> bool:
        """Wait up to `timeout` for bytes from the client and process them; True if any came."""
        try:
            readable, _, _ = select.select([self.master], [], [], timeout)
        except InterruptedError:
            return False
        if not readable:
            return False
        try:
            data = os.read(self.master, 65536)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            return False
        if data:
            self._on_input(data)
        return bool(data)

    def drain_input(self, quiet_s: float = DRAIN_QUIET_S) -> None:
        """Process every byte the client wrote before a control call.

        The kernel moves pty data to the master side asynchronously, so a control message can
        overtake a packet that has no reply (a sync write, say). Waiting until the line has been
        quiet for `quiet_s` keeps the API ordered with what the SDK already sent.
        """
        deadline = time.monotonic() + DRAIN_MAX_S       # a client that never pauses cannot stall us
        while self.read_input(quiet_s) and time.monotonic() < deadline:
            pass
        if self.outq:
            self._flush_due()

    # --- loop -----------------------------------------------------------------------------
    def serve(self, control: Any = None) -> None:
        """Serve until `running` is cleared (signal or stop command).

        Physics is stepped when it is due and the line is idle — right after a batch of replies,
        while the client parses them — so it never delays a request that is waiting. After a
        packet that gets no reply (a sync write of goals) it waits FOLLOW_UP_S for the read that
        usually comes next, which would otherwise find the step under way (measured at 1 kHz: a
        quarter of the steps started there). A long enough gap (FORCE_STEP_S) steps it regardless.
        """
        master = self.master
        ctrl_fd = control.fileno() if control is not None else -1
        watched = (master, ctrl_fd) if control is not None else (master,)
        idle = select.poll()
        idle.register(master, select.POLLIN)
        bus = self.bus
        clock = bus.clock
        wait = select.select
        wire = self.opts.wire_timing
        if wire:
            tighten_timer_slack()
        hold = 0.0
        step_yield = StepYield()
        while self.running:
            timeout = hold or IDLE_TICK_S
            hold = 0.0
            spin_to = 0.0
            if self.outq:
                due = self.outq[0][0]
                until_due = max(0.0, due - time.monotonic())
                if until_due <= timeout:
                    timeout = until_due
                    if wire and len(self.outq) == 1 and until_due < IDLE_TICK_S:
                        # the last bytes of a transaction: the client waits on them, so wake a little
                        # early and hand them over at the instant the wire would finish them
                        spin_to = due
                        timeout = max(0.0, until_due - ON_TIME_SPIN_S)
            try:
                # select, not poll: poll rounds its timeout up to whole milliseconds, which would
                # hold a reply due in 1.57 ms (wire timing) until 2 ms
                readable = wait(watched, (), (), timeout)[0]
            except InterruptedError:
                continue
            if spin_to and not readable:
                while time.monotonic() < spin_to:
                    pass
            for fd in readable:
                if fd == master:
                    self._read_master()
                elif fd == ctrl_fd:
                    self._control(control)
            if self.outq:
                self._flush_due()
            if not clock.step_mode:
                now = clock.now()
                gap = now - bus.t_phys
                if gap >= MIN_STEP_S:
                    hold = 0.0 if wire else self._follow_up_left()   # wire timing has its own rule
                    if gap >= FORCE_STEP_S or (not hold and self._quiet_for_physics(idle)):
                        hold = 0.0
                        bus.pause = step_yield
                        try:
                            bus.advance_to(now)
                        finally:
                            bus.pause = no_pause
                        if not idle.poll(0):
                            bus.prerender()

    def _follow_up_left(self) -> float:
        """Seconds physics still waits for the read that may follow a packet with no reply (0: none)."""
        since = self.unanswered_at
        if since is None:
            return 0.0
        left = since + FOLLOW_UP_S - time.monotonic()
        if left > 0.0:
            return left
        self.unanswered_at = None
        return 0.0

    def _quiet_for_physics(self, idle: Any) -> bool:
        """Whether a physics step now delays nobody.

        Without wire timing: when no request is waiting (the client is parsing the last replies).
        With it, the quiet time is the wire's: replies are queued and the last is due far enough
        ahead for a step to finish first. An idle line is not quiet there (the client's next packet
        may be on its way, and a late read would stretch the simulated wire), and steps that run
        while the client works on the CPU next to us slow it down."""
        if idle.poll(0):
            return False
        if not self.opts.wire_timing:
            return True
        # outq times are time.monotonic(), not the simulation clock
        return bool(self.outq) and self.outq[-1][0] - time.monotonic() >= WIRE_PHYSICS_LEAD_S

    def _read_master(self) -> None:
        try:
            data = os.read(self.master, 65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            return
        if data:
            self._on_input(data)

    def _control(self, conn: Any) -> None:
        try:
            while conn.poll():
                msg = conn.recv()
                conn.send(dispatch(self, msg))
        except (EOFError, OSError):
            self.running = False   # the parent went away: stop serving

    def close(self) -> None:
        if self.trace is not None:
            self.trace.close()
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        link = self.opts.link
        if link and os.path.islink(link) and os.readlink(link) == self.path:
            os.unlink(link)


def install_signal_stop(server: Server) -> None:
    def stop(_signum: int, _frame: object) -> None:
        server.running = False

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
