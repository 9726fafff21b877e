"""The ``bus:`` section of a hand config: how the hand is wired and how fast the loop runs.

``protocol`` (dynamixel or feetech), ``baud``, ``rate_hz``, ``feedback_every`` (a sync read on every
k-th tick) and ``write_eeprom`` (false: never write a servo's EEPROM), each with its default when
the section or the field is left out (docs/play.md). Command-line flags override them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from controller.formats.fields import Fields

PROTOCOLS: tuple[str, ...] = ("dynamixel", "feetech")
MIN_BAUD, MAX_BAUD = 1200, 10_500_000     # the range both vendors' servos and adapters span
_FIELDS = ("protocol", "baud", "rate_hz", "feedback_every", "write_eeprom")


@dataclass(frozen=True)
class BusSection:
    """The section, with its defaults."""

    protocol: str = "dynamixel"
    baud: int = 1_000_000
    rate_hz: float = 100.0
    feedback_every: int = 1
    write_eeprom: bool = True       # false: never write a servo's EEPROM (return delay, mode, status level)


def parse_bus(document: Any, source: str) -> BusSection:
    """Read and check the ``bus:`` section of a hand config document (absent: the defaults)."""
    top = Fields(document, source, "hand config")
    f = top.mapping("bus", default=None, what="bus section")
    if f is None:
        return BusSection()
    f.reject_unknown(_FIELDS)
    d = BusSection()
    return BusSection(protocol=f.string("protocol", d.protocol, choices=PROTOCOLS),
                      baud=f.integer("baud", d.baud, lo=MIN_BAUD, hi=MAX_BAUD),
                      rate_hz=f.number("rate_hz", d.rate_hz, lo=0.0, lo_open=True, hi=10_000.0),
                      feedback_every=f.integer("feedback_every", d.feedback_every, lo=1, hi=1000),
                      write_eeprom=f.boolean("write_eeprom", d.write_eeprom))
