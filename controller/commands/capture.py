"""``handctl capture SOURCE --out RECORDING.csv [--hand H]``: a filmed hand → the joint angles `fit` reads.

SOURCE is a landmark clip (JSONL or CSV, docs/teleop.md), a video file, or ``--camera N`` (those two
need the ``[camera]`` extra, which installs MediaPipe's model; ``--model`` names another). Every frame goes through the teleop
chain (angles → One Euro → retarget → the hand's constraints), the filter run forward and backward
(no lag: the recording keeps the filmed timing; ``--causal`` filters as teleop does); frames without a
hand or below ``--min-score`` are left out (the fit takes uneven sample times). Then ``handctl fit RECORDING.csv``
turns the recording into a gesture file.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

from controller.commands._flags import bounded
from controller.commands._teleop import add_chain_flags, add_source_flags, camera_spec, settings_of, source_of
from controller.errors import UserError
from controller.formats.bounds import CAMERA_INDEX, RUN_S

if TYPE_CHECKING:
    from controller.teleop.frames import Clip

MIN_USED_FRAMES = 2

EPILOG = """\
examples:
  handctl capture clip.jsonl --out rec.csv && handctl fit rec.csv --out gesture.yaml
  handctl capture hand.mp4 --model hand_landmarker.task --out rec.csv
  handctl capture --camera 0 --model hand_landmarker.task --duration 10 --out rec.csv"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("capture", help="turn a filmed hand (landmark clip, video, camera) into a recording for fit",
                       description="Measure joint angles from hand landmarks (MediaPipe Hands layout), retarget them "
                                   "to a hand config's channels and constraints, and write the recording CSV that "
                                   "`handctl fit` reads.", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_source_flags(p, "measure")
    p.add_argument("--out", metavar="RECORDING.csv", required=True, help="where to write the recording")
    p.add_argument("--duration", type=float, metavar="S", help="with --camera: stop after S seconds (else Ctrl-C)")
    p.add_argument("--save-landmarks", metavar="CLIP.jsonl",
                   help="camera or video: also keep the landmarks as a clip (capture it again with other settings)")
    p.add_argument("--causal", action="store_true",
                   help="filter forward only, as teleop does (default: forward and backward, which cancels the lag)")
    p.add_argument("--force", action="store_true", help="replace --out if it exists (it is refused otherwise)")
    add_chain_flags(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.formats import safe_write
    from controller.formats.safe_write import Overwrite
    from controller.teleop.export import about_path, about_text, recording_text
    from controller.teleop.frames import load_clip
    from controller.teleop.pipeline import process_clip

    kind, where = source_of(args)
    bounded(args.duration, RUN_S, "--duration", " s")
    bounded(args.camera, CAMERA_INDEX, "--camera")
    safe_write.check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    safe_write.check_destination(about_path(args.out), Overwrite.REFUSE, args.force, "--out (its .about.json)")
    if args.save_landmarks:
        if kind == "clip":
            raise UserError("--save-landmarks is for camera and video input; SOURCE is already a landmark clip")
        safe_write.check_destination(args.save_landmarks, Overwrite.REFUSE, args.force, "--save-landmarks")
    settings = settings_of(args)
    clip = load_clip(where) if kind == "clip" else _film(kind, where, args)
    result = process_clip(clip, settings.hand, settings.retarget, settings.params, settings.min_score,
                          settings.hold_s, zero_phase=not args.causal)
    if result.t.shape[0] < MIN_USED_FRAMES:
        raise UserError(f"only {result.t.shape[0]} of {len(clip)} frames show a hand (score >= "
                        f"{settings.min_score:g}); nothing to record", clip.source)
    name = os.path.basename(str(where)) if kind != "camera" else f"camera {where}"
    safe_write.write_text(args.out, recording_text(result, float(clip.t[0])), Overwrite.REFUSE, args.force, "--out")
    safe_write.write_text(about_path(args.out), about_text(source=name, frames=len(clip), used=int(result.t.shape[0]),
                                                           without_hand=result.dropouts, below_score=result.rejected,
                                                           min_score=settings.min_score),
                          Overwrite.REFUSE, args.force, "--out (its .about.json)")
    print(f"captured {len(result.channels)} channel(s) from {result.t.shape[0]} frame(s) of {name} "
          f"({float(result.t[-1] - result.t[0]):.2f} s; {result.dropouts} without a hand, {result.rejected} "
          f"below score {settings.min_score:g}) -> {args.out}", file=sys.stdout)
    return 0


def _film(kind: str, where: int | str, args: argparse.Namespace) -> Clip:
    """Frames from a video or camera, gathered into a clip (Ctrl-C ends a camera capture)."""
    from controller.commands._progress import Stage
    from controller.teleop.camera import camera_frames
    from controller.teleop.frames import Clip

    spec = camera_spec(kind, where, args, args.duration)
    frames = []
    try:
        with Stage(f"finding the hand in {'camera ' if kind == 'camera' else ''}{where}", unit="frame") as stage:
            for frame, _ in stage.wrap(camera_frames(spec)):
                frames.append(frame)
    except KeyboardInterrupt:
        if kind != "camera":
            raise
    if not frames:
        raise UserError(f"no frames from {'camera ' if kind == 'camera' else ''}{where}")
    if args.save_landmarks:
        from controller.formats import safe_write
        from controller.formats.safe_write import Overwrite
        from controller.teleop.frames import frames_jsonl

        safe_write.write_text(args.save_landmarks, frames_jsonl(frames), Overwrite.REFUSE, args.force,
                              "--save-landmarks")
    return Clip.from_frames(frames, str(where), world=True)
