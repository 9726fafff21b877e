"""``handctl fit RECORDING.csv|.npz|.parquet --out GESTURE.yaml [--hand HAND] [--tolerance DEG] [--max-eps PCT]``.

Fits a spectrum (the paper's curve families, fewest segments within tolerance) to joint angles
measured over time, writes it as a gesture file, renders that file back through the hand model, and
prints per channel the paper's ε (eq. 9) and the joint-angle errors. ``--max-eps`` turns the paper's
claim into a check: exit 1 if any channel's ε is above it.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

from controller.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit a spectrum (gesture file) to recorded joint angles (CSV)",
                       description="Fit the paper's curve families to joint angles measured over time (CSV: t and "
                                   "<channel>.deg columns of the hand's channels), with breakpoints found automatically and the "
                                   "fewest segments within tolerance; write the spectrum as a gesture file and "
                                   "report the error ε of the paper's eq. (9) per channel.")
    p.add_argument("recording", metavar="RECORDING.csv",
                   help="measured joint angles over time: CSV, or the same columns as .npz or .parquet")
    p.add_argument("--out", metavar="GESTURE.yaml", required=True, help="where to write the fitted gesture")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--tolerance", metavar="DEG", type=float, default=None,
                   help="mean joint-angle error a segment may have, degrees (default 0.5; raised to what the "
                        "recording's noise allows)")
    p.add_argument("--max-eps", metavar="PCT", default=None,
                   help="exit 1 if any channel's ε (eq. 9) is above this, e.g. 3%% (the paper's bound)")
    p.add_argument("--name", help="gesture name (default: the output file's name)")
    p.add_argument("--description", help="gesture description")
    p.add_argument("--force", action="store_true", help="replace --out if it exists (it is refused otherwise)")
    p.set_defaults(func=run)


def parse_fraction(text: str, flag: str) -> float:
    """``"3%"`` → 0.03, ``"0.03"`` → 0.03; UserError unless 0 < value ≤ 1."""
    raw = text.strip()
    try:
        value = float(raw[:-1]) / 100.0 if raw.endswith("%") else float(raw)
    except ValueError:
        raise UserError(f"{flag} must be a fraction like 0.03 or a percentage like 3%, got {text!r}") from None
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise UserError(f"{flag} must be above 0 and at most 100%, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    from controller.commands._progress import Stage
    from controller.fit.binary import is_binary_recording, load_binary_recording
    from controller.fit.recording import load_recording
    from controller.fit.segments import DEFAULT_TOLERANCE_DEG, fit_recording
    from controller.fit.write import default_name, gesture_text, render_check
    from controller.formats import safe_write
    from controller.formats.safe_write import Overwrite
    from controller.model.handfile import load_hand_arg
    from controller.names import CHANNELS

    tolerance = DEFAULT_TOLERANCE_DEG if args.tolerance is None else args.tolerance
    if not (math.isfinite(tolerance) and 0.0 < tolerance <= 45.0):
        raise UserError(f"--tolerance must be above 0 and at most 45 degrees, got {tolerance:g}")
    max_eps = parse_fraction(args.max_eps, "--max-eps") if args.max_eps is not None else None
    safe_write.check_destination(args.out, Overwrite.REFUSE, args.force, "--out")
    hand = load_hand_arg(args.hand)
    channels = tuple(getattr(hand, "channels", ()) or ()) or CHANNELS
    load = load_binary_recording if is_binary_recording(args.recording) else load_recording
    recording = load(args.recording, channels)
    with Stage(f"fitting {os.path.basename(args.recording)}", total=len(recording.channels), unit="channel") as stage:
        fit = fit_recording(recording, hand, tolerance, on_channel=lambda _name: stage.update())
    name = args.name or default_name(args.out)
    description = args.description or f"Fitted from {os.path.basename(args.recording)} by handctl fit."
    hand_source = str(getattr(hand, "source", args.hand or "configs/hand.yaml"))
    text = gesture_text(fit, name, description, hand_source)
    check = render_check(text, args.out, fit, recording, hand)
    text = gesture_text(fit, name, description, hand_source, check)
    safe_write.write_text(args.out, text, Overwrite.REFUSE, args.force, "--out")

    out = sys.stdout
    if recording.stride > 1:
        print(f"decimated {recording.rows} rows to {len(recording.t)} samples (every {recording.stride}th row and "
              f"the last; every row was checked) for the fit", file=out)
    print(f"fitted {len(fit.channels)} channel(s) of {args.recording} ({fit.samples} samples, {fit.duration:.3f} s) "
          f"in {fit.seconds:.2f} s -> {args.out}", file=out)
    print(f"{'channel':<11} {'segments':>8}  {'ε (eq. 9)':>9}  {'mean |Δθ|':>9}  {'max |Δθ|':>8}  shapes", file=out)
    for channel, cf in fit.channels.items():
        shapes = ", ".join(seg.family for seg in cf.segments)
        print(f"{channel:<11} {len(cf.segments):>8}  {100 * cf.eps:>8.2f}%  {cf.mean_deg:>8.2f}°  "
              f"{check.max_abs_deg[channel]:>7.2f}°  {shapes}", file=out)
    for note in fit.missing_note():
        print(note, file=out)
    for channel, count in fit.clipped.items():
        print(f"{channel}: {count} sample(s) outside the hand's range were clipped to it", file=out)
    for ignored in recording.ignored_columns[:1]:
        print(f"ignored {len(recording.ignored_columns)} column(s) the fit does not use (such as {ignored})", file=out)
    if max_eps is not None:
        over = [f"{c} ({100 * cf.eps:.2f}%)" for c, cf in fit.channels.items() if cf.eps > max_eps]
        if over:
            raise UserError(f"ε above --max-eps {100 * max_eps:g}% for {', '.join(over)} (the fit was written to "
                            f"{args.out})")
    return 0
