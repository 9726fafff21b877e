"""The ``couplings:`` section of a hand config: bounds on one joint that depend on another.

Each entry is ``lo(θ_by) ≤ θ_joint ≤ hi(θ_by)``, the tables written as points ``[[by_deg, bound_deg],
...]`` sorted by angle; ``mode`` (``block`` or ``drag``, per entry or for the section) says what
happens when ``by`` moves into the bound (docs/model.md). The model turns each table into a
``PiecewiseLinear`` and the entries into its ``Constraints``; whether the set is feasible is its check.
"""
from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

from controller.errors import UserError
from controller.formats.fields import Fields, to_number, too_large
from controller.formats.yamlio import LineList, line_of

MODES: tuple[str, ...] = ("block", "drag")


@dataclass(frozen=True)
class Table:
    """A coupling table's points: by-angles strictly increasing, bounds, both in degrees."""

    xs: tuple[float, ...]
    ys: tuple[float, ...]


@dataclass(frozen=True)
class Coupling:
    """One entry of the section, as written (channels by name)."""

    joint: str
    by: str
    lo: Table | None
    hi: Table | None
    mode: str = "block"
    name: str = ""
    line: int | None = None


def parse_couplings(document: Any, source: str, channels: Collection[str]) -> tuple[Coupling, ...]:
    """Read and check the ``couplings:`` section (absent: none) against the hand's ``channels``."""
    top = Fields(document, source, "hand config")
    if not top.has("couplings"):
        return ()
    cf = top.mapping("couplings", what="couplings section")
    cf.reject_unknown(("mode", "list"))
    default_mode = cf.string("mode", default="block", choices=MODES)
    items = cf.sequence("list", default=[])
    specs = []
    for i, item in enumerate(items):
        item_line = line_of(items, i)
        if not isinstance(item, dict):
            raise UserError(f"couplings list item {i + 1} must be a mapping with joint:, by: and lo:/hi:",
                            source, item_line)
        f = Fields(item, source, f"coupling {i + 1}")
        f.reject_unknown(("name", "joint", "by", "lo", "hi", "mode"))
        joint = _channel(f, "joint", channels)
        by = _channel(f, "by", channels)
        name = f.string("name", default="")
        mode = f.string("mode", default=default_mode, choices=MODES)
        lo = _table(f, "lo") if f.has("lo") else None
        hi = _table(f, "hi") if f.has("hi") else None
        if lo is None and hi is None:
            raise f.error("a coupling needs a lo: or hi: table (or both): [[by_deg, bound_deg], ...]")
        specs.append(Coupling(joint, by, lo, hi, mode, name, f.line()))
    return tuple(specs)


def _channel(f: Fields, key: str, channels: Collection[str]) -> str:
    name = f.string(key)
    if name not in channels:
        raise f.error(f"{key}: unknown joint {name!r}; expected <finger>.<joint>, one of: {', '.join(channels)}",
                      key)
    return name


def _table(f: Fields, key: str) -> Table:
    seq = f.sequence(key)
    line = f.line(key)
    if len(seq) < 2:
        raise f.error(f"{key} table needs at least 2 points [[by_deg, bound_deg], ...], got {len(seq)}", key)
    xs: list[float] = []
    ys: list[float] = []
    for i, point in enumerate(seq):
        pline = line_of(seq, i) if isinstance(seq, LineList) else line
        if not isinstance(point, list) or len(point) != 2:
            raise UserError(f"{key} point {i + 1} must be a pair [by_deg, bound_deg], got {point!r}", f.source, pline)
        x, y = to_number(point[0]), to_number(point[1])
        if (x is None or y is None) and not (too_large(point[0]) or too_large(point[1])):
            raise UserError(f"{key} point {i + 1} must hold two finite numbers, got {point!r}", f.source, pline)
        if x is None or y is None or abs(x) > 360 or abs(y) > 360:
            raise UserError(f"{key} point {i + 1} must hold angles in degrees within ±360, got {point!r}",
                            f.source, pline)
        if xs and x <= xs[-1]:
            raise UserError(f"{key} points must be sorted by strictly increasing angle: {x:g} follows {xs[-1]:g}",
                            f.source, pline)
        xs.append(x)
        ys.append(y)
    return Table(tuple(xs), tuple(ys))
