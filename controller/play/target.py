"""Where `play` and `calibrate` send their bytes: a real port, the built-in emulator, or nowhere.

``target_bus`` is a context manager that yields an open ``Bus`` and a one-line description:
- ``--port P``: the vendor-SDK driver on that port (``controller.bus.open_bus``); ``--port auto``: the
  one port the hand's servos answer on (``controller.bus.autodetect``, said in one line);
- no port: ``firmware_sim`` started in its own process with the hand config, then the same driver
  on its pty — identical code paths below the bus;
- ``--dry-run``: a ``DryRunBus`` that prints every goal it would send and reports ideal servos.
It closes what it opened, in reverse order, whatever happens inside the block.
"""
from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TextIO

from controller.bus.base import Bus, BusError, ServoInfo, ServoState
from controller.config.servos import Transmission
from controller.errors import BusFault, UserError
from controller.play.clock import Clock
from controller.transmission.mapping import TendonMapping

if TYPE_CHECKING:
    from controller.model.hand import HandModel

class DryRunBus(Bus):
    """No hardware: prints each sync-write as one line; servos are ideal (present = last goal)."""

    protocol = "dry-run"

    def __init__(self, mapping: TendonMapping, out: TextIO | None = None, clock: Clock | None = None) -> None:
        self.ids = mapping.ids
        self.positions = dict(zip(mapping.ids, mapping.zero_ticks, strict=True))
        self.out = out if out is not None else sys.stdout
        self.clock = clock
        self._t0: float | None = None
        self.is_open = False

    def open(self) -> None:
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def ping(self, servo_id: int) -> ServoInfo | None:
        return ServoInfo(servo_id, 0, "dry-run") if servo_id in self.positions else None

    def scan(self, ids: Sequence[int] | None = None) -> list[ServoInfo]:
        return [ServoInfo(i, 0, "dry-run") for i in (ids or self.ids) if i in self.positions]

    def _stamp(self) -> str:
        if self.clock is None:
            return ""
        now = self.clock.now()
        if self._t0 is None:
            self._t0 = now
        return f"{now - self._t0:9.4f} "

    def set_torque(self, ids: Sequence[int], on: bool) -> None:
        self.out.write(f"{self._stamp()}torque {'on' if on else 'off'} {','.join(map(str, ids))}\n")

    def write_goals(self, goals: Mapping[int, int]) -> None:
        self.positions.update(goals)
        self.out.write(self._stamp() + "goal " + " ".join(f"{sid}:{g}" for sid, g in goals.items()) + "\n")

    def read_states(self, ids: Sequence[int], fields: Iterable[object] | None = None,
                    while_waiting: Callable[[], None] | None = None) -> dict[int, ServoState]:
        if while_waiting is not None:
            while_waiting()
        return {sid: ServoState(sid, self.positions[sid]) for sid in ids}

    def reboot(self, servo_id: int) -> None:
        self.out.write(f"{self._stamp()}reboot {servo_id}\n")


def _note(message: str) -> None:
    """What the bus did or advises at open (a register it set, the latency timer): a note."""
    print(f"handctl: note: {message}", file=sys.stderr)


@contextlib.contextmanager
def target_bus(hand: HandModel, mapping: TendonMapping, port: str | None, protocol: str | None, baud: int | None,
               dry_run: bool = False, sim_faults: str | None = None, clock: Clock | None = None,
               out: TextIO | None = None, find_frames: bool = True) -> Iterator[tuple[Bus, str]]:
    """An open bus for ``mapping``'s servos (see the module docstring); closes it on exit.
    ``find_frames``: put every 1:1 servo into the calibration's turn (controller/play/frame.py);
    off for a calibration, which measures a new frame rather than trusting the old one."""
    bus: Bus
    if dry_run:
        if port is not None:
            raise UserError("--dry-run sends nothing, so it takes no --port")
        bus = DryRunBus(mapping, out=out, clock=clock)
        bus.open()
        try:
            yield bus, "dry run (nothing is sent)"
        finally:
            bus.close()
        return
    with contextlib.ExitStack() as stack:
        if port is None:
            port, what = _start_emulator(stack, hand, protocol, baud, sim_faults, mapping.calibration.source)
        else:
            if sim_faults:
                raise UserError("--sim-faults is for the built-in emulator; it cannot be used with --port")
            port, baud = _resolve_port(port, hand, mapping, protocol, baud)
            what = f"port {port}"
        settings = hand.config.bus
        bus = _open(protocol, port, baud, mapping, hand, settings.write_eeprom)
        stack.callback(bus.close)
        _check_modes(bus, hand, mapping, settings.write_eeprom, find_frames)
        yield bus, f"{what} ({bus.protocol})"


def _resolve_port(port: str, hand: HandModel, mapping: TendonMapping, protocol: str | None,
                  baud: int | None) -> tuple[str, int | None]:
    """``auto``: the port the mapping's servos answer on, and the rate they answered at (said)."""
    from controller.bus import autodetect

    if port != autodetect.AUTO:
        return port, baud
    settings, models = hand.config.bus, hand.config.wiring.models
    found, rate = autodetect.resolve(port, protocol or settings.protocol, baud or settings.baud,
                                     {sid: models.get(sid) for sid in mapping.ids},
                                     say=lambda line: print(f"handctl: {line}", file=sys.stderr))
    assert found is not None
    return found, rate


def _open(protocol: str | None, port: str, baud: int | None, mapping: TendonMapping, hand: HandModel,
          write_eeprom: bool = True) -> Bus:
    from controller.bus import open_bus

    try:   # configure (Return Delay 0, replies to every instruction) writes EEPROM: only if allowed
        return open_bus(protocol, port, baud, list(mapping.ids), hand=hand.config, warn=_note, configure=write_eeprom)
    except BusError as err:
        raise BusFault(f"cannot bring up the bus on {port}: {err}", err.servo_id) from None


def _check_modes(bus: Bus, hand: HandModel, mapping: TendonMapping, write_eeprom: bool, find_frames: bool) -> None:
    """Every servo back in the mode play expects with its full force limit (controller/play/hygiene.py),
    then every 1:1 servo in the calibration's turn (controller/play/frame.py)."""
    from controller.play import frame
    from controller.play.hygiene import check_servo_modes, return_delay_notes

    specs = hand.config.servos
    try:
        check_servo_modes(bus, mapping.ids, write_eeprom, say=_note, modes=frame.play_modes(specs, bus))
        if not write_eeprom:
            for line in return_delay_notes(bus, mapping.ids):
                _note(line)
        if find_frames:
            ids = frame.multi_turn_ids(specs, bus)
            limits = {sid: (mapping.min_ticks[mapping.index_of(sid)], mapping.max_ticks[mapping.index_of(sid)])
                      for sid in ids}
            frame.find_frames(bus, ids, limits, write_eeprom, say=_note)
            frame.keep_after_reboot(bus, ids, limits, write_eeprom, say=_note)
    except BusError as err:
        raise BusFault(f"cannot check the servos' modes on {getattr(bus, 'port_name', 'the bus')}: {err}",
                       err.servo_id) from None


def _start_emulator(stack: contextlib.ExitStack, hand: HandModel, protocol: str | None, baud: int | None,
                    faults: str | None, calibration: str | None = None) -> tuple[str, str]:
    """firmware_sim on a pty for ``hand``, its shafts in ``calibration``'s frame (the file play uses,
    so the emulated hand starts "just powered on" in it), when that is a file."""
    try:
        from firmware_sim import Emulator
        from firmware_sim.emulator import EmulatorError
        from firmware_sim.yamlfile import SimConfigError
    except ImportError as err:  # pragma: no cover - firmware_sim ships with handctl
        raise UserError(f"no --port given and the built-in emulator is unavailable ({err})") from None
    kwargs: dict[str, Any] = {"hand": hand.source, "faults": faults or None}
    if calibration is not None and os.path.isfile(calibration):
        kwargs["calibration"] = calibration
    settings = hand.config.bus
    kwargs["protocol"] = protocol or settings.protocol
    kwargs["baud"] = baud or settings.baud
    try:
        emu = Emulator(**kwargs)
        stack.enter_context(emu)
    except SimConfigError as err:
        raise UserError(f"built-in emulator: {err}") from None
    except (EmulatorError, OSError) as err:
        raise BusFault(f"the built-in emulator did not start: {err}") from None
    # it stands in for a hand that was set up before (its Return Delay Time, in 2 us units), so each
    # run does not repeat the note of a first run on real servos
    for sid in emu.ids():
        with contextlib.suppress(EmulatorError):
            emu.set_register(sid, "return_delay_time", round(settings.return_delay_us / 2))
    if kwargs["protocol"] == "dynamixel":   # and its 1:1 servos already in Extended Position Control Mode (4)
        for spec in hand.config.servos:
            if spec.transmission is not Transmission.TENDON:
                with contextlib.suppress(EmulatorError, KeyError):
                    emu.set_register(spec.id, "operating_mode", 4)
    return emu.port, f"built-in emulator on {emu.port}"


