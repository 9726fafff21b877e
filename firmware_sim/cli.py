"""Command line: `python -m firmware_sim --protocol dynamixel --model XL330-M288 --ids 1-15 ...`.

Prints the pty path as the first line of stdout (flushed), serves until SIGINT/SIGTERM, exits 0.
A bad option or file prints one line `FILE:LINE: message` (or `firmware_sim: message`) and exits 1;
argparse usage errors exit 2.
"""
from __future__ import annotations

import argparse
import sys

from firmware_sim.options import PROTOCOLS, Plant, SimOptions, default_plant, parse_id_list
from firmware_sim.yamlfile import SimConfigError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m firmware_sim",
                                description="Servo-bus firmware emulator on a pty (Dynamixel 2.0, Feetech).")
    p.add_argument("--protocol", choices=PROTOCOLS, default=None,
                   help="bus protocol (default: the hand config's, else dynamixel)")
    p.add_argument("--model", default=None, help="servo model, e.g. XL330-M288, XC330-T288, XM430-W350, "
                   "STS3215, SCS0009 (default: per hand config, else XL330-M288 / STS3215)")
    p.add_argument("--ids", default=None, help="servo ids: 1-15 or 1,3,5-7")
    p.add_argument("--baud", type=int, default=1_000_000, help="servo baud rate (default 1000000)")
    p.add_argument("--hand", default=None, help="hand config (configs/hand.yaml): servos + simulated hand")
    p.add_argument("--calibration", default=None,
                   help="with --hand: place every shaft in this calibration's frame, just powered on "
                        "(handctl's YAML or LeRobot's JSON; default: the one the hand config names)")
    p.add_argument("--link", default=None, help="also make a symlink to the pty at this path")
    p.add_argument("--faults", default=None, help="fault spec, e.g. 'drop:id=3,rate=0.2;vanish:id=5,at=1,for=0.5'")
    p.add_argument("--seed", type=int, default=0, help="random seed for faults (default 0)")
    p.add_argument("--trace", default=None, help="write t, joint angles, servo ticks and load to this CSV")
    p.add_argument("--wire-timing", action="store_true", help="delay replies by bytes×10/baud + Return Delay")
    p.add_argument("--plant", choices=[x.value for x in Plant], default=None,
                   help="what simulates the hand: quasi-static (default, exact reference; or $FIRMWARE_SIM_PLANT) "
                        "or mujoco (dynamics, contact and objects; the [sim] extra)")
    p.add_argument("--object", action="append", default=[], metavar="SPEC",
                   help="with --plant mujoco: an object fixed in the scene, e.g. "
                        "cylinder:radius=0.03,height=0.12,pos=0,-0.04,0.12 (also sphere, box; repeatable)")
    p.add_argument("--side", choices=("right", "left"), default=None,
                   help="with --plant mujoco: which hand (default: the config's side:, else right)")
    p.add_argument("--any-baud", action="store_true",
                   help="answer whatever line speed the client sets (default: only at the servo's baud)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        opts = SimOptions(protocol=args.protocol, model=args.model,
                          ids=parse_id_list(args.ids, args.protocol) if args.ids else [], baud=args.baud,
                          hand=args.hand, calibration=args.calibration,
                          link=args.link, faults=args.faults, seed=args.seed, trace=args.trace,
                          wire_timing=args.wire_timing, strict_baud=not args.any_baud,
                          plant=Plant(args.plant) if args.plant else default_plant(args.hand is not None),
                          objects=list(args.object), side=args.side)
        from firmware_sim.server import Server, install_signal_stop

        server = Server(opts)
    except SimConfigError as exc:
        print(str(exc) if exc.file else f"firmware_sim: {exc}", file=sys.stderr)
        return 1
    install_signal_stop(server)
    print(server.path, flush=True)
    try:
        server.serve()
    finally:
        server.close()
    return 0
