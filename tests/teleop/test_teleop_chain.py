"""The chain after the angles: retargeting (the hand config's retarget: section, then its constraints),
the One Euro filter, outliers and dropouts, the streaming source's hold and ramp, and the open-hand /
fist calibration."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from skeleton import forward, random_rotation, trajectories, transform
from teleop_clips import write_jsonl

from controller.cli import main
from controller.errors import UserError
from controller.model.hand import load_hand, loads_hand
from controller.names import CHANNELS
from controller.teleop.filter import FilterParams, OneEuro
from controller.teleop.frames import Clip, load_clip
from controller.teleop.layout import ANGLE_INDEX, ANGLES
from controller.teleop.pipeline import Pipeline, process_clip
from controller.teleop.retarget import fit_scales, hand_channels, load_retarget, parse_retarget
from controller.teleop.stream import ReplayFeed, StreamSource

ROOT = Path(__file__).resolve().parents[2]
HAND = load_hand(ROOT / "configs" / "hand.yaml")
HAND_TEXT = (ROOT / "configs" / "hand.yaml").read_text().replace(
    "calibration: hand.calibration.yaml", f"calibration: {ROOT / 'configs' / 'hand.calibration.yaml'}")


def human(**angles: float) -> np.ndarray:
    out = np.zeros(len(ANGLES))
    for name, value in angles.items():
        out[ANGLE_INDEX[name.replace("_", ".")]] = value
    return out


# ------------------------------------------------------------------------------------------ retarget
def test_the_default_retarget_is_the_identity_within_the_hands_range() -> None:
    rt = load_retarget(HAND)
    assert rt.names == CHANNELS == hand_channels(HAND)
    h = human(index_mcp=40.0, index_pip=200.0, thumb_cmc=-50.0)
    out = rt.apply(h)
    assert out[CHANNELS.index("index.mcp")] == 40.0
    assert out[CHANNELS.index("index.pip")] == HAND.theta_max_deg[CHANNELS.index("index.pip")]
    assert out[CHANNELS.index("thumb.cmc")] == HAND.theta_min_deg[CHANNELS.index("thumb.cmc")]
    assert rt.apply_tick(h.tolist()) == pytest.approx(out.tolist())


def test_a_retarget_section_sets_scale_offset_clamp_and_a_channel_the_camera_cannot_see(tmp_path: Path) -> None:
    text = HAND_TEXT + """
retarget:
  filter: {min_cutoff_hz: 2.5, beta: 0.1}
  min_score: 0.7
  channels:
    index.mcp: {scale: 1.5, offset_deg: -10, max_deg: 60}
    middle.pip: {from: index.pip}
    ring.dip: {from: none, rest_deg: 5}
"""
    hand = loads_hand(text, str(tmp_path / "h.yaml"))
    rt = load_retarget(hand)
    assert rt.filter == FilterParams(2.5, 0.1, 1.0) and rt.min_score == 0.7
    out = rt.apply(human(index_mcp=30.0, index_pip=50.0, ring_dip=80.0))
    assert out[CHANNELS.index("index.mcp")] == 35.0
    assert rt.apply(human(index_mcp=80.0))[CHANNELS.index("index.mcp")] == 60.0
    assert out[CHANNELS.index("middle.pip")] == 50.0
    assert out[CHANNELS.index("ring.dip")] == 5.0


@pytest.mark.parametrize(("section", "message"), [
    ("  channels:\n    index.abd: {scale: 2}\n", "unknown channel 'index.abd'; this hand's channels are"),
    ("  channels:\n    index.mcp: {max_deg: 120}\n", "must lie within index.mcp's static range [-20, 90]"),
    ("  channels:\n    index.mcp: {from: elbow}\n", "from: 'elbow' is not a measured angle"),
    ("  channels:\n    index.mcp: {scale: 50}\n", "scale must be <= 10"),
    ("  filter: {beta: -1}\n", "beta must be >= 0"),
    ("  colour: red\n", "unknown field 'colour' in retarget section"),
])
def test_a_bad_retarget_section_is_one_line_naming_the_file_and_line(tmp_path: Path, section: str,
                                                                     message: str) -> None:
    text = HAND_TEXT + "\nretarget:\n" + section
    hand = loads_hand(text, "h.yaml")
    with pytest.raises(UserError) as err:
        load_retarget(hand)
    line = len(HAND_TEXT.splitlines()) + 3
    assert str(err.value).startswith("h.yaml:") and message in str(err.value)
    assert int(str(err.value).split(":")[1]) >= line - 1


def test_a_retarget_file_named_by_the_hand_config_is_read_relative_to_it(tmp_path: Path) -> None:
    (tmp_path / "h.retarget.yaml").write_text("channels:\n  index.mcp: {scale: 0.5}\n")
    hand = loads_hand(HAND_TEXT + "\nretarget: h.retarget.yaml\n", str(tmp_path / "h.yaml"))
    assert load_retarget(hand).apply(human(index_mcp=40.0))[CHANNELS.index("index.mcp")] == 20.0


def test_abduction_and_wrist_channels_are_used_when_the_hand_has_them() -> None:
    """A hand that describes its joints (``hand.channels``, as ORCA v2 will) gets the abductions it
    has from the camera and holds the joints the camera cannot see at rest."""
    channels = ("index.abd", "index.mcp", "wrist.flex", "thumb.abd")
    hand = SimpleNamespace(channels=channels, theta_min_deg=[-30, -20, -60, -10], theta_max_deg=[30, 90, 60, 80],
                           raw={}, source="orca.yaml")
    rt = parse_retarget({"channels": {"wrist.flex": {"rest_deg": 10}}}, "orca.yaml", hand)
    out = rt.apply(human(index_abd=12.0, index_mcp=45.0, thumb_abd=-40.0))
    assert out.tolist() == [12.0, 45.0, 10.0, 0.0]       # a relaxed thumb is the hand's thumb.abd 0
    assert [c.source for c in rt.channels] == ["index.abd", "index.mcp", None, "thumb.abd"]


def test_an_impossible_human_pose_becomes_a_feasible_one_and_a_feasible_one_passes_unchanged() -> None:
    rt = load_retarget(HAND)
    pipe_constraints = HAND.constraints
    impossible = rt.apply(human(index_mcp=88.0, index_pip=0.0))   # the mcp beyond what a straight pip allows
    assert not pipe_constraints.is_feasible(impossible.tolist())
    fixed, _ = pipe_constraints.apply_tick(impossible.tolist())
    assert pipe_constraints.is_feasible(fixed)
    moved = np.abs(np.array(fixed) - impossible)
    assert moved[CHANNELS.index("index.mcp")] > 10.0 and moved.sum() - moved.max() < 1e-9   # only that joint
    feasible = rt.apply(human(index_mcp=30.0, index_pip=40.0, index_dip=20.0)).tolist()
    assert pipe_constraints.apply_tick(feasible)[0] == pytest.approx(feasible)


# -------------------------------------------------------------------------------------------- filter
def test_one_euro_smooths_a_still_hand_and_follows_a_moving_one() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0, 4, 0.01)
    still = 20.0 + rng.normal(0, 2.0, t.size)
    f = OneEuro(FilterParams(), 1)
    out = np.array([f.step(tk, np.array([x]))[0] for tk, x in zip(t, still, strict=True)])
    assert np.std(out[100:]) < 0.3 * np.std(still)
    assert f.delay_s == pytest.approx(1.0 / (2 * np.pi * 1.5), rel=0.3)      # at rest: the min_cutoff lag
    f = OneEuro(FilterParams(), 1)
    ramp = 100.0 * t                                                          # 100°/s: the cutoff opens up
    out = np.array([f.step(tk, np.array([x]))[0] for tk, x in zip(t, ramp, strict=True)])
    lag_s = (ramp[200:] - out[200:]).mean() / 100.0
    assert lag_s < 1.0 / (2 * np.pi * 1.5) / 2 and lag_s == pytest.approx(f.delay_s, rel=0.1)


def test_filter_parameters_are_settable_and_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert FilterParams(0.0).check() is not None and FilterParams(beta=-1).check() is not None
    assert FilterParams().check() is None
    off = OneEuro(FilterParams(enabled=False), 2)
    assert off.step(0.0, [1.0, 2.0]) == [1.0, 2.0] and off.delay_s == 0.0
    t = np.arange(0, 1, 1 / 30)
    clip = write_jsonl(tmp_path / "c.jsonl", t, forward(trajectories(t, 2)))
    assert main(["capture", str(clip), "--out", str(tmp_path / "r.csv"), "--min-cutoff", "0"]) == 1
    assert capsys.readouterr().err.strip() == "handctl: filter: min_cutoff must be above 0 and at most 1000 Hz, got 0"
    for flags, message in ((["--hold-ms", "-5"], "--hold-ms must lie within 0..10000"),
                           (["--min-score", "2"], "--min-score must lie within 0..1"),
                           (["--beta", "nan"], "beta must be within 0..100")):
        assert main(["capture", str(clip), "--out", str(tmp_path / "r.csv"), *flags]) == 1
        assert message in capsys.readouterr().err
    assert main(["capture", str(clip), "--out", str(tmp_path / "r.csv"), "--beta", "0.5", "--d-cutoff", "2"]) == 0


# ----------------------------------------------------------------------------- frames through the chain
def _clip(tmp_path: Path, t: np.ndarray, pts: np.ndarray, score: np.ndarray | None = None) -> Clip:
    return load_clip(write_jsonl(tmp_path / "c.jsonl", t, pts, score=score))


def test_one_frame_at_a_time_gives_what_the_whole_clip_gives(tmp_path: Path) -> None:
    t = np.arange(0, 3, 1 / 30)
    pts = transform(forward(trajectories(t, 3)), random_rotation(np.random.default_rng(1)), 0.01)
    pts[30:45] = np.nan                          # a dropout longer than the hold: the filter starts afresh
    score = np.ones(t.size)
    score[50] = 0.1
    clip = _clip(tmp_path, t, pts, score)
    whole = process_clip(clip, HAND, load_retarget(HAND))
    pipe = Pipeline(HAND, load_retarget(HAND))
    one = [pipe.step(float(clip.t[k]), clip.landmarks[k].tolist() if clip.present[k] else None, False,
                     float(clip.score[k])) for k in range(len(clip))]
    got = np.array([c for c in one if c is not None])
    np.testing.assert_allclose(got, whole.command, atol=1e-9)
    assert pipe.dropouts == 15 and pipe.rejected == 1 == whole.rejected


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_a_lost_hand_is_held_then_ramps_to_rest_and_is_followed_again(tmp_path: Path) -> None:
    t = np.arange(0, 4, 0.05)
    traj = {name: np.full(t.size, 0.0) for name in ANGLES if not name.endswith(".abd")}
    traj["index.mcp"] = np.full(t.size, 50.0)
    pts = forward(traj)
    pts[(t > 1.0) & (t < 3.0)] = np.nan
    clock = FakeClock()
    feed = ReplayFeed(_clip(tmp_path, t, pts))
    rest = [0.0] * len(CHANNELS)
    source = StreamSource(Pipeline(HAND, load_retarget(HAND), hold_s=0.25), feed, rest, hold_s=0.25, ramp_s=0.5,
                          now=clock, first=feed.first())
    mcp = CHANNELS.index("index.mcp")
    assert source.target(0.0, None)[mcp] == pytest.approx(50.0)        # the startup ramp's goal
    seen = {}
    for step in range(0, 80):
        clock.t = 100.0 + 0.05 * step
        assert source.has_news() == (1 <= step < t.size)             # a frame (with a hand or not) is due
        out = source.target(0.05 * step, None)
        source.on_wire()
        if out is None:
            break
        seen[round(0.05 * step, 2)] = out[mcp]
    clock.t += 0.01
    assert not source.has_news()                                       # the replay is over
    assert seen[0.5] == pytest.approx(50.0, abs=0.5)
    assert seen[1.2] == pytest.approx(50.0, abs=0.5)                    # lost at 1.0: held for 0.25 s
    assert 0.0 < seen[1.45] < 50.0                                       # then the ramp to rest ...
    assert seen[1.9] == pytest.approx(0.0) and seen[2.9] == pytest.approx(0.0)   # ... over 0.5 s, and rest
    assert seen[3.5] == pytest.approx(50.0, abs=0.5)                    # the hand is back: followed again
    assert source.latencies_s and max(source.latencies_s) < 0.05 + 1e-9   # arrival -> the next write
    assert source.used == int(np.isfinite(pts[:, 0, 0]).sum())


# -------------------------------------------------------------------------------------- calibration
def _pose_clip(tmp_path: Path, name: str, flex: dict[str, float], seed: int) -> Path:
    t = np.arange(0, 1, 1 / 30)
    rng = np.random.default_rng(seed)
    traj = {n: np.full(t.size, flex.get(n, 0.0)) for n in ANGLES if not n.endswith(".abd")}
    pts = forward(traj) + rng.normal(0, 0.5, (t.size, 21, 3))
    return write_jsonl(tmp_path / name, t, transform(pts, random_rotation(rng), 0.001), world=True)


def test_open_hand_and_fist_clips_fit_each_channels_scale(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """This operator's fist reaches only 70 % of the robot's range and the open hand rests at 8°: the fit
    maps them onto the robot's open hand and (feasible) fist."""
    rt = load_retarget(HAND)
    fist_robot = HAND.constraints.apply_tick([c.max_deg for c in rt.channels])[0]
    open_human = {ch: 8.0 for ch in CHANNELS}
    fist_human = {ch: 8.0 + 0.7 * v for ch, v in zip(CHANNELS, fist_robot, strict=True)}
    open_clip = _pose_clip(tmp_path, "open.jsonl", open_human, 1)
    fist_clip = _pose_clip(tmp_path, "fist.jsonl", fist_human, 2)
    out = tmp_path / "me.retarget.yaml"
    assert main(["retarget", "--open", str(open_clip), "--fist", str(fist_clip), "--out", str(out)]) == 0
    assert f"fitted 15 channel(s) -> {out}" in capsys.readouterr().out
    fitted = load_retarget(HAND, out)
    for name, clip_path, want in (("open", open_clip, [0.0] * 15), ("fist", fist_clip, fist_robot)):
        clip = load_clip(clip_path)
        got = process_clip(clip, HAND, fitted, zero_phase=True).command.mean(axis=0)
        assert np.abs(got - np.array(want)).max() < 4.0, name
    fit = fit_scales(np.array([human(**{k.replace('.', '_'): v for k, v in open_human.items()})]),
                     np.array([human(**{k.replace('.', '_'): v for k, v in fist_human.items()})]), rt, HAND)
    assert fit.fitted["index.pip"][0] == pytest.approx(1 / 0.7)
    # the file is refused as an overwrite, and a fist that does not close is said so
    assert main(["retarget", "--open", str(open_clip), "--fist", str(open_clip), "--out", str(out)]) == 1
    assert "exists; refusing to overwrite" in capsys.readouterr().err
    other = tmp_path / "x.yaml"
    assert main(["retarget", "--open", str(open_clip), "--fist", str(open_clip), "--out", str(other)]) == 1
    assert "no channel could be fitted" in capsys.readouterr().err


# ------------------------------------------------------------------------------ camera results, status
def test_a_mediapipe_result_becomes_a_frame_with_world_landmarks_and_the_side_it_shows() -> None:
    """MediaPipe labels a hand as if the image were mirrored: an unmirrored frame's label is swapped."""
    from controller.teleop.camera import frame_from_result
    from controller.teleop.layout import Side

    point = SimpleNamespace(x=0.01, y=0.02, z=0.03)
    result = SimpleNamespace(handedness=[[SimpleNamespace(score=0.9, category_name="Left")]],
                             hand_landmarks=[[point] * 21], hand_world_landmarks=[[point] * 21])
    frame = frame_from_result(result, 1.5, 7)
    assert frame.side is Side.RIGHT and frame.score == 0.9 and frame.world
    assert frame.landmarks == [[0.01, 0.02, 0.03]] * 21
    assert frame_from_result(result, 1.5, 7, mirrored=True).side is Side.LEFT
    empty = SimpleNamespace(handedness=[], hand_landmarks=[], hand_world_landmarks=[])
    assert frame_from_result(empty, 2.0, 8).landmarks is None


def test_the_status_line_shows_latency_filter_delay_and_frames() -> None:
    from controller.commands.teleop import teleop_numbers

    source = SimpleNamespace(latencies_s=[0.004, 0.006, 0.008], filter_delay_s=0.05, used=3, frames=4,
                             holding=True)
    assert teleop_numbers(source) == "frame→wire p50 6.0 ms (p99 8.0)  filter 50 ms  frames 3/4  HOLDING (no hand)"
    import io

    from controller.commands.teleop import TeleopStatus
    from controller.play.status import StatusSnapshot

    stream = io.StringIO()
    status = TeleopStatus(stream)
    status.source = source
    status.show(1.0, StatusSnapshot(1.0, "run", 100.0, 100.0, 50.0, 0, 0, 0.1, 40.0))
    line = stream.getvalue()
    assert line.startswith("\rrun ") and "frame→wire p50 6.0 ms" in line and "filter 50 ms" in line


def test_the_teleop_pipeline_writes_the_tick_code_at_start_not_at_the_64th_frame():
    hand = load_hand(ROOT / "configs" / "hand.yaml")
    assert not hand.constraints._prepared
    Pipeline(hand, load_retarget(hand))
    assert hand.constraints._prepared
    assert hand.kinematics._theta_tick != hand.kinematics._first_theta_tick
