"""``handctl mirror HAND.yaml --out OTHER.yaml``: the same hand built for the other side.

Joint angles mean the same motion on both hands (the abduction sign convention: positive = toward
the little finger, on the left and the right hand alike; docs/hands.md), so the joints, ranges and
couplings stay as they are. What a mirror image changes is which way the servos turn: a servo whose
shaft lies in the mirror plane turns the other way, so every servo's ``direction`` (tendon) or
``inverted`` (linear, coupled) flips — except one on ``wrist.flex``, whose shaft is across the
mirror plane (ORCA's left and right v2.1 maps differ in exactly this way). ``side`` flips. Servo ids
and wiring are kept; edit them if the other hand is wired differently.

A maker who builds the other side differently says so in ``servos.other_side: {reversed: [ids]}``
(HopeJr: LeRobot's LEFT_HAND_INVERSIONS): then exactly those servos turn the reversed way on the
mirrored hand, and its own ``other_side`` lists the ones reversed on this hand, so mirroring back
gives this config again.

A nominal calibration (config-derived, not measured) is mirrored with the config; a measured one
belongs to one physical hand and is not: the mirrored hand needs its own ``handctl calibrate``.
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from controller.errors import UserError
from controller.formats.safe_write import Overwrite, check_destination, write_text
from controller.hands.emit import dump

KEEPS_DIRECTION = ("wrist.flex",)


def _plain(data: Any) -> Any:
    """LineDict/LineList → dict/list (deep)."""
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_plain(v) for v in data]
    return data


def mirror_data(data: dict[str, Any]) -> dict[str, Any]:
    """The mirrored config data (module docstring); the input is not changed."""
    out = copy.deepcopy(_plain(data))
    side = out.get("side", "right")
    out["side"] = "left" if side == "right" else "right"
    servos = out.get("servos")
    if isinstance(servos, dict):
        defaults = servos.get("defaults") or {}
        default_direction = int(defaults.get("direction", 1))
        other = servos.get("other_side")
        maker = set(other.get("reversed") or []) if isinstance(other, dict) else None
        here = []
        for entry in servos.get("list") or []:
            if not isinstance(entry, dict):
                continue
            tendon = entry.get("transmission", defaults.get("transmission", "tendon")) == "tendon"
            reversed_here = (int(entry.get("direction", default_direction)) < 0 if tendon
                             else bool(entry.get("inverted", False)))
            if reversed_here:
                here.append(entry.get("id"))
            if maker is not None:
                reverse = entry.get("id") in maker           # the maker's own build of that side
            else:
                reverse = reversed_here == (entry.get("channel") in KEEPS_DIRECTION)
            if tendon:
                entry["direction"] = -1 if reverse else 1
            else:
                entry["inverted"] = reverse
        if maker is not None:
            servos["other_side"] = {"reversed": here}
    return out


def mirror_file(path: str | Path, out: str | Path, force: bool = False) -> list[str]:
    """Write the mirrored config (and a nominal calibration; existing files only with ``force``)."""
    from controller.model.hand import load_hand
    from controller.play.config import load_play_setup

    src = Path(path)
    hand = load_hand(src)                       # a bad config fails here, with its own FILE:LINE
    out = Path(out)
    data = mirror_data(hand.config.document)     # the file's data as written, not its parsed sections
    lines = []
    cal_name = out.stem + ".calibration.yaml"
    has_cal = "calibration" in data or src.with_name(src.stem + ".calibration.yaml").exists()
    if has_cal:
        data["calibration"] = cal_name
    header = (f"The {data['side']} hand mirrored from {src} by `handctl mirror` (docs/hands.md): servo\n"
              f"directions flipped (wrist.flex kept), side {data['side']}. The original's comments are not kept.")
    check_destination(out, Overwrite.REFUSE, force, "--out")
    if has_cal:
        check_destination(out.with_name(cal_name), Overwrite.REFUSE, force, "--out")
    try:
        write_text(out, dump(data, header), Overwrite.REFUSE, force, "--out")
    except OSError as err:
        raise UserError(f"cannot write {out}: {err.strerror}") from None
    lines.append(f"wrote {out} (side {data['side']})")
    if has_cal and "servos" in data:
        try:
            setup = load_play_setup(hand)
        except UserError:
            return [*lines, f"{src} has no usable calibration; calibrate {out.name} before playing it"]
        if setup.calibration.method == "nominal":
            flipped = _flipped(hand.config.document, data)
            lines.append(_mirror_nominal(setup, out.with_name(cal_name), out, force, flipped))
        else:
            lines.append(f"{setup.calibration_file} was measured on the {hand.side.value} hand: run `handctl "
                         f"calibrate --hand {out}` to make {cal_name}")
    return lines


def _flipped(before: Any, after: dict[str, Any]) -> set[int]:
    """Ids of the servos whose direction (or inverted) the mirror changed."""
    def senses(data: Any) -> dict[Any, tuple[Any, Any]]:
        servos = data.get("servos") if isinstance(data, dict) else None
        if not isinstance(servos, dict):
            return {}
        default = (servos.get("defaults") or {}).get("direction", 1)
        return {e.get("id"): (int(e.get("direction", default)), bool(e.get("inverted", False)))
                for e in servos.get("list") or [] if isinstance(e, dict)}

    old, new = senses(before), senses(after)
    return {int(sid) for sid in old if sid in new and old[sid] != new[sid]}


def _mirror_nominal(setup: Any, cal_path: Path, out: Path, force: bool, flipped: set[int]) -> str:
    from controller.transmission.calibration_file import Calibration, ServoCalibration, format_calibration

    servos = {}
    for spec in setup.mapping.specs:
        c = setup.calibration.servos[spec.id]
        zero, lo, hi = c.zero_ticks, c.min_ticks, c.max_ticks
        if spec.id in flipped:
            # the same travel from the other end of the same range: a tendon now reels in the other
            # way, a 1:1 servo counts its angle from the other stop; the range stays one the servo has
            zero = lo + hi - zero
        servos[spec.id] = ServoCalibration(zero, lo, hi, c.ratio_rad_per_deg, c.min_rad)
    cal = Calibration(servos, "nominal", setup.calibration.hand)
    header = f"Nominal calibration of {out.name}, mirrored from {setup.calibration_file}: not measured on any hand."
    write_text(cal_path, format_calibration(cal, None, header), Overwrite.REFUSE, force, "--out")
    return f"wrote {cal_path} (nominal, mirrored)"
