"""Sequence files and the `handctl sequence` command: format, errors with FILE:LINE, the Motion they
become (render, validate and play take it like a gesture), and constraints respected at every tick."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from floats import assert_active_agree, tied_rows
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.cli import main
from controller.errors import UserError
from controller.model.pose import Pose
from controller.model.posture import check_final, classify_hand
from controller.motion import library as gesture_library
from controller.motion.load import Motion, load_motion
from controller.motion.render import time_grid
from controller.motion.sequence import sequence_from_names
from controller.motion.transitions import TimeScaling, TransitionSettings
from controller.names import CHANNELS


def write(tmp_path: Path, text: str, name: str = "seq.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def final_theta(hand, root: Path, name: str) -> list[float]:
    g = load_motion(root / "gestures" / f"{name}.yaml", hand)
    return Pose(hand, g.given).theta_deg_tick(g.sample(g.duration))[0]


def test_a_sequence_file_chains_postures_with_transitions_and_holds(tmp_path, hand, root) -> None:
    path = write(tmp_path, "name: count\nhold: 0.5\nsequence:\n  - one\n  - {gesture: two, hold: 2}\n  - asl/b\n")
    m = load_motion(path, hand)
    assert isinstance(m, Motion)
    assert m.name == "count" and m.given == frozenset(CHANNELS)
    kinds = [(kind, label) for _, _, kind, label in m.timeline()]
    assert kinds == [("transition", "→ one"), ("hold", "one"), ("transition", "→ two"), ("hold", "two"),
                     ("transition", "→ asl/b"), ("hold", "asl/b")]
    holds = [d for _, d, kind, _ in m.timeline() if kind == "hold"]
    assert holds == [0.5, 2.0, 0.5]
    assert m.theta_at(0.0) == pytest.approx([0.0] * 15)                  # starts at the open hand
    for start, duration, kind, label in m.timeline():
        if kind == "hold":
            want = final_theta(hand, root, label)
            assert m.theta_at(start) == pytest.approx(want, abs=1e-9)
            assert m.theta_at(start + duration) == pytest.approx(want, abs=1e-9)
    assert m.final == {"thumb": "F", "index": "E", "middle": "E", "ring": "E", "little": "E"}
    assert check_final(m, Pose(hand, m.given), hand) == []
    ts = np.linspace(0.0, m.duration, 777)
    assert m.sample_many(ts) == pytest.approx(np.array([m.sample(t) for t in ts]), abs=1e-12)


def test_the_pose_pipeline_gives_back_exactly_the_planned_angles(tmp_path, hand) -> None:
    m = load_motion(write(tmp_path, "sequence: [ten, five, nine, asl/e]\n"), hand)
    pose = Pose(hand, m.given)
    ts = np.linspace(0.0, m.duration, 500)
    u = m.sample_many(ts)
    theta, active = pose.theta_deg_many(u)
    # exact but for u's float resolution near the open hand, where θ grows like sqrt(u − u0)
    assert theta == pytest.approx(m.theta_many(ts), abs=1e-5)
    # nothing for the constraints to correct: a planned angle on a bound may come back an ulp beyond it
    tied = tied_rows(pose.desired_many(u), theta, hand.theta_min_deg, hand.theta_max_deg)
    assert_active_agree(active, np.zeros_like(active), tied, "constraints acted on the planned angles")


def test_steps_override_hold_and_transition_and_can_play_a_gestures_own_curves(tmp_path, hand, root) -> None:
    text = ("hold: 0.3\ntransition: {shape: cosine, speed: 0.25}\nsequence:\n"
            "  - {gesture: ten, transition: {duration: 2.5}}\n"
            "  - {gesture: paper_fig5b, play: spectrum, hold: 0}\n"
            "  - {gesture: ../gestures/three.yaml, transition: {shape: log, k: 4}}\n")
    seq_dir = tmp_path / "seqs"
    seq_dir.mkdir()
    (tmp_path / "gestures").mkdir()
    (tmp_path / "gestures" / "three.yaml").write_text((root / "gestures" / "three.yaml").read_text())
    m = load_motion(write(seq_dir, text), hand)
    parts = m.parts
    assert parts[0].kind == "transition" and parts[0].duration == pytest.approx(2.5)
    assert parts[0].transition.moves[0].scaling.shape == "cosine"
    gesture = [p for p in parts if p.kind == "gesture"]
    assert len(gesture) == 1 and gesture[0].label == "paper_fig5b"
    fig5b = load_motion(root / "gestures" / "paper_fig5b.yaml", hand)
    pose = Pose(hand, fig5b.given)
    for local in (0.0, 0.7, fig5b.duration / 2, fig5b.duration):
        assert m.theta_at(gesture[0].start + local) == pytest.approx(
            pose.theta_deg_tick(fig5b.sample(local))[0], abs=1e-9)
    assert parts[-2].transition.moves[0].scaling == TimeScaling("log", 4.0)
    # a slower default speed makes longer transitions than speed 0.5 would
    default = load_motion(write(tmp_path, "sequence: [one]\n", "d.yaml"), hand)
    slow = load_motion(write(tmp_path, "transition: {speed: 0.25}\nsequence: [one]\n", "s.yaml"), hand)
    assert slow.parts[0].duration == pytest.approx(2 * default.parts[0].duration)


def test_start_end_and_repeat(tmp_path, hand, root) -> None:
    m = load_motion(write(tmp_path, "start: ten\nend: open\nsequence: [one]\n"), hand)
    assert m.theta_at(0.0) == pytest.approx(final_theta(hand, root, "ten"))
    assert m.theta_at(m.duration) == pytest.approx([0.0] * 15, abs=1e-9)
    assert m.final == {f: "E" for f in ("thumb", "index", "middle", "ring", "little")}
    rep = load_motion(write(tmp_path, "repeat: 3\nsequence: [one, two]\n", "r.yaml"), hand)
    assert rep.repeat == 3
    assert rep.parts[-1].kind == "transition" and rep.parts[-1].label.startswith("→ start")
    assert rep.theta_at(rep.duration) == pytest.approx(rep.theta_at(0.0), abs=1e-9)   # passes join smoothly
    assert rep.final == {f: "E" for f in ("thumb", "index", "middle", "ring", "little")}
    assert check_final(rep, Pose(hand, rep.given), hand) == []
    looped = load_motion(write(tmp_path, "loop: true\nsequence: [one]\n", "l.yaml"), hand)
    assert looped.loop and looped.theta_at(looped.duration) == pytest.approx([0.0] * 15, abs=1e-9)


def test_a_spectrum_step_can_be_time_scaled_and_too_fast_curves_are_reported(tmp_path, hand, root) -> None:
    m = load_motion(write(tmp_path, "sequence:\n  - {gesture: one, play: spectrum, speed: 4}\n"
                                    "  - {gesture: paper_fig5c, play: spectrum}\n"), hand)
    one = load_motion(root / "gestures" / "one.yaml", hand)
    part = next(p for p in m.parts if p.kind == "gesture")
    assert part.duration == pytest.approx(one.duration / 4)
    pose = Pose(hand, one.given)
    assert m.theta_at(part.start + 0.1) == pytest.approx(pose.theta_deg_tick(one.sample(0.4))[0], abs=1e-9)
    assert len(m.warnings) == 2
    assert m.warnings[0].startswith(f"{tmp_path / 'seq.yaml'}:2: one moves ") and "speed: " in m.warnings[0]
    assert "grows like sqrt(u − u0)" in m.warnings[1]          # fig. 5(c) returns to u0 at speed


def test_the_shipped_sequences_are_valid_and_feasible_at_every_tick(hand, root) -> None:
    files = sorted((root / "sequences").glob("*.yaml"))
    assert len(files) >= 4
    for path in files:
        m = load_motion(path, hand)
        assert m.warnings == [], path
        assert check_final(m, Pose(hand, m.given), hand) == [], path
        for row in m.theta_many(np.arange(0.0, m.duration, 0.01)):
            assert hand.constraints.violations(list(row)) == [], path
        assert main(["validate", str(path)]) == 0


def test_a_sequence_may_include_another_but_not_itself(tmp_path, hand) -> None:
    write(tmp_path, "sequence: [one, two]\n", "inner.yaml")
    outer = load_motion(write(tmp_path, "sequence: [inner.yaml, three]\n", "outer.yaml"), hand)
    assert [label for _, _, kind, label in outer.timeline() if kind == "hold"] == ["inner.yaml", "three"]
    with pytest.raises(UserError, match="cannot contain itself") as err:
        load_motion(write(tmp_path, "sequence:\n  - one\n  - self.yaml\n", "self.yaml"), hand)
    assert str(err.value).startswith(f"{tmp_path / 'self.yaml'}:3:")


BAD = [
    ("sequence: one\n", 1, "must be a list of steps"),
    ("sequence: []\n", 1, "has no steps"),
    ("name: x\nsequnce: [one]\nsequence: [one]\n", 2, "unknown field 'sequnce'"),
    ("sequence:\n  - one\n  - tree\n", 3, "no gesture named 'tree'"),
    ("sequence:\n  - one\n  - {gesture: two, hodl: 1}\n", 3, "unknown field 'hodl'"),
    ("sequence:\n  - {hold: 1}\n", 2, "missing required field 'gesture'"),
    ("sequence:\n  - 42\n", 2, "must be a gesture name or a mapping"),
    ("hold: -1\nsequence: [one]\n", 1, "hold must be >= 0"),
    ("hold: 5000\nsequence: [one]\n", 1, "holds are in seconds"),
    ("sequence:\n  - {gesture: one, hold: soon}\n", 2, "hold must be a number"),
    ("transition: {shape: bezier}\nsequence: [one]\n", 1, "shape must be one of"),
    ("transition: {speed: 1.5}\nsequence: [one]\n", 1, "speed must be <= 1"),
    ("transition: {speed: 0.5, duration: 1}\nsequence: [one]\n", 1, "not both"),
    ("transition: {shape: minjerk, k: 3}\nsequence: [one]\n", 1, "applies to the exp and log"),
    ("sequence:\n  - one\n  - {gesture: ten, transition: {duration: 0.05}}\n", 3, "too fast for this hand"),
    ("sequence:\n  - {gesture: one, play: backwards}\n", 2, "play must be one of"),
    ("repeat: 2\nloop: true\nsequence: [one]\n", 1, "not both"),
    ("end: closed\nsequence: [one]\n", 1, "end must be one of"),
    ("start: tree\nsequence: [one]\n", 1, "no gesture named 'tree'"),
    ("library: nowhere\nsequence: [one]\n", 1, "is not a directory"),
    ("sequence:\n  - missing.yaml\n", 2, "gesture file missing.yaml not found"),
    ("sequence:\n  - {gesture: one, speed: 2}\n", 2, "needs play: spectrum"),
    ("sequence:\n  - {gesture: one, play: spectrum, speed: 0}\n", 2, "speed must be > 0"),
]


@pytest.mark.parametrize("text, line, message", BAD, ids=[m for _, _, m in BAD])
def test_bad_sequence_files_name_the_file_and_line(tmp_path, hand, text, line, message) -> None:
    path = write(tmp_path, text)
    with pytest.raises(UserError) as err:
        load_motion(path, hand)
    assert str(err.value).startswith(f"{path}:{line}: "), str(err.value)
    assert message in str(err.value)


def test_a_bad_gesture_inside_a_sequence_names_the_gesture_file(tmp_path, hand) -> None:
    write(tmp_path, "channels:\n  index.mcp: [{shape: linear, to: 2, duration: 1}]\n", "broken.yaml")
    with pytest.raises(UserError) as err:
        load_motion(write(tmp_path, "sequence: [broken.yaml]\n"), hand)
    assert str(err.value).startswith(f"{tmp_path / 'broken.yaml'}:2: ")


def test_library_names_full_bare_ambiguous_and_close_matches(tmp_path, root) -> None:
    lib = str(root / "gestures")
    assert gesture_library.resolve("three", str(tmp_path)) == str(root / "gestures" / "three.yaml")
    assert gesture_library.resolve("asl/b", str(tmp_path)) == str(root / "gestures" / "asl" / "b.yaml")
    assert gesture_library.resolve("b", str(tmp_path)) == str(root / "gestures" / "asl" / "b.yaml")
    assert gesture_library.resolve("one", str(tmp_path), lib) == str(root / "gestures" / "one.yaml")
    with pytest.raises(gesture_library.GestureNotFound, match="did you mean three"):
        gesture_library.resolve("thre", str(tmp_path))
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "wave.yaml").write_text("duration: 1\n")
    (tmp_path / "b" / "wave.yaml").write_text("duration: 1\n")
    with pytest.raises(gesture_library.GestureNotFound, match="ambiguous.*a/wave, b/wave"):
        gesture_library.resolve("wave", str(tmp_path), str(tmp_path))
    (tmp_path / "wave.yaml").write_text("duration: 1\n")
    assert gesture_library.resolve("wave", str(tmp_path), str(tmp_path)) == str(tmp_path / "wave.yaml")


def test_sequence_command_prints_writes_and_renders(tmp_path, capsys, hand) -> None:
    out, csv = tmp_path / "count.yaml", tmp_path / "count.csv"
    assert main(["sequence", "one two", "asl/b", "--hold", "0.4", "--out", str(out), "--render", str(csv)]) == 0
    text = capsys.readouterr().out
    assert "sequence one-two-asl/b: 3 gesture(s)" in text and "transition → two" in text
    written = load_motion(out, hand)
    direct = sequence_from_names(["one", "two", "asl/b"], hand, hold=0.4)
    assert written.duration == pytest.approx(direct.duration)
    ts = np.linspace(0, direct.duration, 101)
    assert written.theta_many(ts) == pytest.approx(direct.theta_many(ts))
    rows = csv.read_text().splitlines()
    assert rows[0].split(",")[:3] == ["t", "thumb.cmc.u", "thumb.cmc.deg"]
    assert len(rows) == 1 + len(time_grid(direct.duration, 100.0))
    assert main(["validate", str(out)]) == 0


@pytest.mark.parametrize("argv, message", [
    (["sequence", "one", "tree"], "handctl: no gesture named 'tree'"),
    (["sequence"], "no gesture names given"),
    (["sequence", "one", "--speed", "2"], "--speed must be"),
    (["sequence", "one", "--hold", "-1"], "--hold must be"),
    (["sequence", "one", "--library", "/nonexistent"], "is not a directory"),
])
def test_sequence_command_errors_are_one_line_and_exit_1(capsys, argv, message) -> None:
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_sequence_command_lists_the_library(capsys) -> None:
    assert main(["sequence", "--list"]) == 0
    text = capsys.readouterr().out
    for name in ("asl/b", "asl/i-love-you", "three", "ten"):
        assert f"  {name} " in text


def test_play_runs_a_sequence_on_the_emulator(tmp_path) -> None:
    path = write(tmp_path, "hold: 0.1\ntransition: {speed: 1}\nsequence: [one, asl/y]\n")
    proc = subprocess.run([sys.executable, "-m", "controller", "play", str(path), "--record", str(tmp_path / "r.csv")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    header = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert "index.mcp.deg" in header and "servo4.goal" in header


def _library(root: Path) -> list[str]:
    """The library's gestures for the default hand (those writing abduction are for hands with it)."""
    return [name for name, path in gesture_library.library_files(str(root / "gestures"))
            if ".abd:" not in Path(path).read_text(encoding="utf-8")]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_sequences_never_violate_constraints_at_any_tick(hand, nonconvex_hand, root, data) -> None:
    names = _library(root)
    steps = data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=4), label="steps")
    shape = data.draw(st.sampled_from(["minjerk", "cosine", "linear", "exp", "log"]), label="shape")
    speed = data.draw(st.floats(0.2, 1.0), label="speed")
    h = data.draw(st.sampled_from([hand, nonconvex_hand]), label="hand")
    hold = data.draw(st.sampled_from([0.0, 0.1]), label="hold")
    m = sequence_from_names(steps, h, hold=hold, transition=TransitionSettings(TimeScaling(shape), speed))
    dt = 0.01                                               # every tick of a 100 Hz loop
    ts = np.arange(0.0, m.duration + dt, dt)
    theta = m.theta_many(ts)
    for row in theta:
        assert h.constraints.violations(list(row)) == []
    u = m.sample_many(ts)
    out, _ = Pose(h, m.given).theta_deg_many(u)
    assert out == pytest.approx(theta, abs=1e-5)            # what play sends is what was planned
    for part in m.parts:
        if part.kind != "transition" or part.transition.projected:
            continue
        local = np.arange(0.0, part.duration, dt / 4)
        path = part.theta_many(local)
        speed_seen = np.max(np.abs(np.diff(path, axis=0)), axis=0) / (dt / 4) if len(local) > 1 else 0.0
        assert np.all(speed_seen <= speed * np.asarray(h.max_speed_dps) * 1.001 + 1e-9)
    if h is hand:        # the library's postures are made for the default hand (not all fit the other)
        got = classify_hand(m.theta_at(m.duration), h.theta_max_deg)
        for finger, letter in m.final.items():
            assert got[finger] == letter, (steps[-1], finger)
