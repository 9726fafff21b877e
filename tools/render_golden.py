"""The offline render of every shipped gesture and sequence, as golden numbers and as bit fingerprints.

Two jobs, kept apart on purpose:

* ``--write``: re-baseline ``tests/data/render-golden.npz``, the golden *numbers* that
  ``tests/model/test_model_render_golden.py`` compares with tolerances (every ``STRIDE``-th sample of
  each array, and the last one, per hand config and motion, ``active`` at the same samples).
  Do it only on purpose, when a change is meant to move the render.
* ``--bits FILE`` then ``--compare-bits FILE``: a same-machine before/after check for a refactoring
  that must not move one bit (SHA-256 of each array's float64 bytes). Bits differ between CPUs (numpy's
  SIMD kernels for sin, cos, arccos… round differently on AVX-512, AVX2, NEON), so this is a tool for
  one machine, never a test.

    .venv/bin/python tools/render_golden.py --bits /tmp/before.json     # before the refactoring
    .venv/bin/python tools/render_golden.py --compare-bits /tmp/before.json
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.errors import UserError  # noqa: E402
from controller.model.hand import load_hand  # noqa: E402
from controller.model.pose import Pose  # noqa: E402
from controller.motion.load import load_motion  # noqa: E402
from controller.motion.render import render  # noqa: E402

HANDS = ("configs/hand.yaml", "configs/hand-feetech.yaml")
FLOAT_ARRAYS = ("t", "u_desired", "theta_desired", "theta", "u")
RATE_HZ = 100.0
STRIDE = 4            # golden numbers keep every 4th sample (25 Hz of the 100 Hz render) and the last
GOLDEN = ROOT / "tests" / "data" / "render-golden.npz"


def motion_files() -> list[str]:
    """Every shipped gesture (gestures/**.yaml) and sequence (sequences/*.yaml), repo-relative."""
    files = sorted(p for p in (ROOT / "gestures").rglob("*.yaml"))
    files += sorted((ROOT / "sequences").glob("*.yaml"))
    return [str(p.relative_to(ROOT)) for p in files]


def cases() -> list[tuple[str, str]]:
    """Every (hand, motion) pair the hand can play: a motion that names a joint the hand lacks is left out."""
    out = []
    for hand_rel in HANDS:
        hand = load_hand(ROOT / hand_rel)
        for motion_rel in motion_files():
            try:
                load_motion(ROOT / motion_rel, hand)
            except UserError:
                continue
            out.append((hand_rel, motion_rel))
    return out


def render_case(hand_rel: str, motion_rel: str) -> dict[str, np.ndarray]:
    """One render (100 Hz, as ``handctl render``): the float arrays, ``active`` and the constraint names."""
    hand = load_hand(ROOT / hand_rel)
    motion = load_motion(ROOT / motion_rel, hand)
    r = render(motion, Pose(hand, motion.given), rate=RATE_HZ)
    out = {name: np.asarray(getattr(r, name), dtype=np.float64) for name in FLOAT_ARRAYS}
    out["active"] = np.asarray(r.active, dtype=bool)
    out["names"] = np.asarray(r.names, dtype=str)
    return out


def golden_rows(n: int) -> np.ndarray:
    """The sample indices the golden file keeps for a render of ``n`` samples."""
    rows = np.arange(0, n, STRIDE)
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


def key(hand_rel: str, motion_rel: str, name: str) -> str:
    return f"{hand_rel}|{motion_rel}|{name}"


def write_golden() -> int:
    arrays: dict[str, np.ndarray] = {}
    every = cases()
    for hand, motion in every:
        r = render_case(hand, motion)
        rows = golden_rows(len(r["t"]))
        for name in FLOAT_ARRAYS:
            arrays[key(hand, motion, name)] = r[name][rows]
        arrays[key(hand, motion, "active")] = r["active"][rows]
        arrays[key(hand, motion, "names")] = r["names"]
    with GOLDEN.open("wb") as f:
        np.savez_compressed(f, **arrays)
    print(f"wrote {GOLDEN.relative_to(ROOT)}: {len(every)} renders, every {STRIDE}th sample and the last")
    return 0


def fingerprints() -> dict[str, dict[str, str]]:
    """SHA-256 of every array of every render: equal only on the same machine and numpy build."""
    out: dict[str, dict[str, str]] = {}
    for hand, motion in cases():
        r = render_case(hand, motion)
        out[f"{hand}|{motion}"] = {name: hashlib.sha256(np.ascontiguousarray(r[name]).tobytes()).hexdigest()
                                   for name in (*FLOAT_ARRAYS, "active")}
    return out


def compare_bits(path: Path) -> int:
    before = json.loads(path.read_text(encoding="utf-8"))
    now = fingerprints()
    moved = [f"{case}: {name}" for case, arrays in before.items() for name, digest in arrays.items()
             if now.get(case, {}).get(name) != digest]
    for line in moved:
        print(f"moved: {line}")
    print(f"{len(before)} renders compared, {len(moved)} arrays moved")
    return 1 if moved else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", action="store_true", help=f"re-baseline {GOLDEN.relative_to(ROOT)}")
    group.add_argument("--bits", type=Path, metavar="FILE", help="save this machine's fingerprints")
    group.add_argument("--compare-bits", type=Path, metavar="FILE", help="compare with saved fingerprints")
    args = parser.parse_args(argv)
    if args.write:
        return write_golden()
    if args.bits:
        args.bits.write_text(json.dumps(fingerprints(), indent=1, sort_keys=True) + "\n", encoding="utf-8")
        print(f"wrote {args.bits}")
        return 0
    return compare_bits(args.compare_bits)


if __name__ == "__main__":
    raise SystemExit(main())
