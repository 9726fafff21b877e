"""handctl's teleoperators through LeRobot's factory and ``lerobot-teleoperate``.

The gesture teleoperator plays a gesture as ``handctl play`` samples it and then holds its last
posture. The landmark teleoperator replays a landmark clip (the tests' skeleton filming a shipped
gesture, as the teleop tests make them): every action is exactly what handctl's per-frame chain
(angles → One Euro → retarget → constraints) computes for a frame of the clip, in the clip's order;
a lost hand is held, then ramped to rest. ``lerobot-teleoperate`` drives the emulated hand with it.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from lerobot_helpers import ROOT, make_robot, make_teleop, need_lerobot, read_trace, run_script

need_lerobot()

sys.path.insert(0, str(ROOT / "tests" / "teleop"))
from teleop_clips import gesture_clip, write_jsonl  # noqa: E402

from controller.model.pose import Pose  # noqa: E402
from controller.motion.load import load_motion  # noqa: E402
from controller.teleop.frames import load_clip  # noqa: E402
from controller.teleop.layout import Side  # noqa: E402
from controller.teleop.pipeline import Pipeline  # noqa: E402
from controller.teleop.retarget import load_retarget  # noqa: E402
from controller.teleop.stream import ReplayFeed  # noqa: E402


def frame_commands(clip_path: Path, model: Any) -> list[list[float]]:
    """What handctl's chain computes for each used frame of the clip (handctl teleop's numbers)."""
    clip = load_clip(clip_path)
    pipe = Pipeline(model, load_retarget(model), None, None, 0.25)
    feed = ReplayFeed(clip)
    feed.start(0.0)
    out = []
    for frame, _ in feed.poll(1e9):
        command = pipe.step(frame.t, frame.landmarks, frame.side is Side.LEFT, frame.score)
        if command is not None:
            out.append(command)
    return out


def collect(teleop: Any, seconds: float, period: float = 0.01) -> list[list[float]]:
    keys = list(teleop.action_features)
    out = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        action = teleop.get_action()
        out.append([action[k] for k in keys])
        time.sleep(period)
    return out


def match_in_order(actions: list[list[float]], commands: list[list[float]], tol: float = 1e-9) -> list[int]:
    """The frame each action is the command of, checking they come in the clip's order."""
    arr = np.array(commands)
    last = 0
    found = []
    for a in actions:
        dist = np.abs(arr[last:] - np.array(a)).max(axis=1)
        k = int(np.argmax(dist <= tol)) if (dist <= tol).any() else -1
        assert k >= 0, f"an action is no frame's command (nearest {dist.min():.3g}°, frames from {last})"
        last += k
        found.append(last)
    return found


def test_the_gesture_teleoperator_plays_the_gesture_then_holds_its_last_posture() -> None:
    robot = make_robot()
    teleop = make_teleop("handctl_gesture", motion="three", speed=8.0)
    assert teleop.action_features == robot.action_features and teleop.is_calibrated
    model = teleop.model
    motion = load_motion(ROOT / "gestures" / "three.yaml", model)
    final = Pose(model, motion.given).theta_deg_tick(motion.sample(motion.duration))[0]
    teleop.connect()
    try:
        actions = collect(teleop, motion.duration / 8.0 + 0.3)
    finally:
        teleop.disconnect()
    assert len({tuple(a) for a in actions}) > 10           # it moved
    for a in actions:
        assert model.constraints.violations(a, tol=1e-6) == []
    assert max(abs(x - y) for x, y in zip(actions[-1], final, strict=True)) <= 1e-9
    with pytest.raises(ValueError, match="no-such-gesture"):
        make_teleop("handctl_gesture", motion="no-such-gesture")
    with pytest.raises(ValueError, match="speed"):
        make_teleop("handctl_gesture", speed=0.0)


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The skeleton filming ``three`` at 30 frames/s with 1 mm of landmark noise (world landmarks)."""
    t, pts, _ = gesture_clip("three", 30.0, seed=7, noise_mm=1.0)
    return write_jsonl(tmp_path_factory.mktemp("clip") / "three.jsonl", t, pts, "Right", world=True)


def test_the_landmark_teleoperator_sends_the_chains_command_of_each_frame_in_order(clip: Path) -> None:
    teleop = make_teleop("handctl_landmarks", source=str(clip))
    commands = frame_commands(clip, teleop.model)
    duration = float(load_clip(clip).t[-1])
    teleop.connect()
    try:
        actions = collect(teleop, duration + 0.5)
    finally:
        teleop.disconnect()
    frames = match_in_order(actions, commands)
    assert frames[-1] == len(commands) - 1          # the clip's last frame holds once it has ended
    assert len(set(frames)) > 0.5 * len(commands)   # polled at 100 Hz, a 30 frames/s clip shows most frames


def test_a_lost_hand_is_held_then_ramped_to_rest(tmp_path: Path) -> None:
    t, pts, _ = gesture_clip("three", 30.0, seed=3)
    pts[t > 1.0] = np.nan                           # the hand leaves the picture after 1 s
    lost = write_jsonl(tmp_path / "lost.jsonl", t, pts, "Right", world=True)
    teleop = make_teleop("handctl_landmarks", source=str(lost), hold_ms=200)
    rest = teleop.rest()
    ramp = float(teleop.setup.safety.stop_ramp_s)
    teleop.connect()
    try:
        actions = collect(teleop, 1.0 + 0.2 + ramp + 0.5)
    finally:
        teleop.disconnect()
    assert max(abs(x - y) for x, y in zip(actions[-1], rest, strict=True)) <= 1e-9
    assert max(abs(x - y) for x, y in zip(actions[len(actions) // 4], rest, strict=True)) > 5.0


def test_landmark_teleoperator_options_are_checked_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="exactly one of them"):
        make_teleop("handctl_landmarks")
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0.0, "landmarks": [[0, 0, 0]], "handedness": "Right"}\n')
    with pytest.raises(ValueError) as err:
        make_teleop("handctl_landmarks", source=str(bad))
    # LeRobot's factory puts its own words before it ("Error creating ... with config ...: ")
    assert f"{bad}:1: landmarks has 1 points" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.timeout(400)
def test_lerobot_teleoperate_drives_the_emulated_hand_from_a_landmark_clip(clip: Path, tmp_path: Path) -> None:
    trace = tmp_path / "teleop.jsonl"
    duration = float(load_clip(clip).t[-1])
    run_script("lerobot-teleoperate", ["--robot.type=handctl", "--robot.id=teleop", f"--robot.trace={trace}",
                                       "--teleop.type=handctl_landmarks", f"--teleop.source={clip}",
                                       "--fps=30", f"--teleop_time_s={duration + 1.0:g}"], tmp_path)
    observations, actions = read_trace(trace)
    assert len(actions) > 30 and len(observations) == len(actions)
    robot = make_robot()
    model, keys = robot.setup.hand, list(robot.action_features)
    given = [[a["given"][k] for k in keys] for a in actions]
    sent = [[a["sent"][k] for k in keys] for a in actions]
    assert np.abs(np.array(given) - np.array(sent)).max() <= 1e-9     # the chain's postures are feasible
    commands = frame_commands(clip, model)
    frames = match_in_order(given, commands)
    assert frames[-1] == len(commands) - 1


def test_a_camera_without_the_camera_extra_is_one_line_on_connect() -> None:
    """``--teleop.camera=N`` and video files go through MediaPipe (handctl's [camera] extra, with its
    model); where the extra is missing, connect() says so in one line."""
    import importlib.util

    if importlib.util.find_spec("mediapipe") is not None and importlib.util.find_spec("hand_tracking") is not None:
        pytest.skip("the [camera] extra is installed here; this checks its absence")
    for options in ({"camera": 0}, {"source": "film.mp4"}):
        teleop = make_teleop("handctl_landmarks", **options)
        with pytest.raises(ValueError) as err:
            teleop.connect()
        assert "[camera] extra" in str(err.value) and "\n" not in str(err.value), str(err.value)
        assert not teleop.is_connected
