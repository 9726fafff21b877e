"""``handctl torque off|on --port P [--protocol] [--baud] [--ids 1-15 | --hand HAND]``.

``off`` makes the hand limp: one broadcast write reaches every servo on the line (known or not),
then every listed (or found) servo is checked one by one; then what a killed calibration left
(operating mode, goal current, torque or PWM limit, status return level) is put back as ``play``
puts it back (controller/play/hygiene.py), one line per change. ``on`` holds the servos where they
are. A servo that does not confirm is named and the exit code is 3.
"""
from __future__ import annotations

import argparse
import sys

from controller.bus import BusError
from controller.bus.cliargs import add_bus_arguments, parse_bauds, resolve_port
from controller.bus.ids import parse_ids
from controller.bus.serialbus import SdkBus, format_ids
from controller.errors import BusFault, UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("torque", help="torque off (a limp hand) or on, for every servo on a bus",
                       description="Switch servo torque. `off` is broadcast to every servo on the line and then "
                                   "confirmed per servo; `on` is sent to the servos given by --ids or --hand, or "
                                   "found by a scan.")
    p.add_argument("state", choices=("off", "on"), help="off: limp; on: hold the present position")
    add_bus_arguments(p, "baud rate (default 1000000, or the hand config's)")
    p.add_argument("--ids", metavar="IDS", help="servo ids, e.g. 1-15 (default: the hand's, else all that answer)")
    p.add_argument("--hand", metavar="HAND", help="hand config: its servo ids, models, protocol and baud")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.config.bus import BusSection
    from controller.config.handconfig import load_hand_config

    config = load_hand_config(args.hand) if args.hand else None
    section = config.bus if config is not None else BusSection()
    hand_ids = list(config.wiring.ids) if config is not None else []
    protocol = args.protocol or section.protocol
    bauds = parse_bauds(args.baud or str(section.baud), protocol)
    if len(bauds) != 1:
        raise UserError("--baud: torque needs one baud rate (use handctl scan --baud all to find it)")
    ids = parse_ids(args.ids, protocol=protocol) if args.ids else hand_ids
    models = {i: m for i, m in config.wiring.models.items() if i in ids} if config is not None else None
    args.port, bauds[0] = resolve_port(args.port, protocol, bauds[0], models)

    bus: SdkBus
    if protocol == "dynamixel":
        from controller.bus.dynamixel import DynamixelBus

        bus = DynamixelBus(args.port, bauds[0], (), configure=False, fast_read=False)
    else:
        from controller.bus.feetech import FeetechBus

        bus = FeetechBus(args.port, bauds[0], (), configure=False, series=args.series)
    on = args.state == "on"
    bus.open()
    try:
        if not on:
            bus.torque_off_broadcast()
        if not ids:
            ids = [info.id for info in bus.scan()]
            if not ids:
                raise BusFault(f"no {protocol} servo answered on {args.port} at {bauds[0]} baud" +
                               ("; the broadcast torque off was sent anyway" if not on else ""))
        missing = bus.add_servos(ids, required=False)
        present = [i for i in ids if i not in missing]
        if present:
            bus.set_torque(present, on)
        if missing:
            raise BusFault(f"servo {format_ids(missing)} did not answer; torque {args.state} confirmed for "
                           f"{format_ids(present) if present else 'none'}")
        print(f"torque {args.state}: servo {format_ids(present)} on {args.port}", flush=True)
        if not on:
            _restore_settings(bus, present, args.hand)
        return 0
    except BusError as err:
        raise BusFault(f"torque {args.state} stopped: {err}") from None
    finally:
        bus.close()


def _restore_settings(bus: SdkBus, ids: list[int], hand: str | None) -> None:
    """Once limp: every register a calibration changes back where play expects it, one line each
    (EEPROM only if the hand config allows it)."""
    from controller.play.hygiene import check_servo_modes

    write_eeprom = True
    modes = None
    if hand:
        from controller.config.handconfig import load_hand_config
        from controller.play.frame import play_modes

        config = load_hand_config(hand)
        write_eeprom = config.bus.write_eeprom
        try:    # 1:1 servos stay in extended position mode; a file of ids and models only has none
            modes = play_modes(config.servos, bus)
        except UserError:
            modes = None

    def say(line: str) -> None:
        print(f"handctl: note: {line}", file=sys.stderr)

    try:
        check_servo_modes(bus, ids, write_eeprom, say=say, modes=modes)
    except BusError as err:
        raise BusFault(f"torque off confirmed, but the servos' settings could not be put back: {err}") from None
