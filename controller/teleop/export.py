"""A processed clip as the recording CSV that `handctl fit` reads: ``t`` and ``<channel>.deg`` columns."""
from __future__ import annotations

import json

from controller.teleop.pipeline import ClipAngles


def recording_text(result: ClipAngles, t0: float = 0.0) -> str:
    """Header, then one row per used frame; ``t`` counts from ``t0`` (the clip's first frame). Plain
    CSV (no comment lines: pandas and numpy read it without options); provenance goes in the sidecar
    (``about_path``)."""
    lines = [",".join(["t", *(f"{ch}.deg" for ch in result.channels)])]
    for t, row in zip(result.t, result.command, strict=True):
        lines.append(",".join([f"{t - t0:.6f}", *(f"{v:.4f}" for v in row)]))
    return "\n".join(lines) + "\n"


def about_path(recording: str) -> str:
    """``rec.csv`` → ``rec.about.json``: where a recording says where it came from."""
    stem = recording[:-4] if recording.lower().endswith(".csv") else recording
    return stem + ".about.json"


def about_text(**facts: object) -> str:
    """The sidecar: what made the recording (``"written_by": "handctl capture"``, its source, the counts)."""
    return json.dumps({"written_by": "handctl capture", **facts}, indent=1) + "\n"
