"""``handctl scan --port P [--protocol] [--baud N|all] [--ids 1-15]``: find the servos on a bus.

Prints one table row per servo found (baud, id, model, firmware, position, voltage, temperature).
Without ``--ids`` each baud rate gets one broadcast ping (every servo answers in its reply slot, so it
takes about a second per rate); with ``--ids`` only those ids are pinged, which is faster.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from controller.bus import BusError
from controller.bus.cliargs import add_bus_arguments, parse_bauds, resolve_port
from controller.bus.ids import parse_ids
from controller.bus.tables import Reg
from controller.errors import BusFault


@dataclass(frozen=True)
class Found:
    baud: int
    id: int
    model: str
    firmware: int | None
    position: int | None
    voltage_v: float | None
    temperature_c: float | None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scan", help="find servos on a bus (id, model, firmware, position, voltage, temperature)",
                       description="Ping every servo id (or the --ids given) at one or more baud rates and list "
                                   "what answers. Exit 0 if any servo was found, 1 if none.")
    add_bus_arguments(p, "baud rate(s): N, N,M,... or all (default 1000000)")
    p.add_argument("--ids", metavar="IDS", help="only these ids, e.g. 1-15 or 1,3,5-7 (default: all, by broadcast)")
    p.set_defaults(func=run)


def _make_bus(args: argparse.Namespace, baud: int):
    if args.protocol == "dynamixel":
        from controller.bus.dynamixel import DynamixelBus

        return DynamixelBus(args.port, baud, (), configure=False, fast_read=False)
    from controller.bus.feetech import FeetechBus

    return FeetechBus(args.port, baud, (), configure=False, series=args.series)


def _details(bus, info, baud: int) -> Found:
    """Position, voltage and temperature of one found servo (None where it cannot be read)."""
    model = bus.registry.by_number(bus.protocol, info.model_number)
    values: dict[Reg, float | None] = {Reg.PRESENT_POSITION: None, Reg.PRESENT_VOLTAGE: None,
                                       Reg.PRESENT_TEMPERATURE: None}
    if model is not None:
        for reg in values:
            try:
                values[reg] = bus.read_register(info.id, reg, model=model)
            except BusError:
                values[reg] = None
    volts = values[Reg.PRESENT_VOLTAGE]
    position = values[Reg.PRESENT_POSITION]
    return Found(baud=baud, id=info.id, model=info.model_name, firmware=info.firmware,
                 position=None if position is None else int(position),
                 voltage_v=None if volts is None or model is None else volts * model.table.units.voltage_v,
                 temperature_c=values[Reg.PRESENT_TEMPERATURE])


def scan(args: argparse.Namespace) -> list[Found]:
    args.protocol = args.protocol or "dynamixel"
    args.baud = args.baud or "1000000"
    bauds = parse_bauds(args.baud, args.protocol)
    ids = parse_ids(args.ids, protocol=args.protocol) if args.ids else None
    args.port, _ = resolve_port(args.port, args.protocol, bauds[0], None)
    progress = sys.stderr.isatty() and len(bauds) > 1
    found: list[Found] = []
    for baud in bauds:
        if progress:
            print(f"\rscanning {args.port} at {baud} baud ...   ", end="", file=sys.stderr, flush=True)
        bus = _make_bus(args, baud)
        bus.open()
        try:
            for info in bus.scan(ids):
                found.append(_details(bus, info, baud))
        except BusError as err:
            raise BusFault(f"scan of {args.port} at {baud} baud stopped: {err}") from None
        finally:
            bus.close()
    if progress:
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr, flush=True)
    return found


def _cell(value: object, fmt: str = "{}") -> str:
    return "-" if value is None else fmt.format(value)


def format_table(rows: list[Found]) -> str:
    head = ("BAUD", "ID", "MODEL", "FIRMWARE", "POSITION", "VOLTAGE", "TEMP")
    body = [(str(r.baud), str(r.id), r.model, _cell(r.firmware), _cell(r.position),
             _cell(r.voltage_v, "{:.1f} V"), _cell(r.temperature_c, "{:.0f} C")) for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(c.rjust(w) if i in (0, 1, 3, 4, 5, 6) else c.ljust(w) for i, (c, w) in
                       enumerate(zip(row, widths, strict=False))).rstrip() for row in [head, *body]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    rows = scan(args)
    if not rows:
        hint = "" if args.baud == "all" else "; try --baud all"
        other = "feetech" if args.protocol == "dynamixel" else "dynamixel"
        print(f"handctl: no {args.protocol} servos found on {args.port} at {args.baud} baud{hint} "
              f"or --protocol {other}", file=sys.stderr)
        return 1
    print(format_table(rows))
    return 0
