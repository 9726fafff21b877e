"""``handctl mirror HAND.yaml --out OTHER.yaml``: the same hand built for the other side.

Joint angles mean the same motion on both hands (the abduction sign convention: positive = toward
the little finger, on the left and the right hand alike; docs/hands.md), so the joints, ranges and
couplings stay as they are. What a mirror image changes is which way the servos turn: a servo whose
shaft lies in the mirror plane turns the other way, so every servo's ``direction`` (tendon) or
``inverted`` (linear, coupled) flips — except one on ``wrist.flex``, whose shaft is across the
mirror plane (ORCA's left and right v2.1 maps differ in exactly this way). ``side`` flips. Servo ids
and wiring are kept; edit them if the other hand is wired differently.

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
        for entry in servos.get("list") or []:
            if not isinstance(entry, dict):
                continue
            keep = entry.get("channel") in KEEPS_DIRECTION
            if entry.get("transmission", defaults.get("transmission", "tendon")) == "tendon":
                direction = int(entry.get("direction", default_direction))
                entry["direction"] = direction if keep else -direction
            else:
                inverted = bool(entry.get("inverted", False))
                entry["inverted"] = inverted if keep else not inverted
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
            lines.append(_mirror_nominal(setup, out.with_name(cal_name), out, force))
        else:
            lines.append(f"{setup.calibration_file} was measured on the {hand.side.value} hand: run `handctl "
                         f"calibrate --hand {out}` to make {cal_name}")
    return lines


def _mirror_nominal(setup: Any, cal_path: Path, out: Path, force: bool) -> str:
    from controller.transmission.calibration_file import Calibration, ServoCalibration, format_calibration
    from controller.transmission.mapping import Transmission

    servos = {}
    for spec in setup.mapping.specs:
        c = setup.calibration.servos[spec.id]
        zero, lo, hi = c.zero_ticks, c.min_ticks, c.max_ticks
        if spec.channel not in KEEPS_DIRECTION:
            if spec.transmission is Transmission.TENDON:
                lo, hi = 2 * zero - hi, 2 * zero - lo          # the tendon now reels in the other way
            else:
                zero = lo + hi - zero                          # the same angle from the other end
        servos[spec.id] = ServoCalibration(zero, lo, hi, c.ratio_rad_per_deg, c.min_rad)
    cal = Calibration(servos, "nominal", setup.calibration.hand)
    header = f"Nominal calibration of {out.name}, mirrored from {setup.calibration_file}: not measured on any hand."
    write_text(cal_path, format_calibration(cal, None, header), Overwrite.REFUSE, force, "--out")
    return f"wrote {cal_path} (nominal, mirrored)"
