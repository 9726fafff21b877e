"""Golden vectors of ORCA v2 motor goals, computed by orca-core 0.12.0's own code.

handctl's ORCA import must command the same motor positions as ORCA for the same joint angles
(issue 14: within 1 tick). This tool makes the reference: it builds a separate venv (orca-core
pins dynamixel-sdk < 4, handctl pins 4.1.0), installs orca-core 0.12.0 there, and re-runs itself
inside it to drive ORCA's ``OrcaHand.set_joint_positions`` for random poses within the joint ROMs.

Nothing touches a serial port. ORCA's ``DynamixelClient`` is used as is, except that the SDK's
``GroupSyncWrite`` is replaced by a recorder and the client reports itself connected; so the
joint -> motor radians (``OrcaHand._joint_to_motor_pos``) and radians -> Goal Position ticks
(``DynamixelClient.write_desired_pos`` + ``sync_write``) are ORCA's code. The ticks recorded are
the signed 32-bit values ORCA puts on the wire.

orca-core 0.12.0 ships no calibration.yaml, so a synthetic one is made the way ORCA's calibration
routine would record it (see ``synthetic_calibration``) and written with ORCA's
``persist_calibration``; it is stored in each output file.

    python tools/orca_golden.py                    # writes tests/data/orca/golden-*.json
    python tools/orca_golden.py --venv /tmp/v --poses 1000 --seed 14
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only importable inside the ORCA venv
    from orca_core import OrcaHand

ORCA_VERSION = "0.12.0"
# What orca-core 0.12.0 needs to load a hand and build its Dynamixel client (its web API deps,
# fastapi and uvicorn, are never imported on this path and are left out).
ORCA_DEPS = ["dynamixel-sdk>=3.7.31,<4.0.0", "numpy>=2.2.6,<3.0.0", "pyyaml>=6.0.2,<7.0.0",
             "pyserial>=3.5,<4.0"]
ROOT = Path(__file__).resolve().parents[1]
# (output file, packaged model, hardware version forced on the config; None = as loaded, which
# for these models is v2.0's joint_to_motor_map). Only the left model has a v2.1 map.
CALIBRATION_METHOD = (
    "ORCA's calibration routine reads each hardstop as a Present Position (ticks x 2*pi/4096) and"
    " sets ratio = (limit_hi - limit_lo) / (rom_hi - rom_lo). Here the lower hardstop tick is drawn"
    " (seeded) from [-2048, 4096) and the upper one lies the joint's packaged v2.1 motor travel"
    " (joint_motor_travel_v21, degrees of motor shaft, rounded to ticks) above it.")
TARGETS = [("golden-right.json", "orcahand-right", None),
           ("golden-left.json", "orcahand-left", None),
           ("golden-left-v21.json", "orcahand-left", 21)]
# The same with encoder-measured joint ROMs (``joint_roms_measured``, issue 24), laid on the config's
# ROMs in orca-core's two ``rom_frame``s: (output file, model, hardware version, rom_frame).
MEASURED_TARGETS = [("golden-right-measured.json", "orcahand-right", None, "anchor"),
                    ("golden-left-centered.json", "orcahand-left", None, "centered")]
MEASURED_METHOD = (
    "joint_roms_measured: each joint's config ROM with each end moved by a seeded draw from"
    " [-6, 6] degrees; the limits as above, the ratio = (limit_hi - limit_lo) / (measured span), as"
    " ORCA's routine sets it over the ROM it maps with; rom_frame as named.")


# ---------------------------------------------------------------------------------------------
# Outside: make the venv and run this file inside it.

def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def installed_orca(python: Path) -> str | None:
    probe = "import importlib.metadata as m; print(m.version('orca-core'))"
    done = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, check=False)
    return done.stdout.strip() if done.returncode == 0 else None


def ensure_venv(venv: Path) -> Path:
    """The venv's python, with orca-core ORCA_VERSION and its needs installed."""
    python = venv_python(venv)
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    if installed_orca(python) != ORCA_VERSION:
        pip = [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
        subprocess.run([*pip, "--no-deps", f"orca-core=={ORCA_VERSION}"], check=True)
        subprocess.run(pip + ORCA_DEPS, check=True)
    return python


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--venv", type=Path, default=Path("/tmp/orca-venv"))
    parser.add_argument("--out-dir", type=Path, default=ROOT / "tests" / "data" / "orca")
    parser.add_argument("--poses", type=int, default=1000, help="random poses per model")
    parser.add_argument("--seed", type=int, default=14)
    parser.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.inside:
        return inside(args.out_dir, args.poses, args.seed)
    python = ensure_venv(args.venv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    cmd = [str(python), str(Path(__file__).resolve()), "--inside", "--out-dir", str(args.out_dir),
           "--poses", str(args.poses), "--seed", str(args.seed)]
    return subprocess.run(cmd, cwd=tempfile.gettempdir(), check=False).returncode


# ---------------------------------------------------------------------------------------------
# Inside the ORCA venv.

class RecordingSyncWrite:
    """Stands in for dynamixel_sdk.GroupSyncWrite: keeps the parameters instead of sending them."""

    def __init__(self, sent: list[tuple[int, int, int, bytes]], comm_success: int,
                 port: object, packet: object, address: int, size: int) -> None:
        self.sent, self.ok, self.address, self.size = sent, comm_success, address, size
        self.params: list[tuple[int, bytes]] = []

    def addParam(self, motor_id: int, data: bytes) -> bool:
        self.params.append((int(motor_id), bytes(data)))
        return True

    def txPacket(self) -> int:
        self.sent.extend((self.address, self.size, mid, data) for mid, data in self.params)
        return self.ok

    def clearParam(self) -> None:
        self.params = []


def offline_client(motor_ids: list[int], rest: dict[int, float]) -> object:
    """ORCA's DynamixelClient with no port: sync writes are recorded, a read returns ``rest``."""
    import dynamixel_sdk
    import numpy as np
    from orca_core.hardware.dynamixel_client import DynamixelClient
    from orca_core.hardware.motor_client import MotorRead

    class SdkShim:
        def __init__(self, sdk: ModuleType, sent: list[tuple[int, int, int, bytes]]) -> None:
            self._sdk, self._sent = sdk, sent

        def __getattr__(self, name: str) -> object:
            return getattr(self._sdk, name)

        def GroupSyncWrite(self, port: object, packet: object, address: int,
                           size: int) -> RecordingSyncWrite:
            return RecordingSyncWrite(self._sent, self._sdk.COMM_SUCCESS, port, packet, address,
                                      size)

    class OfflineDynamixelClient(DynamixelClient):
        def __init__(self) -> None:
            super().__init__(motor_ids, port="/nonexistent/orca-golden", baudrate=1_000_000)
            self.sent: list[tuple[int, int, int, bytes]] = []
            self.dxl = SdkShim(dynamixel_sdk, self.sent)  # the module the client imported

        @property
        def is_connected(self) -> bool:
            return True

        @property
        def last_read_ok(self) -> bool:
            return True

        def disconnect(self) -> None:
            pass

        def read_position_velocity_current(self) -> MotorRead:
            pos = np.array([rest[m] for m in motor_ids], dtype=float)
            return MotorRead(position=pos, velocity=np.zeros_like(pos), current=np.zeros_like(pos))

    return OfflineDynamixelClient()


def measured_roms(config: object, seed: int) -> dict[str, list[float]]:
    """Encoder-measured ROMs: MEASURED_METHOD."""
    import numpy as np

    rng = np.random.default_rng([seed, 2])
    out = {}
    for joint in config.joint_ids:  # type: ignore[attr-defined]
        lo, hi = config.joint_roms_dict[joint]  # type: ignore[attr-defined]
        out[joint] = [round(float(lo + rng.uniform(-6, 6)), 2), round(float(hi + rng.uniform(-6, 6)), 2)]
    return out


def synthetic_calibration(config: object, seed: int) -> dict:
    """Motor limits and ratios as ORCA's calibration would record them: CALIBRATION_METHOD."""
    import numpy as np
    from orca_core.hardware.dynamixel_client import DEFAULT_POS_SCALE

    rng = np.random.default_rng([seed, 0])
    travel = config.joint_motor_travel_v21_dict  # type: ignore[attr-defined]
    limits, ratios, ticks = {}, {}, {}
    for joint in config.joint_ids:  # type: ignore[attr-defined]
        motor = config.joint_to_motor_map[joint]  # type: ignore[attr-defined]
        lo_tick = int(rng.integers(-2048, 4096))
        hi_tick = lo_tick + round(travel[joint] * 4096 / 360)
        lo, hi = float(lo_tick) * DEFAULT_POS_SCALE, float(hi_tick) * DEFAULT_POS_SCALE
        rom_lo, rom_hi = config.joint_roms_dict[joint]  # type: ignore[attr-defined]
        limits[motor], ratios[motor] = [lo, hi], float((hi - lo) / (rom_hi - rom_lo))
        ticks[motor] = [lo_tick, hi_tick]
    return {"motor_limits": limits, "joint_to_motor_ratios": ratios, "hardstop_ticks": ticks}


def load_hand(model: str, hardware_version: int | None, seed: int, workdir: Path,
              rom_frame: str | None = None) -> tuple[OrcaHand, dict]:
    """ORCA's hand for a packaged model, with a synthetic calibration.yaml written by ORCA."""
    from orca_core import CalibrationResult, OrcaHand, OrcaHandConfig
    from orca_core.maintenance.calibration_routine import persist_calibration

    config = OrcaHandConfig.from_config_path(model_version="v2", model_name=model)
    if os.path.exists(config.calibration_path):
        raise SystemExit(f"{config.calibration_path}: orca-core now ships a calibration; "
                         "use it instead of the synthetic one")
    config = config.with_hardware_version(hardware_version)
    cal = synthetic_calibration(config, seed)
    cal_path = workdir / f"{model}-hw{hardware_version}-{rom_frame}-calibration.yaml"
    persist_calibration(str(cal_path), include_encoder=False, result=CalibrationResult(
        motor_limits_dict=cal["motor_limits"],
        joint_to_motor_ratios_dict=cal["joint_to_motor_ratios"],
        calibrated=True, wrist_calibrated=True))
    if rom_frame is not None:
        import yaml

        roms = measured_roms(config, seed)
        for joint, (lo, hi) in roms.items():
            motor = config.joint_to_motor_map[joint]
            limits = cal["motor_limits"][motor]
            cal["joint_to_motor_ratios"][motor] = float((limits[1] - limits[0]) / (hi - lo))
        cal["joint_roms_measured"], cal["rom_frame"] = roms, rom_frame
        doc = yaml.safe_load(cal_path.read_text())
        doc["joint_to_motor_ratios"] = dict(cal["joint_to_motor_ratios"])
        doc["joint_roms_measured"], doc["rom_frame"] = roms, rom_frame
        cal_path.write_text(yaml.safe_dump(doc))
    config = OrcaHandConfig.from_config_path(config_path=config.config_path,
                                             calibration_path=str(cal_path))
    hand = OrcaHand(config=config.with_hardware_version(hardware_version))
    rest = {m: sum(lim) / 2 for m, lim in hand.motor_limits_dict.items()}
    hand._motor_client = offline_client(list(hand.config.motor_ids), rest)
    return hand, cal


def poses_for(hand: OrcaHand, count: int, seed: int) -> list[dict[str, float]]:
    """Both ROM ends, the neutral and zero poses, then ``count`` uniform ones (0.0001 deg grid)."""
    import numpy as np

    roms = hand.config.joint_roms_dict
    joints = list(hand.config.joint_ids)
    fixed = [{j: float(roms[j][0]) for j in joints}, {j: float(roms[j][1]) for j in joints},
             {j: float(hand.config.neutral_position.get(j, 0.0)) for j in joints},
             {j: 0.0 for j in joints}]
    rng = np.random.default_rng([seed, 1])
    drawn = [{j: round(float(rng.uniform(*roms[j])), 4) for j in joints} for _ in range(count)]
    return fixed + drawn


def goals(hand: OrcaHand, pose: dict[str, float]) -> tuple[dict[str, float], dict[str, int]]:
    """What ORCA writes for ``pose``: motor radians and signed Goal Position ticks, by motor id."""
    from orca_core.hardware.dynamixel_client import (
        ADDR_GOAL_POSITION,
        LEN_GOAL_POSITION,
        unsigned_to_signed,
    )

    client = hand._motor_client
    client._goal_positions.clear()  # type: ignore[union-attr]
    client.sent.clear()  # type: ignore[union-attr]
    hand.set_joint_positions(pose)
    sent = [(mid, data) for addr, size, mid, data in client.sent  # type: ignore[union-attr]
            if (addr, size) == (ADDR_GOAL_POSITION, LEN_GOAL_POSITION)]
    ticks = {str(mid): unsigned_to_signed(int.from_bytes(data, "little"), LEN_GOAL_POSITION)
             for mid, data in sent}
    written = client._goal_positions  # type: ignore[union-attr]
    rad = {str(mid): float(r) for mid, r in sorted(written.items())}
    expected = [str(m) for m in sorted(hand.config.motor_ids)]
    if sorted(ticks, key=int) != expected or len(sent) != len(ticks):
        raise SystemExit(f"expected one goal per motor, got {sorted(ticks)}")
    return rad, dict(sorted(ticks.items(), key=lambda kv: int(kv[0])))


def write_golden(path: Path, head: dict, poses: list[dict]) -> None:
    """One line per header key, then one pose per line (diffable, and small enough to commit)."""
    lines = [f" {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    body = ",\n".join(json.dumps(p, separators=(",", ":")) for p in poses)
    path.write_text("{\n" + "\n".join(lines) + '\n "poses": [\n' + body + "\n ]\n}\n")


def inside(out_dir: Path, count: int, seed: int) -> int:
    import importlib.metadata as md
    import platform

    from orca_core.hardware.dynamixel_client import DEFAULT_POS_SCALE

    version = md.version("orca-core")
    if version != ORCA_VERSION:
        raise SystemExit(f"orca-core {version} in this venv, want {ORCA_VERSION}")
    targets = [(*t, None) for t in TARGETS] + MEASURED_TARGETS
    with tempfile.TemporaryDirectory(prefix="orca-golden-") as tmp:
        for name, model, hw, rom_frame in targets:
            hand, cal = load_hand(model, hw, seed, Path(tmp), rom_frame)
            cfg = hand.config
            signed = {j: (-m if cfg.joint_inversion_dict.get(j) else m)
                      for j, m in cfg.joint_to_motor_map.items()}
            poses = []
            for pose in poses_for(hand, count, seed):
                rad, ticks = goals(hand, pose)
                poses.append({"joints": pose, "motor_rad": rad, "ticks": ticks})
            head = {
                "orca_core_version": version,
                "model": {"name": model, "version": "v2", "type": cfg.type,
                          "hardware_version": cfg.hardware_version,
                          "motor_ids": list(cfg.motor_ids), "joint_ids": list(cfg.joint_ids),
                          "joint_to_motor_map": signed,
                          "joint_roms": {j: list(r) for j, r in cfg.joint_roms_dict.items()}},
                "calibration": {
                    "kind": "synthetic (orca-core 0.12.0 ships none)",
                    "method": CALIBRATION_METHOD,
                    "seed": seed,
                    "motor_limits": {str(m): v for m, v in sorted(cal["motor_limits"].items())},
                    "joint_to_motor_ratios": {str(m): v for m, v in
                                              sorted(cal["joint_to_motor_ratios"].items())},
                    "hardstop_ticks": {str(m): v for m, v in sorted(cal["hardstop_ticks"].items())},
                } | ({"measured_method": MEASURED_METHOD, "joint_roms_measured": cal["joint_roms_measured"],
                      "rom_frame": rom_frame,
                      "effective_joint_roms": {j: list(r) for j, r in hand.effective_joint_roms_dict.items()}}
                     if rom_frame is not None else {}),
                "conversion": {
                    "motor_rad": "OrcaHand._joint_to_motor_pos: limit_lo + (theta - rom_lo)"
                                 "*ratio, or limit_lo + (rom_hi - theta)*ratio when inverted;"
                                 " wrap offset 0",
                    "ticks": "DynamixelClient: int(rad / pos_scale) (truncates toward zero),"
                             " signed 32-bit Goal Position (116)",
                    "pos_scale": DEFAULT_POS_SCALE,
                },
                "environment": {"python": platform.python_version(),
                                "numpy": md.version("numpy"),
                                "dynamixel-sdk": md.version("dynamixel-sdk"),
                                "poses": len(poses), "pose_seed": seed},
            }
            write_golden(out_dir / name, head, poses)
            print(f"{out_dir / name}: {len(poses)} poses", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
