"""`Hand.connect` as a script sees it: a state's age and a serve that went away, a script that never
calls close(), and what a wrong endpoint or a wrong name says."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest
from live_helpers import HAND, ROOT, Served, free_port, needs_zenoh

from controller import Hand
from controller.live.remote import RemoteHand
from firmware_sim import Emulator

pytestmark = needs_zenoh

NO_CLOSE = """
import sys
from controller import Hand
hand = Hand.connect(sys.argv[1], name="h1", timeout_s=20)
hand.set_pose({"index.mcp": 10.0})
print("done", flush=True)
"""


def test_a_script_that_never_closes_its_hand_exits(tmp_path):
    # before: the interpreter waited at exit for Zenoh's callback thread, for ever
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            run = subprocess.run([sys.executable, "-c", NO_CLOSE, served.endpoint], capture_output=True, text=True,
                                 cwd=ROOT, timeout=60)
            assert run.returncode == 0 and run.stdout == "done\n", run.stderr
            assert "Traceback" not in run.stderr


def test_a_state_says_its_age_and_a_silent_serve_raises_connection_error(tmp_path):
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            hand = RemoteHand.connect(served.endpoint, "h1", timeout_s=20, stale_s=0.5)
            try:
                state = hand.state()
                assert state.age_s is not None and 0 <= state.age_s < 0.5
                served.proc.kill()              # no more states (the loop's own process ends the hand)
                served.proc.wait()
                time.sleep(0.7)
                with pytest.raises(ConnectionError, match="no state from hand 'h1'"):
                    hand.state()
                with pytest.raises(ConnectionError):
                    hand.set_pose({"index.mcp": 10.0})
                assert state.age_s > 0.5        # the state it had: its age keeps growing
            finally:
                hand.close()


def test_a_wrong_endpoint_and_a_wrong_name_say_different_things(tmp_path):
    nowhere = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(ConnectionError, match=f"^no router at {nowhere}: nothing accepts connections there"):
        Hand.connect(nowhere, name="h1", timeout_s=2)
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served:
            with pytest.raises(ConnectionError, match=r"^no hand named 'h2' at .* \(hands seen there: h1;"):
                Hand.connect(served.endpoint, name="h2", timeout_s=2)
