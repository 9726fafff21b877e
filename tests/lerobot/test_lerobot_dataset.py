"""``lerobot-record`` and ``lerobot-replay`` with handctl's plugins on the emulator.

A 5 s episode of the gesture teleoperator playing ``three`` on the default hand, recorded into a
local LeRobotDataset (no hub); LeRobot's ``LeRobotDataset`` loads it, and its frames are what the
robot read and was sent (the robot's trace), within float32 rounding. ``lerobot-replay`` then plays
the episode back on a fresh emulated hand: the actions it sends are the dataset's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from lerobot_helpers import need_lerobot, read_trace, run_script

need_lerobot()

REPO_ID = "local/handctl-three"
FPS = 30
EPISODE_S = 5
F32 = 1e-4       # float32 rounding of angles up to a few hundred degrees: ~2e-5 degrees


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(dataset root, robot trace) of one recorded episode."""
    where = tmp_path_factory.mktemp("record")
    root, trace = where / "dataset", where / "record.jsonl"
    run_script("lerobot-record", [
        "--robot.type=handctl", "--robot.id=emulated", f"--robot.trace={trace}",
        "--teleop.type=handctl_gesture", "--teleop.motion=three",
        f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", "--dataset.single_task=three fingers",
        "--dataset.num_episodes=1", f"--dataset.episode_time_s={EPISODE_S}", f"--dataset.fps={FPS}",
        "--dataset.video=false", "--dataset.push_to_hub=false", "--play_sounds=false"], where, timeout=400)
    return root, trace


def columns(ds: object, key: str) -> tuple[list[str], np.ndarray]:
    names = list(ds.features[key]["names"])      # type: ignore[attr-defined]
    rows = np.stack([ds[i][key].numpy() for i in range(len(ds))])    # type: ignore[index,arg-type]
    return names, rows


@pytest.mark.timeout(400)
def test_lerobot_record_writes_a_dataset_whose_frames_are_what_the_robot_read_and_was_sent(
        recorded: tuple[Path, Path]) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, trace = recorded
    ds = LeRobotDataset(REPO_ID, root=root)
    assert ds.meta.robot_type == "handctl" and ds.fps == FPS and ds.num_episodes == 1
    assert 0.7 * FPS * EPISODE_S <= len(ds) <= FPS * EPISODE_S + 1, len(ds)
    observations, actions = read_trace(trace)
    assert len(observations) == len(actions) == len(ds)      # one observation and one action per frame
    names, state = columns(ds, "observation.state")
    action_names, action = columns(ds, "action")
    assert names == action_names and names[0] == "thumb.cmc.pos" and len(names) == 15
    read = np.array([[o["values"][n] for n in names] for o in observations])
    sent = np.array([[a["sent"][n] for n in names] for a in actions])
    given = np.array([[a["given"][n] for n in names] for a in actions])
    assert state.dtype == np.float32 and action.dtype == np.float32
    np.testing.assert_allclose(state, read, rtol=0, atol=F32)
    np.testing.assert_allclose(action, sent, rtol=0, atol=F32)
    assert np.abs(given - sent).max() <= 1e-9        # the gesture's postures are feasible: sent as given
    assert np.ptp(action, axis=0).max() > 30.0         # the episode holds the gesture's motion
    assert np.ptp(state, axis=0).max() > 30.0          # and the hand followed it


@pytest.mark.timeout(400)
def test_lerobot_replay_sends_the_recorded_actions(recorded: tuple[Path, Path], tmp_path: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, _ = recorded
    trace = tmp_path / "replay.jsonl"
    run_script("lerobot-replay", [
        "--robot.type=handctl", "--robot.id=emulated", f"--robot.trace={trace}",
        f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", "--dataset.episode=0",
        "--play_sounds=false"], tmp_path, timeout=400)
    names, action = columns(LeRobotDataset(REPO_ID, root=root), "action")
    observations, actions = read_trace(trace)
    assert len(actions) == len(action) == len(observations)     # replay reads the hand before each action
    sent = np.array([[a["sent"][n] for n in names] for a in actions])
    np.testing.assert_allclose(sent, action.astype(np.float64), rtol=0, atol=F32)
