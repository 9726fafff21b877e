"""``--port auto``: find the serial port a hand's servos answer on.

The candidates are the USB-serial adapters pyserial lists (``serial.tools.list_ports``) whose USB
vendor id is one of ``controller/data/usb_adapters.yaml`` (FTDI, CH34x, CP210x, ...); a caller (a
test) may give its own candidate list instead. Each candidate is pinged servo by servo: at the
hand's baud rate first, then at the other rates the hand's models and the SDK share, stopping at the
first rate where a servo answers. ``HANDCTL_AUTO_PORTS`` (device paths separated by ``os.pathsep``)
replaces pyserial's list: an adapter of a kind not in the file, or emulated hands in tests. A
candidate matches when every servo of the hand answers there
with the model the config names. Exactly one match is the port (and the rate it answered at);
none, or two, is one ``UserError`` line that lists what each candidate answered. Nothing is written
to any servo; a port another program holds is skipped and said.
"""
from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources

from controller.errors import PortBusy, UserError

AUTO = "auto"
PORTS_ENV = "HANDCTL_AUTO_PORTS"
_PROBE_FIRST = 3          # at a rate other than the hand's, ids pinged before the rate is given up


@dataclass(frozen=True)
class Adapter:
    """A kind of USB-serial adapter servo buses use."""

    vid: int
    pid: int | None
    name: str


@dataclass(frozen=True)
class Candidate:
    """A serial port worth pinging, and what it is (for the line that names it)."""

    device: str
    description: str = ""


@dataclass(frozen=True)
class Wanted:
    """What the hand config says is on its bus."""

    protocol: str
    baud: int
    models: Mapping[int, str | None]      # servo id -> model name (None: any model)

    @property
    def ids(self) -> list[int]:
        return sorted(self.models)


@dataclass(frozen=True)
class Probe:
    """What one candidate answered: at which rate, how many of the hand's servos, which were wrong."""

    candidate: Candidate
    baud: int | None = None
    found: int = 0
    wrong: tuple[str, ...] = ()     # "servo 3 is XL330-M288"
    problem: str = ""               # busy, cannot open

    def matches(self, total: int) -> bool:
        return self.found == total and not self.wrong and not self.problem

    def summary(self, total: int) -> str:
        if self.problem:
            return f"{self.candidate.device}: {self.problem}"
        if self.baud is None:
            return f"{self.candidate.device}: no servo answered"
        text = f"{self.candidate.device}: {self.found} of {total} servos at {self.baud:,} baud"
        return text + (f" ({'; '.join(self.wrong[:2])})" if self.wrong else "")


@dataclass(frozen=True)
class Detected:
    """The port found, and the line that says so."""

    port: str
    baud: int
    line: str


@cache
def adapters() -> tuple[Adapter, ...]:
    """The adapter kinds of ``controller/data/usb_adapters.yaml``."""
    from controller.formats.fields import Fields
    from controller.formats.yamlio import loads

    source = "controller/data/usb_adapters.yaml"
    text = (resources.files("controller") / "data" / "usb_adapters.yaml").read_text(encoding="utf-8")
    out = []
    for item in Fields(loads(text, source), source, "adapter list").sequence("adapters"):
        f = Fields(item, source, "adapter")
        pid = f.integer("pid", default=None, lo=0, hi=0xFFFF) if f.has("pid") else None
        out.append(Adapter(f.integer("vid", lo=0, hi=0xFFFF), pid, f.string("name")))
    return tuple(out)


def adapter_of(vid: int | None, pid: int | None) -> Adapter | None:
    """The known adapter kind of a USB vendor and product id, or None."""
    if vid is None:
        return None
    return next((a for a in adapters() if a.vid == vid and (a.pid is None or a.pid == pid)), None)


def usb_candidates() -> list[Candidate]:
    """The serial ports pyserial lists whose USB ids are a known adapter's, in device order."""
    from serial.tools import list_ports

    out = []
    for port in sorted(list_ports.comports(), key=lambda p: p.device):
        kind = adapter_of(port.vid, port.pid)
        if kind is not None:
            ids = f"{port.vid:04x}:{port.pid or 0:04x}"
            what = port.description if port.description and port.description != "n/a" else kind.name
            out.append(Candidate(port.device, f"{kind.name} {ids}, {what}" if what != kind.name
                                 else f"{kind.name} {ids}"))
    return out


def default_candidates() -> list[Candidate]:
    """``HANDCTL_AUTO_PORTS`` if set, else ``usb_candidates()``."""
    given = os.environ.get(PORTS_ENV)
    if given:
        return [Candidate(d, f"from {PORTS_ENV}") for d in given.split(os.pathsep) if d]
    return usb_candidates()


def probe_bauds(wanted: Wanted) -> list[int]:
    """The hand's rate, then every other rate all its models and the SDK share, fast to slow."""
    from controller.bus.cliargs import sdk_baud_rates
    from controller.bus.tables import default_registry

    registry = default_registry()
    rates = set(sdk_baud_rates(wanted.protocol))
    for name in {m for m in wanted.models.values() if m is not None}:
        rates &= set(registry.model(name).baud_rates)
    return [wanted.baud, *sorted(rates - {wanted.baud}, reverse=True)]


def probe(candidate: Candidate, wanted: Wanted, bauds: Sequence[int]) -> Probe:
    """Ping the hand's servos on one candidate (module docstring); never raises for what it finds."""
    for baud in bauds:
        try:
            found, wrong = _ping_at(candidate.device, wanted, baud, full=baud == bauds[0])
        except PortBusy as err:
            return Probe(candidate, problem=str(err))
        except UserError as err:
            return Probe(candidate, problem=str(err).removeprefix(f"cannot open port {candidate.device}: "))
        if found or wrong:
            return Probe(candidate, baud, found, tuple(wrong))
    return Probe(candidate)


def _ping_at(device: str, wanted: Wanted, baud: int, full: bool) -> tuple[int, list[str]]:
    """How many of the hand's servos answer at ``baud`` with the right model, and the wrong ones. Not
    ``full`` (a rate other than the hand's): the first few ids only, unless one of them answers."""
    from controller.bus.base import BusError
    from controller.bus.serialbus import SdkBus

    bus: SdkBus
    models = {sid: m for sid, m in wanted.models.items() if m is not None}
    if wanted.protocol == "dynamixel":
        from controller.bus.dynamixel import DynamixelBus

        bus = DynamixelBus(device, baud, (), models=models, configure=False, fast_read=False, warn=_quiet)
    else:
        from controller.bus.feetech import FeetechBus

        bus = FeetechBus(device, baud, (), models=models, configure=False, warn=_quiet)
    found = 0
    wrong: list[str] = []
    bus.open()
    try:
        for n, sid in enumerate(wanted.ids):
            if not full and n >= _PROBE_FIRST and not (found or wrong):
                break
            try:
                info = bus.ping(sid)
            except BusError:
                info = None
            if info is None:
                continue
            if models.get(sid) in (None, info.model_name):
                found += 1
            else:
                wrong.append(f"servo {sid} is {info.model_name}, not {models[sid]}")
    finally:
        with contextlib.suppress(Exception):
            bus.close()
    return found, wrong


def _quiet(_message: str) -> None:
    """The latency-timer advice of a port that is only pinged: not said (the bus that runs says it)."""


def detect(wanted: Wanted, candidates: Callable[[], Sequence[Candidate]] = default_candidates) -> Detected:
    """The one candidate on which the hand's servos answer (module docstring); UserError otherwise."""
    found = list(candidates())
    total = len(wanted.ids)
    if not found:
        names = ", ".join(a.name for a in adapters())
        raise UserError(f"--port auto: no USB serial adapter found ({names}); plug the hand's adapter in, or give "
                        f"--port PATH")
    bauds = probe_bauds(wanted)
    probes = [probe(c, wanted, bauds) for c in found]
    hits = [p for p in probes if p.matches(total)]
    if len(hits) == 1:
        hit = hits[0]
        assert hit.baud is not None
        what = f"{hit.candidate.description}, " if hit.candidate.description else ""
        other = "" if hit.baud == wanted.baud else f"; the hand config says {wanted.baud:,}"
        return Detected(hit.candidate.device, hit.baud, f"port auto: {hit.candidate.device} ({what}{total} of {total} "
                                                        f"servos at {hit.baud:,} baud{other})")
    said = "; ".join(p.summary(total) for p in probes)
    if hits:
        raise UserError(f"--port auto: the hand's {total} servos answer on {len(hits)} ports ({said}); give one "
                        f"with --port")
    raise UserError(f"--port auto: no port has the hand's {total} servos ({said}); give --port PATH")


def only_adapter(candidates: Callable[[], Sequence[Candidate]] = default_candidates) -> Candidate:
    """Without a hand to match (``scan``): the one candidate there is; UserError for none or several."""
    found = list(candidates())
    if len(found) == 1:
        return found[0]
    if not found:
        names = ", ".join(a.name for a in adapters())
        raise UserError(f"--port auto: no USB serial adapter found ({names}); give --port PATH")
    raise UserError(f"--port auto: {len(found)} serial adapters ({', '.join(c.device for c in found)}) and no hand "
                    f"config to tell them apart; give one with --port")


def wanted_of(protocol: str, baud: int, models: Mapping[int, str | None]) -> Wanted:
    """A ``Wanted`` from a hand's bus settings and wiring (ids and model names)."""
    if not models:
        raise UserError("--port auto needs the hand's servos (a hand config with a servos: section)")
    return Wanted(protocol, int(baud), dict(models))


def resolve(port: str | None, protocol: str, baud: int, models: Mapping[int, str | None],
            say: Callable[[str], None] | None = None,
            candidates: Callable[[], Sequence[Candidate]] | None = None) -> tuple[str | None, int]:
    """``port`` as given, or for ``auto`` the port detected (said through ``say``) and its rate."""
    if port != AUTO:
        return port, baud
    found = detect(wanted_of(protocol, baud, models), candidates or default_candidates)
    if say is not None:
        say(found.line)
    return found.port, found.baud
