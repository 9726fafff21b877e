"""The ``bus:`` section of a hand config: how the hand is wired and how fast the loop runs.

``protocol`` (dynamixel or feetech), ``baud``, ``rate_hz``, ``feedback_every`` (a sync read on every
k-th tick), ``write_eeprom`` (false: never write a servo's EEPROM) and ``return_delay_us`` (the
Return Delay Time every servo gets, written only where it differs; docs/bus.md "Return Delay
Time" names the default's source), each with its default when the section or the field is left out
(docs/play.md). Command-line flags override them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from controller.formats.fields import Fields

PROTOCOLS: tuple[str, ...] = ("dynamixel", "feetech")
MIN_BAUD, MAX_BAUD = 1200, 10_500_000     # the range both vendors' servos and adapters span
_FIELDS = ("protocol", "baud", "rate_hz", "feedback_every", "write_eeprom", "return_delay_us")
MAX_RETURN_DELAY_US = 508.0     # Return Delay Time 254 × 2 us, the widest both vendors' tables take


@dataclass(frozen=True)
class BusSection:
    """The section, with its defaults."""

    protocol: str = "dynamixel"
    baud: int = 1_000_000
    rate_hz: float = 100.0
    feedback_every: int = 1
    write_eeprom: bool = True       # false: never write a servo's EEPROM (return delay, mode, status level)
    return_delay_us: float = 0.0    # Return Delay Time: 0 = reply at once (docs/bus.md "Return Delay Time")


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
                      write_eeprom=f.boolean("write_eeprom", d.write_eeprom),
                      return_delay_us=f.number("return_delay_us", d.return_delay_us, lo=0.0, hi=MAX_RETURN_DELAY_US))
