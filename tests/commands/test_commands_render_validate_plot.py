"""The render, validate and plot commands end to end: outputs, exit codes, one-line errors."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from controller.cli import main
from controller.errors import UserError

ROOT = Path(__file__).resolve().parents[2]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


GOOD = "channels:\n  index.mcp:\n    - {shape: linear, to: 0.6, duration: 0.5}\n"


def test_render_to_stdout_and_to_a_file(capsys, tmp_path, root) -> None:
    g = write(tmp_path, "g.yaml", GOOD)
    code, out, err = run(capsys, "render", g, "--rate", "10")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("t,thumb.cmc.u,thumb.cmc.deg,") and len(lines) == 1 + 6
    csv_path = tmp_path / "out.csv"
    code, out, err = run(capsys, "render", g, "--out", str(csv_path), "--hand", str(root / "configs" / "hand.yaml"))
    assert code == 0 and out == ""
    assert "wrote" in err and csv_path.read_text().count("\n") == 1 + 51


@pytest.mark.parametrize("argv,message", [
    (["render", "{g}", "--rate", "0"], "handctl: --rate must be a positive number of Hz, got 0"),
    (["render", "{missing}"], "{missing}: cannot read file"),
    (["render", "{g}", "--hand", "{missing}"], "{missing}: cannot read file"),
    (["render", "{bad}"], "{bad}:3: unknown curve shape 'lin'"),
    (["plot", "{g}", "--out", "{tmp}/fig.bmpx"], "handctl: --out {tmp}/fig.bmpx: unknown image format 'bmpx'"),
])
def test_bad_input_is_one_line_and_exit_1(capsys, tmp_path, argv, message) -> None:
    paths = {"g": write(tmp_path, "g.yaml", GOOD), "missing": str(tmp_path / "nope.yaml"),
             "bad": write(tmp_path, "bad.yaml", "channels:\n  index.mcp:\n    - {shape: lin, to: 1, duration: 1}\n"),
             "tmp": str(tmp_path)}
    code, _out, err = run(capsys, *[a.format(**paths) for a in argv])
    assert code == 1
    assert err.strip().splitlines() == [line for line in err.strip().splitlines() if line]
    assert err.strip().startswith(message.format(**paths))
    assert len(err.strip().splitlines()) == 1


def test_validate_all_shipped_files_and_detect_kinds(capsys, root) -> None:
    gestures = sorted(str(p) for p in (root / "gestures").glob("*.yaml"))
    code, out, _err = run(capsys, "validate", *gestures, str(root / "configs" / "hand.yaml"))
    assert code == 0, out
    assert f"{root / 'configs' / 'hand.yaml'}: ok (hand)" in out
    assert f"{root / 'gestures' / 'three.yaml'}: ok (gesture)" in out


def test_validate_reports_every_problem_and_exits_1(capsys, tmp_path) -> None:
    good = write(tmp_path, "good.yaml", GOOD)
    bad = write(tmp_path, "bad.yaml", "channels:\n  index.mcp:\n    - {shape: linear, to: 1.5, duration: 1}\n")
    wrong_final = write(tmp_path, "final.yaml", "final: {index: E}\n" + GOOD.replace("0.6", "0.9"))
    broken_hand = write(tmp_path, "hand.yaml", "fingers: {}\n")
    warned = write(tmp_path, "warn.yaml", "channels:\n  index.mcp:\n    - {shape: sine, center: 0.5, amplitude: 0.9, "
                                          "period: 1, duration: 1}\n")
    code, out, _err = run(capsys, "validate", good, bad, wrong_final, broken_hand, warned)
    assert code == 1
    assert f"{good}: ok (gesture)" in out
    assert f"{bad}:3: to must be a contraction in [0, 1], got 1.5" in out
    assert f"{wrong_final}:1: final posture of the index is T (tabletop: " in out
    assert any(line.startswith(f"{broken_hand}:") for line in out.splitlines())
    assert f"{warned}:3: warning: index.mcp sine segment leaves [0, 1]" in out
    assert f"{warned}: ok (gesture)" in out
    code, out, _ = run(capsys, "validate", "--quiet", good, warned)
    assert code == 0 and out == ""


def test_validate_warns_where_constraints_hold_a_joint_back(capsys, tmp_path) -> None:
    g = write(tmp_path, "far.yaml", "channels:\n  index.mcp:\n    - {shape: linear, to: 1.0, duration: 1}\n")
    code, out, _ = run(capsys, "validate", g)
    assert code == 0
    assert f"{g}:2: warning: index.mcp is held back by index.mcp<=f(index.pip) from 0.6" in out


def test_huge_files_alias_bombs_and_malformed_yaml_are_refused(capsys, tmp_path) -> None:
    huge = tmp_path / "huge.yaml"
    with open(huge, "w") as fh:
        fh.write("name: x\n# " + "x" * (10 * 1024 * 1024) + "\n")
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"{cur}: &{cur} [{', '.join(['*' + prev] * 9)}]")
    bomb = write(tmp_path, "bomb.yaml", "\n".join(lines) + "\n")
    malformed = write(tmp_path, "mal.yaml", "channels:\n  index.mcp: [{shape: hold\n")
    code, out, _ = run(capsys, "validate", str(huge), bomb, malformed)
    assert code == 1
    assert f"{huge}: file is " in out and "limit; refusing to parse it" in out
    assert f"{bomb}:1: document expands to more than" in out
    assert f"{malformed}:3: malformed YAML" in out
    for path in (str(huge), bomb, malformed):
        assert run(capsys, "render", path)[0] == 1


def test_validate_hands_rehab_files_to_the_rehab_validator(capsys, tmp_path, root, monkeypatch) -> None:
    import types
    seen: list[str] = []
    fake = types.ModuleType("controller.rehab.validate")

    def validate_file(path: str) -> list[UserError]:
        seen.append(path)
        return [UserError("rehab says no", path, 4)]

    fake.validate_file = validate_file  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "controller.rehab.validate", fake)
    session = write(tmp_path, "s.yaml", "blocks: []\n")
    profile = write(tmp_path, "p.yaml", "patient: someone\n")
    code, out, _ = run(capsys, "validate", session, profile)
    assert code == 1 and seen == [session, profile]
    assert f"{session}:4: rehab says no" in out and f"{profile}:4: rehab says no" in out


def test_sequence_files_go_to_the_sequence_loader(tmp_path, hand, monkeypatch) -> None:
    import controller.motion.sequence as sequence
    from controller.motion.load import load_motion
    calls = []
    monkeypatch.setattr(sequence, "load_sequence", lambda data, source, h: calls.append((source, h)) or "motion")
    path = write(tmp_path, "seq.yaml", "sequence: []\n")
    assert load_motion(path, hand) == "motion" and calls == [(path, hand)]


def test_plot_writes_a_png(capsys, tmp_path, root) -> None:
    out_png = tmp_path / "fig4.png"
    code, _, err = run(capsys, "plot", str(root / "gestures" / "paper_fig4.yaml"), "--out", str(out_png))
    assert code == 0, err
    data = out_png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_plot_without_matplotlib_says_so(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    code, _, err = run(capsys, "plot", write(tmp_path, "g.yaml", GOOD), "--out", str(tmp_path / "x.png"))
    assert code == 1
    root = Path(__file__).resolve().parents[2]
    assert err.strip() == (f"handctl: plotting needs matplotlib, the optional [plot] extra: "
                           f"{sys.executable} -m pip install -e '{root}[plot]'")


def test_no_traceback_from_the_console_script(tmp_path) -> None:
    bad = write(tmp_path, "bad.yaml", "channels: {index.mcp: [{shape: log, alpha: 1, beta: -1, duration: 1}]}\n")
    proc = subprocess.run([sys.executable, "-m", "controller", "render", bad], capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"{bad}:1: log argument t + beta must stay > 0")


def test_validate_detects_calibrations_and_refuses_files_of_no_known_kind(capsys, tmp_path, root) -> None:
    cal = str(root / "configs" / "hand.calibration.yaml")
    odd = write(tmp_path, "odd.yaml", "# a note\nwhatever: 1\n")
    code, out, _ = run(capsys, "validate", cal, odd)
    assert code == 1
    assert f"{cal}: ok (calibration)" in out
    assert f"{odd}:2: cannot tell what kind of file this is (first key 'whatever'); expected channels:" in out
