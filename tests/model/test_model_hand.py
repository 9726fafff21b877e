"""Hand config loading: every bad input is one `FILE:LINE: message`, the shipped configs load."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller.errors import UserError
from controller.model.hand import default_hand_path, load_hand, loads_hand
from controller.names import CHANNEL_INDEX, CHANNELS

ROOT = Path(__file__).resolve().parents[2]

BASE = """\
name: test-hand
fingers:
  thumb:
    length_mm: 60
    joints:
      cmc: {min_deg: -15, max_deg: 50, max_speed_dps: 300}
      mcp: {min_deg: -10, max_deg: 60, max_speed_dps: 300}
      ip:  {min_deg: -10, max_deg: 80, max_speed_dps: 300}
  index:
    length_mm: 65
    joints:
      mcp: {u0: "3/11", min_deg: -20, max_deg: 90, max_speed_dps: 300}
      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}
      dip: {min_deg: -10, max_deg: 90, max_speed_dps: 300}
  middle:
    length_mm: 70
    joints:
      mcp: {min_deg: -20, max_deg: 90, max_speed_dps: 300}
      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}
      dip: {min_deg: -10, max_deg: 90, max_speed_dps: 300}
  ring:
    length_mm: 66
    joints:
      mcp: {min_deg: -20, max_deg: 90, max_speed_dps: 300}
      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}
      dip: {min_deg: -10, max_deg: 90, max_speed_dps: 300}
  little:
    length_mm: 55
    joints:
      mcp: {min_deg: -20, max_deg: 90, max_speed_dps: 300}
      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}
      dip: {min_deg: -10, max_deg: 90, max_speed_dps: 300}
couplings:
  mode: block
  list:
    - {joint: index.mcp, by: index.pip, hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]}
    - {joint: index.mcp, by: middle.mcp, hi: [[-20, 67], [0, 85], [20, 90]], lo: [[0, -20], [90, -8]]}
servos: {anything: [the, play, part, reads, this]}
bus: {protocol: dynamixel}
calibration: hand.calibration.yaml
safety: {}
"""


def load_text(text: str) -> object:
    return loads_hand(text, "hand-under-test.yaml")


def line_of(text: str, needle: str) -> int:
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return number
    raise AssertionError(f"{needle!r} not in text")


def test_base_config_loads_with_defaults_from_the_paper():
    hand = load_text(BASE)
    assert hand.name == "test-hand"
    assert hand.u0[CHANNEL_INDEX["thumb.cmc"]] == pytest.approx(3 / 11)
    assert hand.u0[CHANNEL_INDEX["little.dip"]] == pytest.approx(2 / 5)
    index = hand.fingers["index"]
    assert index.bone_ratio == (5, 3, 2) and index.s_mm == pytest.approx(65 * 5 / 9)
    assert index.bones_mm == pytest.approx((32.5, 19.5, 13.0))
    assert hand.config.has_servos          # the play part's section: the model does not read it
    assert len(hand.constraints.names) == 2 * len(CHANNELS) + 2


BAD = [
    # (replace this, with that, expected fragment, line containing)
    ("name: test-hand", "name: test-hand\nfavourite_colour: red", "unknown field 'favourite_colour'", "favourite_colour"),
    ("  little:\n", "  pinky:\n", "unknown field 'pinky'", "pinky:"),
    ("      ip:  {min_deg", "      knuckle: {min_deg", "unknown field 'knuckle'", "knuckle: {min_deg: -10, max_deg: 80"),
    ("      ip:  {min_deg", "      ip:  {kind: hinge, min_deg", "kind must be one of", "kind: hinge"),
    ("      ip:  {min_deg", "      abd:  {kind: tendon, min_deg", "cannot be a tendon joint", "abd:  {kind: tendon"),
    ("{u0: \"3/11\", min_deg: -20", "{u0: 1.2, min_deg: -20", "u0 must lie strictly between 0 and 1", "u0: 1.2"),
    ("{u0: \"3/11\", min_deg: -20", "{u0: 0, min_deg: -20", "u0 must lie strictly between 0 and 1", "u0: 0,"),
    ("{u0: \"3/11\", min_deg: -20", "{u0: .nan, min_deg: -20", "finite number", "u0: .nan"),
    ("{u0: \"3/11\", min_deg: -20", "{u0: \"3/0\", min_deg: -20", "must be a number", "3/0"),
    ("      pip: {min_deg: -10, max_deg: 110", "      pip: {min_deg: 5, max_deg: 110", "min_deg is the extension limit",
     "min_deg: 5"),
    ("      pip: {min_deg: -10, max_deg: 110", "      pip: {min_deg: -10, max_deg: 0", "max_deg is the flexion limit",
     "max_deg: 0"),
    ("      pip: {min_deg: -10, max_deg: 110", "      pip: {min_deg: -1e-300, max_deg: 110", "vanishing extension range",
     "min_deg: -1e-300"),
    ("      pip: {min_deg: -10, max_deg: 110", "      pip: {min_deg: -10, max_deg: 190", "cannot be reached",
     "max_deg: 190"),
    ("      pip: {min_deg: -10, max_deg: 110", "      pip: {min_deg: -10, max_deg: .inf", "finite number",
     "max_deg: .inf"),
    ("      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}",
     "      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300, stiffness: 3}", "unknown field 'stiffness'", "stiffness"),
    ("      pip: {min_deg: -10, max_deg: 110, max_speed_dps: 300}",
     "      pip: {min_deg: -10, max_deg: 110}", "missing required field 'max_speed_dps'", "pip: {min_deg: -10, max_deg: 110}"),
    ("    length_mm: 65\n", "    length_mm: -65\n", "length_mm must be > 0", "length_mm: -65"),
    ("    length_mm: 65\n", "    length_mm: 65\n    s_mm: 0\n", "s_mm must be > 0", "s_mm: 0"),
    ("    length_mm: 65\n", "    length_mm: 65\n    s_mm: 1e-300\n", "index.mcp: tendon attachment distances", "length_mm: 65"),
    ("    length_mm: 65\n", "    length_mm: 65\n    bone_ratio: [5, 3]\n", "list of 3 positive numbers", "bone_ratio"),
    ("    length_mm: 65\n", "    length_mm: 65\n    bone_ratio: [5, 0, 2]\n", "bone_ratio[1] must be a positive", "bone_ratio"),
    ("    length_mm: 65\n", "    length_mm: 65\n    attach_ratio: {mcp: [3, -1]}\n", "mcp[1] must be a positive",
     "attach_ratio"),
    ("    length_mm: 65\n", "    length_mm: 65\n    attach_ratio: {knuckle: [3, 1]}\n", "unknown field 'knuckle'",
     "attach_ratio"),
    ("  mode: block", "  mode: slide", "mode must be one of block, drag", "mode: slide"),
    ("by: index.pip, hi:", "by: index.pinky, hi:", "unknown joint 'index.pinky'", "index.pinky"),
    ("by: index.pip, hi:", "by: index.mcp, hi:", "cannot be bounded by itself", "by: index.mcp, hi:"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[0, 70.3124]]", "at least 2 points", "hi: [[0, 70.3124]]"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[76.1505, 73.8849], [0, 70.3124]]", "sorted", "[[76.1505"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[0, 70.3124], [76.1505, .nan]]", "two finite numbers",
     ".nan"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[0, 70.3124], [76.1505]]", "must be a pair", "[76.1505]]"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[0, 70.3124], [76.1505, 1e308]]", "within ±360",
     "1e308"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: 70", "must be a list", "hi: 70"),
    ("{joint: index.mcp, by: index.pip, hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]}",
     "{joint: index.mcp, by: index.pip}", "needs a lo: or hi: table", "{joint: index.mcp, by: index.pip}"),
    ("{joint: index.mcp, by: index.pip, hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]}",
     "{joint: index.mcp, by: index.pip, hi: [[0, 70]], note: x}", "unknown field 'note'", "note: x"),
    # infeasible sets, each naming the constraint
    ("lo: [[0, -20], [90, -8]]", "lo: [[0, -20], [90, 80]]", "no feasible angle", "lo: [[0, -20], [90, 80]]"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "lo: [[0, -20], [110, 95]]",
     "lo 95 at index.pip = 110 is above index.mcp's static maximum 90", "[110, 95]"),
    ("hi: [[0, 70.3124], [76.1505, 73.8849], [110, 90]]", "hi: [[0, -30], [110, 90]]",
     "hi -30 at index.pip = -10 is below index.mcp's static minimum -20", "[0, -30]"),
    ("lo: [[0, -20], [90, -8]]", "lo: [[-20, 80], [0, -20], [90, -8]]", "lo 80 exceeds hi 67 at middle.mcp = -20",
     "[-20, 80]"),
]


@pytest.mark.parametrize("old, new, fragment, where", BAD, ids=[b[2][:40] for b in BAD])
def test_bad_config_gets_one_clear_line(old, new, fragment, where):
    assert old in BASE
    text = BASE.replace(old, new, 1)
    with pytest.raises(UserError) as info:
        load_text(text)
    message = str(info.value)
    assert fragment in message
    assert message.startswith(f"hand-under-test.yaml:{line_of(text, where)}: "), message
    assert "\n" not in message


def test_missing_finger_and_section():
    text = BASE.replace("  thumb:\n    length_mm: 60\n", "  thumbless:\n    length_mm: 60\n", 1)
    with pytest.raises(UserError, match="unknown field 'thumbless'"):
        load_text(text)
    start, end = BASE.index("  thumb:"), BASE.index("  index:")
    thumbless = load_text(BASE[:start] + BASE[end:])          # any subset of fingers is a hand (issue 14)
    assert thumbless.channels == CHANNELS[3:]
    with pytest.raises(UserError, match="the hand has no joints"):
        load_text("fingers: {}\n")
    with pytest.raises(UserError, match="missing required field 'fingers'"):
        load_text("name: x\n")
    with pytest.raises(UserError, match="expected a hand config"):
        load_text("- just\n- a list\n")


def test_a_loop_too_steep_is_named():
    text = BASE.replace("    - {joint: index.mcp, by: index.pip",
                        "    - {joint: middle.mcp, by: index.mcp, hi: [[-20, 50], [0, 75], [90, 95]]}\n"
                        "    - {joint: index.mcp, by: index.pip", 1)
    text = text.replace("hi: [[-20, 67], [0, 85], [20, 90]]", "hi: [[-20, 62], [0, 85], [20, 90]]")
    with pytest.raises(UserError, match=r"loop index.mcp -> middle.mcp -> index.mcp has a slope product of 1.44"):
        load_text(text)


def test_shipped_configs_load(tmp_path):
    for path in sorted((ROOT / "configs").glob("hand*.yaml")):
        if path.name.endswith(".calibration.yaml"):
            continue
        hand = load_hand(path)
        assert hand.source == str(path)
        assert hand.constraints.is_feasible([0.0] * len(CHANNELS))
        assert np.array_equal(hand.kinematics.theta_deg(hand.u0), np.zeros(len(CHANNELS)))


def test_small_hand_variant_differs_only_in_size():
    small = load_hand(ROOT / "configs" / "hand-small.yaml")
    default = load_hand(default_hand_path())
    assert small.fingers["index"].length_mm < default.fingers["index"].length_mm
    u = np.linspace(0.3, 1, 15)
    # a different s/L moves the mcp angles; the pip and dip depend only on the ratios
    diff = np.abs(small.kinematics.theta_deg(u) - default.kinematics.theta_deg(u))
    assert diff[CHANNEL_INDEX["index.mcp"]] > 0.01
    assert diff[CHANNEL_INDEX["index.pip"]] < 1e-9


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(UserError, match="cannot read file"):
        load_hand(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("fingers: [unclosed\n")
    with pytest.raises(UserError, match="malformed YAML") as info:
        load_hand(bad)
    assert str(info.value).startswith(f"{bad}:")


def test_validate_command_reports_a_bad_hand(tmp_path):
    bad = tmp_path / "hand-bad.yaml"
    bad.write_text(BASE.replace("{u0: \"3/11\", min_deg: -20", "{u0: 1.2, min_deg: -20"))
    proc = subprocess.run([sys.executable, "-m", "controller", "validate", str(bad)], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 1
    assert f"{bad}:{line_of(bad.read_text(), 'u0: 1.2')}: u0 must lie strictly between 0 and 1" in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
