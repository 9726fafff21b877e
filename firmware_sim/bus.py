"""The simulated bus: the servos on one wire, the shared clock, physics stepping, faults.

The protocol handlers (`dxl_handler`, `fee_handler`) see the servos through this object:
`by_id`, `present(servo)`, `refresh()` (bring present values up to date before a read),
`after_write(servo)` (re-index on an ID change) and `now`.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from firmware_sim import dxl_codec, dxl_handler, fee_codec, fee_handler
from firmware_sim.clock import SimClock
from firmware_sim.servo import STATE_VERSION, Servo

if TYPE_CHECKING:
    from firmware_sim.faults import FaultSet
    from firmware_sim.hand import TendonHand

MIN_STEP_S = 0.004      # physics runs at most this often while serving (250 Hz)
STALE_READ_S = 0.010    # a read first catches physics up if it is older than this
MAX_STEP_S = 0.010      # longer gaps are integrated in sub-steps of this size


def no_pause() -> None:
    """A step runs through: tests, step mode, and a read's catch-up (its client waits for it)."""


class SimBus:
    """Servos sharing one half-duplex wire."""

    def __init__(self, protocol: str, servos: list[Servo], clock: SimClock,
                 hand: TendonHand | None = None, faults: FaultSet | None = None) -> None:
        self.protocol = protocol
        self.servos = servos
        self.clock = clock
        self.hand = hand
        self.faults = faults
        self.by_id: dict[int, Servo] = {}
        # one servo per model on this bus (to ask a model's table about a register range)
        self.model_servos = list({s.table.model: s for s in servos}.values())
        # all servos keep a 4-byte two's-complement goal at the same address (X series): sync
        # writes of goals can be unpacked in one struct call
        goals = {(s._g_addr, s._g_size, s._g_twos) for s in servos}
        self.goal4_fast = protocol == "dynamixel" and len(goals) == 1 and next(iter(goals))[1:] == (4, True)
        self.events: deque[str] = deque(maxlen=200)
        self.observers: list[Callable[[float], None]] = []   # called after every physics step
        self.pause: Callable[[], None] = no_pause    # between the parts of a step (the server's idle steps)
        self.line_baud: int | None = None          # the client's line speed (None = unknown: everyone listens)
        self.last_read: tuple | None = None        # the last sync read (pre-rendered after physics)
        self.reply_cache: dict = {}                # sync/fast read replies by request, with their data
        self.t_phys = clock.now()
        self.now = self.t_phys
        self.codec_decode: Callable = dxl_codec.decode if protocol == "dynamixel" else fee_codec.decode
        self._handle = dxl_handler.handle if protocol == "dynamixel" else fee_handler.handle
        self.reindex()
        self.live = self.by_id
        if hand is not None:
            hand.attach(self)
        for s in servos:
            s.publish()

    # --- used by the protocol handlers ------------------------------------------------------
    def reindex(self) -> None:
        by_id: dict[int, Servo] = {}
        for s in self.servos:
            by_id.setdefault(s.id, s)   # duplicate IDs: the first answers (a real bus collides)
        self.by_id = by_id
        self.live = by_id

    def after_write(self, s: Servo) -> None:
        if self.by_id.get(s.id) is not s:
            self.reindex()
            self.live = self._live()

    def present(self, s: Servo) -> bool:
        """Whether the servo is on the wire now (not booting, not vanished by a fault)."""
        if s.boot_until > self.now:
            return False
        line = self.line_baud
        if line and s.baud != line:
            return False                    # the servo listens at another baud rate
        faults = self.faults
        return faults is None or not faults.vanished(s.id, self.now)

    def _live(self) -> dict[int, Servo]:
        """The servos on the wire for the packet being handled, by id."""
        now = self.now
        line = self.line_baud
        faults = self.faults
        if not (faults is not None and faults.faults):
            for s in self.servos:
                if s.boot_until > now or (line and s.baud != line):
                    break
            else:
                return self.by_id
        return {sid: s for sid, s in self.by_id.items() if self.present(s)}

    def refresh(self, force: bool = False) -> None:
        """Bring physics up to date before a read.

        The server also steps physics right after it has written each batch of replies (while the
        client parses them) and on an idle tick, so a read only has to catch up when the state is
        older than STALE_READ_S; `force` (control calls) catches up exactly to now.
        """
        now = self.clock.now()
        if force or now - self.t_phys >= STALE_READ_S:
            self.advance_to(now, force=force)

    def note(self, message: str) -> None:
        self.events.append(f"{self.now:.4f} {message}")

    # --- serving ---------------------------------------------------------------------------
    def handle(self, frame: dxl_codec.Frame) -> list[tuple[int, bytes]]:
        now = self.clock.now()
        if now - self.t_phys >= STALE_READ_S:
            self.advance_to(now)
        self.now = now
        self.live = self._live()
        return self._handle(self, frame)

    # --- physics ---------------------------------------------------------------------------
    def advance_to(self, t: float, force: bool = False) -> None:
        gap = t - self.t_phys
        if gap <= 0.0 or (gap < MIN_STEP_S and not force):
            self.now = max(self.now, t)
            return
        while gap > 1e-12:
            dt = min(gap, MAX_STEP_S)
            self.t_phys += dt
            self.now = self.t_phys
            self.step(dt)
            gap = t - self.t_phys
        self.now = t

    def step(self, dt: float) -> None:
        """One physics step of length dt for every servo and the hand."""
        now = self.t_phys
        faults = self.faults if self.faults is not None and self.faults.faults else None
        servos = self.servos
        if faults is not None:
            for cut in faults.power_cycles(now):
                for s in servos:
                    if cut.applies(s.id):
                        s.power_cycle(now, cut.duration)
                        self.note(f"servo {s.id}: power cycle ({cut.text})")
        olds = [s.q for s in servos]
        for s in servos:
            if faults is not None:
                s.stuck = faults.stuck(s.id, now)
            elif s.stuck:
                s.stuck = False
            s.motion_step(dt)
        if self.hand is not None:
            self.pause()
            self.hand.settle(servos, now)
            self.pause()
        inv = 1.0 / dt
        for s, q0 in zip(servos, olds, strict=False):
            s.vel = (s.q - q0) * inv
            s.thermal_step(dt, now)
            s.publish()
        for observer in self.observers:
            observer(now)

    def replies_for_read(self, kind: str, addr: int, n: int, ids: bytes,
                         build: Callable[[SimBus, int, int, bytes], list[tuple[int, bytes]]],
                         servo_state: Callable[[Servo, int, int], tuple] | None = None,
                         ) -> list[tuple[int, bytes]]:
        """The replies to a read of ``n`` bytes at ``addr`` from ``ids``, remembered with the data
        they were built from, so a controller polling the same registers is answered from cache.

        Present values only (read-only registers of every model): valid until anything is published
        or the servos on the wire change. Otherwise valid while ``servo_state(servo, addr, end)``
        of every addressed servo is unchanged (no ``servo_state``: built every time). ``build(bus,
        addr, n, ids)`` makes them; ``kind`` keeps different instructions apart."""
        live = self.live
        if self.servos and all(s.table.read_only(addr, n) for s in self.model_servos):
            key: tuple = (kind, "ro", addr, n, ids)
            state: tuple = (STATE_VERSION[0], None if live is self.by_id else tuple(live))
        elif servo_state is not None:
            end = addr + n
            key = (kind, addr, n, ids)
            state = tuple(None if (s := live.get(sid)) is None else servo_state(s, addr, end) for sid in ids)
        else:
            return build(self, addr, n, ids)
        cached = self.reply_cache.get(key)
        if cached is not None and cached[0] == state:
            return cached[1]             # same servos, same data: the same replies
        out = build(self, addr, n, ids)
        self.cache_replies(key, state, out)
        return out

    def cache_replies(self, key: tuple, state: tuple, replies: list[tuple[int, bytes]]) -> None:
        """Remember the replies to a read request together with the data they were built from."""
        if len(self.reply_cache) > 64:
            self.reply_cache.clear()
        self.reply_cache[key] = (state, replies)

    def prerender(self) -> None:
        """Build the replies to the last sync read from the fresh state (off the critical path)."""
        if self.last_read is not None:
            self.live = self._live()
            (dxl_handler if self.protocol == "dynamixel" else fee_handler).prerender(self)
