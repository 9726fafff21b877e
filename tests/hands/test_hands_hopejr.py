"""The shipped HopeJr hand: LeRobot's ids, names and right-hand inversions; a flexor pair that also
abducts and a pip+dip servo, inverted exactly by feedback."""
from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.play.config import load_play_setup
from controller.transmission.mapping import Transmission

ROOT = Path(__file__).resolve().parents[2]
HOPEJR = ROOT / "configs" / "hopejr-right.yaml"
# lerobot hope_jr_hand.py: id -> name, and the right hand's drive_mode-1 servos
LEROBOT = {1: "thumb_cmc", 2: "thumb_mcp", 3: "thumb_pip", 4: "thumb_dip", 5: "index_radial_flexor",
           6: "index_ulnar_flexor", 7: "index_pip_dip", 8: "middle_radial_flexor", 9: "middle_ulnar_flexor",
           10: "middle_pip_dip", 11: "ring_radial_flexor", 12: "ring_ulnar_flexor", 13: "ring_pip_dip",
           14: "pinky_radial_flexor", 15: "pinky_ulnar_flexor", 16: "pinky_pip_dip"}
RIGHT_INVERTED = {"thumb_mcp", "thumb_dip", "index_ulnar_flexor", "middle_ulnar_flexor", "ring_ulnar_flexor",
                  "ring_pip_dip", "pinky_ulnar_flexor", "pinky_pip_dip"}


def _role(spec) -> str:
    finger, joint = spec.channel.split(".")
    finger = "pinky" if finger == "little" else finger
    if spec.transmission is Transmission.COUPLED:
        return f"{finger}_pip_dip"
    if spec.transmission is Transmission.TENDON:
        return f"{finger}_{'radial' if joint == 'mcp' else 'ulnar'}_flexor"
    return f"{finger}_{'dip' if joint == 'ip' else joint}"


def test_ids_names_models_and_inversions_are_lerobots() -> None:
    setup = load_play_setup(HOPEJR)
    assert {s.id: _role(s) for s in setup.specs} == LEROBOT
    assert {s.model for s in setup.specs} == {"SCS0009"} and setup.bus.protocol == "feetech"
    inverted = {_role(s) for s in setup.specs if s.inverted or s.direction == -1}
    assert inverted == RIGHT_INVERTED
    assert setup.calibration.method == "nominal"
    assert len(setup.hand.channels) == 20


_SETUP: list = []


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=20, max_size=20))
def test_feedback_inverts_the_flexor_pairs_and_the_pip_dip_servos(fractions: list[float]) -> None:
    setup = _SETUP[0] if _SETUP else _SETUP.append(load_play_setup(HOPEJR)) or _SETUP[0]
    hand, m = setup.hand, setup.mapping
    theta = [lo + f * (hi - lo) for f, lo, hi in zip(fractions, hand.theta_min_deg, hand.theta_max_deg, strict=False)]
    for finger in ("index", "middle", "ring", "little"):
        theta[hand.channel_index[f"{finger}.dip"]] = 2 / 3 * theta[hand.channel_index[f"{finger}.pip"]]
    back = m.theta_from_ticks(m.goal_ticks_float(theta))
    assert all(math.isclose(a, b, abs_tol=1e-7) for a, b in zip(theta, back, strict=False))


def test_play_on_the_emulated_hopejr_tracks_the_render(tmp_path: Path) -> None:
    """16 SCS0009 servos on firmware_sim's Feetech bus: the flexor pairs and pip+dip servos follow."""
    from tracking import aligned_error

    from controller.cli import main
    from firmware_sim import Emulator

    setup = _SETUP[0] if _SETUP else _SETUP.append(load_play_setup(HOPEJR)) or _SETUP[0]
    gesture = ROOT / "gestures" / "asl" / "v.yaml"
    trace = tmp_path / "trace.csv"
    with Emulator(protocol="feetech", hand=HOPEJR, trace=trace) as emu:
        assert main(["play", str(gesture), "--port", emu.port, "--hand", str(HOPEJR), "--speed", "0.5"]) == 0
    eps, moving = aligned_error(trace, gesture, setup.hand, 0.5)
    print(f"hopejr v: eq. (9) error {eps:.3%} over {len(moving)} joints")
    assert len(moving) >= 8 and eps < 0.03


def test_shipped_motions_load_on_hopejr_except_the_thumb_abduction_ones() -> None:
    from controller.errors import UserError
    from controller.motion import library
    from controller.motion.load import load_motion

    setup = _SETUP[0] if _SETUP else _SETUP.append(load_play_setup(HOPEJR)) or _SETUP[0]
    refused = []
    paths = [p for _, p in library.library_files(str(ROOT / "gestures"))] + \
        sorted(str(p) for p in (ROOT / "sequences").glob("*.yaml"))
    for path in paths:
        try:
            load_motion(path, setup.hand)
        except UserError as err:
            assert "thumb.abd" in str(err)
            refused.append(Path(path).name)
    assert sorted(refused) == ["seven.yaml", "spread.yaml"]     # as gestures/UNSUPPORTED.md says
