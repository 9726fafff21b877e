"""Command-line helpers shared by the bus commands (scan, torque) and anyone else who opens a bus:
``--ids`` lists, ``--baud N|all``, and the baud rates worth trying per protocol."""
from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping

from controller.bus.tables import default_registry
from controller.errors import UserError


def sdk_baud_rates(protocol: str) -> tuple[int, ...]:
    if protocol == "dynamixel":
        from controller.bus import dynamixel

        return tuple(dynamixel.SDK_BAUD_RATES)
    from controller.bus import feetech

    return tuple(feetech.SDK_BAUD_RATES)


def scan_baud_rates(protocol: str) -> list[int]:
    """Every rate a known servo model of ``protocol`` can be set to that the SDK can open, 1 Mbps and
    the factory defaults first, then the rest from fast to slow."""
    sdk = set(sdk_baud_rates(protocol))
    rates = {r for m in default_registry().of_protocol(protocol) for r in m.baud_rates if r in sdk}
    first = [r for r in (1_000_000, 57_600, 115_200) if r in rates]
    return first + sorted(rates - set(first), reverse=True)


def parse_bauds(text: str, protocol: str) -> list[int]:
    """``--baud``: one rate, a comma list, or ``all``; checked against the SDK's list."""
    if text.strip().lower() == "all":
        return scan_baud_rates(protocol)
    sdk = sdk_baud_rates(protocol)
    out: list[int] = []
    for part in text.split(","):
        try:
            baud = int(part.strip())
        except ValueError:
            raise UserError(f"--baud {text!r}: expected a baud rate such as 1000000, a comma list, or all") from None
        if baud not in sdk:
            raise UserError(f"--baud {baud}: the {protocol} SDK cannot open that rate; it can: "
                            f"{', '.join(str(b) for b in sdk)}")
        out.append(baud)
    return out


def add_bus_arguments(p: argparse.ArgumentParser, baud_help: str) -> None:
    """--port, --protocol, --baud, --series; protocol and baud default to None (the command decides)."""
    p.add_argument("--port", required=True, metavar="PORT", help="serial port, e.g. /dev/ttyUSB0, or auto (docs/bus.md)")
    p.add_argument("--protocol", choices=("dynamixel", "feetech"), default=None,
                   help="servo protocol (default dynamixel)")
    p.add_argument("--baud", metavar="N", default=None, help=baud_help)
    p.add_argument("--series", choices=("sts", "scs"), default=None,
                   help="Feetech only: STS/SMS (little-endian, default) or SCS (big-endian) servos")


def resolve_port(port: str, protocol: str, baud: int, models: Mapping[int, str | None] | None) -> tuple[str, int]:
    """``--port auto`` for the commands that open a bus themselves (scan, torque): the port the hand's
    servos answer on when a hand is given (``models``), else the one USB adapter there is; said in
    one line. Any other port as given."""
    from controller.bus import autodetect

    if port != autodetect.AUTO:
        return port, baud
    if models:
        found, rate = autodetect.resolve(port, protocol, baud, models, say=_say)
        assert found is not None
        return found, rate
    only = autodetect.only_adapter()
    _say(f"port auto: {only.device}" + (f" ({only.description})" if only.description else ""))
    return only.device, baud


def _say(line: str) -> None:
    print(f"handctl: {line}", file=sys.stderr)
