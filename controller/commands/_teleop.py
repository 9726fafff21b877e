"""What `capture`, `teleop` and `retarget` share: the landmark source, the hand, the filter flags."""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from controller.errors import UserError

if TYPE_CHECKING:
    from controller.model.hand import HandModel
    from controller.teleop.camera import CameraSpec
    from controller.teleop.filter import FilterParams
    from controller.teleop.retarget import Retarget

CLIP_SUFFIXES = (".jsonl", ".ndjson", ".csv")
HOLD_MS_MAX = 10_000.0


@dataclass(frozen=True)
class Settings:
    """The chain's settings for one run: the hand, its retargeting and the filter."""

    hand: HandModel
    retarget: Retarget
    params: FilterParams
    min_score: float
    hold_s: float


def add_source_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("source", metavar="SOURCE", nargs="?",
                   help=f"landmark clip (.jsonl or .csv) or a video file to {what}")
    p.add_argument("--camera", type=int, metavar="N", help="read camera N instead of SOURCE (the [camera] extra)")
    p.add_argument("--model", metavar="hand_landmarker.task",
                   help="MediaPipe's hand-landmarker model, for --camera and video files (default: the one the [camera] "
                        "extra installs)")
    p.add_argument("--mirrored", action="store_true",
                   help="camera/video frames are already mirrored (a selfie view): keep MediaPipe's handedness label")


def add_chain_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--retarget", metavar="FILE", help="retarget file (default: the hand config's retarget: section)")
    p.add_argument("--min-cutoff", type=float, metavar="HZ", help="One Euro min_cutoff (default: the retarget's, 1.5)")
    p.add_argument("--beta", type=float, help="One Euro beta, Hz per deg/s (default: the retarget's, 0.03)")
    p.add_argument("--d-cutoff", type=float, metavar="HZ", help="One Euro d_cutoff (default: the retarget's, 1.0)")
    p.add_argument("--no-filter", action="store_true", help="no One Euro filter (raw angles)")
    p.add_argument("--min-score", type=float, metavar="S",
                   help="drop frames whose detector score is below S as outliers (default: the retarget's, 0.5)")
    p.add_argument("--hold-ms", type=float, default=250.0, metavar="MS",
                   help="hold the last posture this long when the hand is lost, then ramp to rest (default 250)")


def source_of(args: argparse.Namespace) -> tuple[str, Any]:   # ("camera", int) or a path
    """``("clip", path)``, ``("video", path)`` or ``("camera", index)``; UserError for a wrong mix."""
    if args.camera is not None and args.source:
        raise UserError("give SOURCE or --camera N, not both")
    if args.camera is not None:
        if args.camera < 0:
            raise UserError(f"--camera must be a camera index >= 0, got {args.camera}")
        return "camera", args.camera
    if not args.source:
        raise UserError("no SOURCE: give a landmark clip (.jsonl, .csv), a video file, or --camera N")
    if args.source.lower().endswith(CLIP_SUFFIXES):
        return "clip", args.source
    return "video", args.source


def settings_of(args: argparse.Namespace, hand: HandModel | None = None) -> Settings:
    """The chain's settings from the flags (``hand``: already loaded, else ``--hand`` or the default)."""
    from controller.model.handfile import load_hand_arg
    from controller.teleop.retarget import load_retarget

    if hand is None:
        hand = load_hand_arg(args.hand)
    retarget = load_retarget(hand, args.retarget)
    params = retarget.filter
    over = {k: v for k, v in (("min_cutoff_hz", args.min_cutoff), ("beta", args.beta),
                              ("d_cutoff_hz", args.d_cutoff)) if v is not None}
    if over:
        params = replace(params, **over)
    if args.no_filter:
        params = replace(params, enabled=False)
    problem = params.check()
    if problem:
        raise UserError(f"filter: {problem}")
    min_score = retarget.min_score if args.min_score is None else args.min_score
    if not (math.isfinite(min_score) and 0.0 <= min_score <= 1.0):
        raise UserError(f"--min-score must lie within 0..1, got {min_score:g}")
    if not (math.isfinite(args.hold_ms) and 0.0 <= args.hold_ms <= HOLD_MS_MAX):
        raise UserError(f"--hold-ms must lie within 0..{HOLD_MS_MAX:g}, got {args.hold_ms:g}")
    return Settings(hand, retarget, params, min_score, args.hold_ms / 1000.0)


def camera_spec(kind: str, where: int | str, args: argparse.Namespace, duration_s: float | None = None) -> CameraSpec:
    from controller.teleop.camera import CameraSpec, check_model, require_mediapipe

    model = check_model(args.model)
    require_mediapipe()
    return CameraSpec(where, model, args.mirrored, duration_s)
