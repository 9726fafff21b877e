"""LeRobot's handctl robot: ``get_observation`` time and ``send_action`` → the goal's sync write.

Runs in the LeRobot venv (``.ci/steps/lerobot.sh`` builds it; LeRobot is not in the main venv):

    .venv-lerobot/bin/python benchmarks/bench_lerobot.py                 # 100 Hz, the default hand
    .venv-lerobot/bin/python benchmarks/bench_lerobot.py --rates 100,500 --n 300 --rt

Both numbers beside a same-run baseline, handctl's own ``Hand`` path on the same emulated hand:
- ``get_observation`` (target p99 ≤ 1 ms) against ``hand.state()``: ``--reads`` calls each, ~1 ms
  apart, while the loop runs at the rate;
- ``send_action`` → the first sync write carrying its goal (target p99 ≤ one period + 2 ms) against
  ``Hand.set_pose``: full actions (every channel, as LeRobot sends them) whose index.mcp alternates
  by 0.4° (one slew step), every 40-60 ms; a tap between the loop and the bus stamps each write
  (``bench_live.py``'s ``GoalTap``).
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_live import BASE, STEP, GoalTap, goal_of, latencies, pct  # noqa: E402
from machine import StealMeter, describe  # noqa: E402


def robot_at(rate: float, rt: bool, tap: GoalTap, home: str) -> Any:
    from lerobot.robots import RobotConfig, make_robot_from_config
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    config = RobotConfig.get_choice_class("handctl")(id="bench", rate_hz=rate, calibration_dir=Path(home))
    robot = make_robot_from_config(config)
    robot.hand_options.update(wrap_bus=tap, rt=rt)
    return robot


def time_calls(call: Any, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        call()
        out.append(time.perf_counter() - t)
        time.sleep(0.001)
    return out


def drive(send: Any, n: int) -> list[tuple[float, int]]:
    """``n`` commands alternating BASE and BASE+STEP for index.mcp: (send time, its goal) each."""
    goals = {BASE: goal_of(BASE), BASE + STEP: goal_of(BASE + STEP)}
    send(BASE)
    time.sleep(1.0)
    sent = []
    rng = random.Random(1)
    for k in range(n):
        deg = BASE + STEP * ((k + 1) % 2)
        t = time.perf_counter()
        send(deg)
        sent.append((t, goals[deg]))
        time.sleep(rng.uniform(0.04, 0.06))
    time.sleep(0.2)
    return sent


def run_robot(rate: float, n: int, reads: int, rt: bool, home: str) -> tuple[list[float], list[float], int]:
    tap = GoalTap()
    robot = robot_at(rate, rt, tap, home)
    robot.connect()
    try:
        base = {key: 0.0 for key in robot.action_features}
        reads_s = time_calls(robot.get_observation, reads)
        sent = drive(lambda deg: robot.send_action({**base, "index.mcp.pos": deg}), n)
        missed = robot.hand.state().missed
    finally:
        robot.disconnect()
    return reads_s, latencies(sent, tap.writes), missed


def run_hand(rate: float, n: int, reads: int, rt: bool) -> tuple[list[float], list[float], int]:
    from controller import Hand

    tap = GoalTap()
    with Hand.open(rate_hz=rate, wrap_bus=tap, rt=rt) as hand:
        base = {ch: 0.0 for ch in hand.channels}
        reads_s = time_calls(hand.state, reads)
        sent = drive(lambda deg: hand.set_pose({**base, "index.mcp": deg}), n)
        missed = hand.state().missed
    return reads_s, latencies(sent, tap.writes), missed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150, help="actions per path and rate")
    ap.add_argument("--reads", type=int, default=2000, help="get_observation calls per path and rate")
    ap.add_argument("--rates", default="100")
    ap.add_argument("--rt", action="store_true", help="SCHED_FIFO for the loop (noted by the loop if refused)")
    args = ap.parse_args()
    steal = StealMeter().start()
    print(describe())
    print(f"{'rate':>6} {'path':>24} {'read p50 µs':>11} {'p99 µs':>8} {'ok':>3} | {'n':>4} {'wire p50 ms':>11} "
          f"{'p99 ms':>7} {'max ms':>7} {'target':>7} {'ok':>3} {'missed':>6}")
    with tempfile.TemporaryDirectory() as home:
        os.environ.setdefault("HF_LEROBOT_HOME", home)
        for rate in (float(r) for r in args.rates.split(",")):
            target = 1e3 / rate + 2.0
            for name in ("Hand.state/set_pose", "LeRobot get_obs/send_act"):
                reads_s, lat, missed = (run_hand(rate, args.n, args.reads, args.rt) if name.startswith("Hand")
                                        else run_robot(rate, args.n, args.reads, args.rt, home))
                r99 = pct(reads_s, 0.99) * 1e3          # pct gives ms; reads in µs
                w99 = pct(lat, 0.99)
                print(f"{rate:>6g} {name:>24} {pct(reads_s, 0.5) * 1e3:>11.1f} {r99:>8.1f} "
                      f"{'yes' if r99 <= 1000 else 'NO':>3} | {len(lat):>4} {pct(lat, 0.5):>11.2f} {w99:>7.2f} "
                      f"{max(lat) * 1e3:>7.2f} {target:>7.2f} {'yes' if w99 <= target else 'NO':>3} {missed:>6}",
                      flush=True)
    print(f"during the run: {describe(steal)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
