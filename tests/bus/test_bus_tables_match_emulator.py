"""The controller's control tables and the emulator's agree on every model both know.

The two sides keep their own tables on purpose (firmware_sim never imports the controller), so a
new or changed servo model is written twice; this is the check that the two copies say the same
thing: model number, byte order, every register's address and size, and the operating-mode codes.
Each side is also pinned to the vendor manuals by its own golden test (tests/bus/test_bus_tables.py,
tests/firmware_sim/test_fsim_tables.py). docs/recipes.md "A new servo model".
"""
from __future__ import annotations

import pytest

from controller.bus.tables import default_registry
from firmware_sim.tables import available_models, load_table

CONTROLLER = default_registry().models
EMULATED = set(available_models())
# Models the controller drives but the emulator does not model (and why).
NOT_EMULATED = {"XC430-W150": "the W240's twin with another gear ratio; the emulator has the W240"}
BOTH = sorted(set(CONTROLLER) & EMULATED)


def test_every_model_is_on_both_sides_or_listed() -> None:
    assert set(CONTROLLER) - EMULATED == set(NOT_EMULATED)
    assert set(CONTROLLER) >= EMULATED, "the emulator has a model the controller cannot drive"


@pytest.mark.parametrize("name", BOTH)
def test_model_number_and_byte_order(name: str) -> None:
    ours, theirs = CONTROLLER[name], load_table(name)
    assert ours.info.model_number == theirs.model_number
    assert ours.table.big_endian == (theirs.byteorder == "big")


@pytest.mark.parametrize("name", BOTH)
def test_every_register_has_the_same_address_and_size(name: str) -> None:
    """By address: the two sides name some registers differently (``return_delay`` here,
    ``return_delay_time`` there, as the e-manual does), but a register's place is the fact."""
    ours, theirs = CONTROLLER[name].table, load_table(name)
    at = {r.addr: r for r in theirs.registers.values()}
    for reg, register in ours.registers.items():
        emulated = at.get(register.address)
        assert emulated is not None, f"{name}: {reg.value} at {register.address} is not in the emulator's table"
        assert register.size == emulated.size, f"{name}: {reg.value} ({emulated.name}) size"
        assert (register.area.value == "eeprom") == emulated.eeprom, f"{name}: {reg.value} ({emulated.name}) area"


@pytest.mark.parametrize("name", BOTH)
def test_operating_mode_codes(name: str) -> None:
    ours, theirs = CONTROLLER[name].table, load_table(name)
    assert {mode.value for mode in ours.operating_modes} == set(theirs.operating_modes)
    coded = {mode.value: code for mode, code in ours.operating_modes.items() if code is not None}
    assert coded == {k: v for k, v in theirs.operating_modes.items() if k in coded}   # None: no mode register
