"""Everything a run on a hand needs from its config files, loaded and checked once.

``load_play_setup(hand_path, calibration_path)`` loads the hand (the model part's ``load_hand``, or
takes one already loaded), takes its config's ``servos``, ``bus`` and ``safety`` sections, reads the
calibration file the config names (or the one given), and builds the tendon mapping. `play`,
`calibrate` and the rehab runner all start here, so they agree on what a hand is.
"""
from __future__ import annotations

import dataclasses
import glob
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from controller.config.bus import BusSection
from controller.config.safety import SafetyConfig
from controller.config.servos import ServoSpec
from controller.play.safety import SafetyPolicy
from controller.transmission.calibration_file import Calibration, load_calibration
from controller.transmission.mapping import TendonMapping

if TYPE_CHECKING:
    from controller.model.hand import HandModel


@dataclass
class PlaySetup:
    hand: HandModel
    specs: tuple[ServoSpec, ...]
    calibration: Calibration
    mapping: TendonMapping
    safety: SafetyConfig
    bus: BusSection
    calibration_file: Path
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)     # said once as "note:" (stale temp files removed)

    def safety_policy(self) -> SafetyPolicy:
        """A fresh policy (per run: it keeps counters)."""
        return SafetyPolicy.for_mapping(self.safety, self.mapping, [float(x) for x in self.hand.theta_max_deg])

    def bench(self) -> str:
        """``--bench``: servos on a bench, not strung with tendons (no tendon load to judge slack by).
        Turns the slack check off; returns the one line that says so."""
        was = self.safety.slack_load
        self.safety = dataclasses.replace(self.safety, slack_load=0.0)
        return (f"bench mode: the slack check (broken tendon) is off (safety.slack_load {was:g} -> 0); every other "
                f"check stays on")

    def say_nominal(self, port: str | None, stream: TextIO) -> None:
        """Print ``nominal_note`` as a ``handctl: note:`` line, when there is one."""
        note = self.nominal_note(port)
        if note:
            print(f"handctl: note: {note}", file=stream)

    def nominal_note(self, port: str | None) -> str | None:
        """On a real port with the shipped, never measured calibration: the line that says so and
        how to measure it."""
        if port is None or self.calibration.method != "nominal":
            return None
        from controller.model.hand import default_hand_path

        default = os.path.realpath(default_hand_path())
        hand = "" if os.path.realpath(str(self.hand.source)) == default else f" --hand {self.hand.source}"
        return (f"{self.calibration_file} holds nominal values (estimates, never measured on this hand); "
                f"measure it: handctl calibrate --port {port}{hand}")


STALE_TEMP_AGE_S = 10.0   # an atomic write keeps its temp file for milliseconds; older ones were cut short


def clean_stale_temps(path: str | os.PathLike[str], now: float | None = None) -> list[Path]:
    """Remove the temp files (``.NAME.*.tmp`` beside ``path``) that an atomic write of ``path`` left
    when it was killed; returns those removed. Young ones may be a write in progress and stay."""
    target = Path(path)
    now = time.time() if now is None else now
    removed = []
    try:
        candidates = list(target.parent.glob(f".{glob.escape(target.name)}.*.tmp"))
    except OSError:
        return []
    for temp in candidates:
        try:
            if not temp.is_file() or temp.is_symlink() or now - temp.stat().st_mtime < STALE_TEMP_AGE_S:
                continue
            temp.unlink()
            removed.append(temp)
        except OSError:
            continue
    return removed


def load_play_setup(hand_path: str | os.PathLike[str] | HandModel | None = None,
                    calibration_file: str | os.PathLike[str] | None = None) -> PlaySetup:
    """The setup of a hand config (a path, None: the default hand; or a hand already loaded)."""
    from controller.model.hand import HandModel, load_hand

    hand = hand_path if isinstance(hand_path, HandModel) else load_hand(hand_path)
    config = hand.config
    specs = config.servos
    cal_path = Path(calibration_file) if calibration_file is not None else config.calibration_file
    calibration = load_calibration(cal_path, [s.id for s in specs])
    mapping = TendonMapping(specs, calibration, hand.channels)
    warnings = [f"{cal_path}: {p}" for p in mapping.range_problems(list(hand.theta_min_deg), list(hand.theta_max_deg))]
    warnings += [f"{hand.source}: {p}" for p in mapping.unobservable()]
    if calibration.method == "nominal" and any(s.transmission.value != "tendon" for s in specs):
        warnings.append(f"{cal_path}: nominal calibration (not measured on this hand): goals follow the "
                        f"config's nominal limits and ratios; run `handctl calibrate` before trusting positions")
    notes = [f"removed {t}, left by an interrupted write of {cal_path}" for t in clean_stale_temps(cal_path)]
    return PlaySetup(hand, specs, calibration, mapping, config.safety, config.bus, cal_path, warnings, notes)
