"""Emulator options shared by the CLI and the in-process API, with their validation."""
from __future__ import annotations

import enum
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

from firmware_sim.ids import check_ids, parse_ids
from firmware_sim.yamlfile import SimConfigError

PROTOCOLS = ("dynamixel", "feetech")
DEFAULT_MODEL = {"dynamixel": "XL330-M288", "feetech": "STS3215"}


class Plant(enum.Enum):
    """What simulates the hand the servos pull on."""

    QUASI_STATIC = "quasi-static"     # firmware_sim/hand.py: the exact reference, no extra needed
    MUJOCO = "mujoco"                 # firmware_sim/mujoco_plant.py: dynamics, contact, objects ([sim])


PLANT_ENV = "FIRMWARE_SIM_PLANT"


def default_plant(has_hand: bool) -> Plant:
    """The plant of an emulator started with a hand but no plant named: $FIRMWARE_SIM_PLANT (so a
    whole test suite can run on the MuJoCo plant), else quasi-static. Without a hand: quasi-static."""
    value = os.environ.get(PLANT_ENV)
    if not value or not has_hand:
        return Plant.QUASI_STATIC
    try:
        return Plant(value)
    except ValueError:
        raise SimConfigError(f"${PLANT_ENV}={value!r}, expected quasi-static or mujoco") from None


def parse_id_list(text: str, protocol: str | None = None) -> list[int]:
    """`1-15`, `1,3,5-7` → sorted unique ids; SimConfigError with the expected form."""
    return parse_ids(str(text), protocol, "--ids")


@dataclass
class SimOptions:
    protocol: str | None = None
    model: str | None = None
    ids: list[int] = field(default_factory=list)
    baud: int = 1_000_000
    hand: str | None = None
    calibration: str | None = None                      # the shafts' frame (default: the hand's own file)
    link: str | None = None
    faults: str | None = None
    seed: int = 0
    trace: str | None = None
    wire_timing: bool = False
    step_mode: bool = False
    strict_baud: bool = True
    plant: Plant = Plant.QUASI_STATIC
    objects: list[str] = field(default_factory=list)    # --object specs (MuJoCo plant only)
    side: str | None = None                             # MuJoCo plant: None = the config's side:, else right

    @staticmethod
    def normalize_ids(ids: Iterable[int] | str | None, protocol: str | None = None) -> list[int]:
        if ids is None:
            return []
        if isinstance(ids, str):
            return parse_id_list(ids, protocol)
        return check_ids(ids, protocol, "ids")
