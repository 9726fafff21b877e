"""`handctl teleop` replaying a clip against the built-in emulator (the real vendor SDK over a pty).

Timing-free: the loop sends, tick by tick, the command of some frame of the clip (exactly what the
per-frame chain computes for it), in the clip's order, until the last frame; the chain itself tracks
the clip's true angles (after constraints) within the filter's lag.
"""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from signalling import signal_once_moving
from skeleton import forward
from teleop_clips import HAND, ROOT, gesture_clip, write_jsonl

from controller.cli import main
from controller.names import CHANNELS
from controller.teleop.frames import load_clip
from controller.teleop.pipeline import Pipeline, process_clip
from controller.teleop.retarget import load_retarget
from firmware_sim import Emulator


def _record(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    header = rows[0]
    cols = [header.index("t")] + [header.index(f"{ch}.deg") for ch in CHANNELS]
    # only t and the angles: a servo's present cell is empty on a tick whose reply was lost
    data = np.array([[float(r[i]) for i in cols] for r in rows[1:]])
    return data[:, 0], data[:, 1:]


def test_teleop_replays_the_clip_through_the_chain_on_the_emulator(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    t, pts, theta = gesture_clip("three", 30.0, seed=6, noise_mm=0.5)
    pts[20:23] = np.nan                                    # a short dropout (0.1 s): held, below --hold-ms
    clip_path = write_jsonl(tmp_path / "clip.jsonl", t, pts, "Right", world=True)
    record = tmp_path / "run.csv"
    assert main(["teleop", str(clip_path), "--record", str(record), "--hold-ms", "180"]) == 0
    err = capsys.readouterr().err
    assert "teleop from" in err and "frame→wire p50" in err and "filter" in err
    assert "; hold 180 ms)" in err                          # --hold-ms is taken (the source holds that long)
    assert "finished:" in err

    offline = process_clip(load_clip(clip_path), HAND, load_retarget(HAND))   # the causal chain, offline
    rec_t, rec = _record(record)
    run = rec[rec_t >= 0.0]
    # every tick of the run sends the command of one frame of the clip, in order, up to the last one;
    # then the loop's own ramp to rest (each tick closer to the rest pose) ends the run
    match = np.abs(run[:, None, :] - offline.command[None, :, :]).max(axis=2)     # (ticks, frames)
    sent = match.min(axis=1) < 2e-3                        # the CSV keeps 4 decimals
    ticks = int(np.argmin(sent)) if not sent.all() else len(sent)
    assert ticks > 0 and not sent[ticks:].any()
    distance = np.abs(run[ticks - 1:]).max(axis=1)
    assert np.all(np.diff(distance) <= 1e-6) and distance[-1] < 1e-3
    frame_of_tick = match[:ticks].argmin(axis=1)
    assert np.all(np.diff(frame_of_tick) >= 0)
    assert frame_of_tick[-1] == len(offline.t) - 1
    # every frame reached the chain, however the ticks fell (a late tick sends the newest one)
    assert f"frames {len(offline.t)}/{len(t)}" in err
    # and that chain tracks the clip's true angles (after constraints) within the filter's lag: at some
    # delay no longer than the longest the filter reported, within 1.5° RMS and 5° at worst
    truth, _ = HAND.constraints.apply(theta[~np.isnan(pts[:, 0, 0])])
    pipe = Pipeline(HAND, load_retarget(HAND))
    clip = load_clip(clip_path)
    delays = []
    for k in np.flatnonzero(clip.present):
        pipe.step(float(clip.t[k]), clip.landmarks[k].tolist())
        delays.append(pipe.filter.delay_s)
    fits = []
    for lag in np.arange(0.0, max(delays) + 1e-9, 0.005):
        shifted = np.array([np.interp(offline.t - lag, offline.t, truth[:, i]) for i in range(truth.shape[1])]).T
        err = offline.command - shifted
        fits.append((float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max()), float(lag)))
    rms, worst, lag = min(fits)
    assert rms <= 1.5 and worst <= 5.0, (rms, worst, lag)


def test_teleop_says_bad_input_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    import controller.teleop.camera as camera

    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0, "landmarks": null}\n{"t": -1, "landmarks": null}\n')
    assert main(["teleop", str(bad)]) == 1
    assert capsys.readouterr().err.strip() == (f"{bad}:2: time -1 s goes back from the previous frame's 0 s "
                                              f"(line 1); frames must be in strictly increasing time order")
    monkeypatch.setattr(camera, "DEFAULT_MODEL_DIST", "no-such-distribution-here")   # the extra's model absent
    assert main(["teleop", "--camera", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[camera] extra" in err and "--model" in err, err


@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated")])
def test_a_signal_ends_teleop_with_the_ramp_to_rest_and_torque_off(tmp_path: Path, sig: int, code: int,
                                                                   word: str) -> None:
    """As `play` does: the stop signal goes to the loop, which ramps to rest, then turns torque off."""
    hand = tmp_path / "hand.yaml"
    text = (ROOT / "configs" / "hand.yaml").read_text()
    hand.write_text(text.replace("calibration: hand.calibration.yaml",
                                 f"calibration: {ROOT / 'configs' / 'hand.calibration.yaml'}")
                    .replace("stop_ramp_s: 1.0", "stop_ramp_s: 0.5"))
    t = np.arange(0.0, 60.0, 1 / 30)
    flexed = {n: np.full(t.size, 0.0) for n in CHANNELS}
    flexed["little.mcp"] = np.full(t.size, 60.0)
    clip = write_jsonl(tmp_path / "long.jsonl", t, forward(flexed), "Right")
    with Emulator(protocol="dynamixel", hand=str(hand)) as emu:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen([sys.executable, "-m", "controller", "teleop", str(clip), "--port", emu.port,
                                 "--hand", str(hand)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        angles, torque, err = signal_once_moving(proc, emu, sig, past_deg=57.0)   # past the startup ramp
    assert proc.returncode == code, err
    assert f"handctl: {word}:" in err and "torque_off" in err and "Traceback" not in err
    assert "handctl: teleop: frame→wire" in err
    assert torque == [0] * 15
    assert max(abs(a) for a in angles.values()) < 3.0, angles
