"""`Hand.connect`'s set_pose warns, as the local hand does, of a posture a served hand's coupled servo
cannot form (the served info names its coupled servos)."""
from __future__ import annotations

import warnings

import pytest
from live_helpers import ROOT, Served, needs_zenoh

from controller.live.remote import RemoteHand
from controller.transmission.coupled import UnformablePosture
from firmware_sim import Emulator

pytestmark = needs_zenoh
HOPEJR = ROOT / "configs" / "hopejr-right.yaml"


def test_remote_set_pose_warns_with_what_the_coupled_servo_forms(tmp_path) -> None:
    with Emulator(protocol="feetech", hand=str(HOPEJR)) as emu, Served(tmp_path, "--hand", str(HOPEJR), "--watchdog", "0",
                                                   emulator=emu) as served:
        hand = RemoteHand.connect(served.endpoint, "h1", timeout_s=20)
        try:
            hand.state()
            with pytest.warns(UnformablePosture, match=r"^index.pip 0°, index.dip 30° cannot be formed: servo 7 "
                                                       r"moves them together .* it forms index.pip 13.85°"):
                hand.set_pose({"index.dip": 30.0})
            with warnings.catch_warnings():
                warnings.simplefilter("error", UnformablePosture)
                hand.set_pose({"middle.pip": 60.0, "middle.dip": 40.0})
        finally:
            hand.close()
