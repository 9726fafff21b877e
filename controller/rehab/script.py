"""Session scripts (``sessions/*.yaml``): what exercises to run, how often, how fast.

A script is a list of blocks; each block plays an exercise (``cycle`` between two postures, ``glide``
through tendon-gliding poses, finger-by-finger ``isolation``) or a gesture file, with reps, sets,
holds, rests, speed, warm-up and progression. A patient profile, kept apart, limits all of it; see
``profile.py``. Format reference with examples: docs/rehab.md.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.errors import UserError
from controller.formats.fields import Fields
from controller.formats.filenames import plain_name_problem, safe_stem
from controller.formats.safe_read import read_bytes
from controller.formats.yamlio import load_file
from controller.names import FINGERS
from controller.rehab.poses import NamedPose, Posture, library, parse_pose_table, read_posture
from controller.rehab.romspec import RomSpec, read_rom
from controller.rehab.units import Speed, read_duration, read_fraction, read_speed

EXERCISES = ("cycle", "glide", "isolation")
DEFAULT_SPEED = Speed(dps=30.0)     # °/s: a calm active-assisted exercise pace (CPM devices: 0.2-3.8 °/s)
DEFAULT_HOLD_S = 5.0                # tendon gliding (Wehbé): hold each position 5 s
DEFAULT_REST_S = 30.0
MAX_HOLD_S = 59.0                   # CPM devices: pause at each end 0-59 s (docs/design.md §6)
MAX_REST_S = 1800.0
MAX_REPS = 10_000
MAX_SETS = 100
MAX_BLOCKS = 200
MAX_FILE_BYTES = 256 << 10          # a session script or profile is a few KB
MAX_PLAN_REPS = 20_000              # reps in a whole session: hours of exercise; planning them takes seconds
DEFAULT_WARMUP_START = 0.5          # CPM warm-up: from mid-range to full ROM ...
DEFAULT_WARMUP_CYCLES = 15          # ... over ~15 cycles (docs/design.md §6)


@dataclass(frozen=True)
class Holds:
    flexed: float
    extended: float


@dataclass(frozen=True)
class Warmup:
    cycles: int            # reps over which the ROM widens to full (counted from the block's first rep)
    start: float           # ROM fraction of the first rep, around the middle of the range


@dataclass(frozen=True)
class Progression:
    rom_start: float = 1.0             # ROM fraction of set 1 (from the start posture towards the target)
    rom_step: float = 0.0              # added per set, capped at 1
    speed_step_dps: float = 0.0        # added per set (°/s) ...
    speed_step_factor: float = 1.0     # ... or multiplied per set

    def rom_fraction(self, set_index: int) -> float:
        """ROM fraction of the 0-based set ``set_index``."""
        return min(1.0, self.rom_start + self.rom_step * set_index)

    def speed(self, base_dps: float, set_index: int) -> float:
        return (base_dps + self.speed_step_dps * set_index) * self.speed_step_factor ** set_index


@dataclass
class Block:
    index: int
    name: str
    line: int | None
    kind: str                          # "cycle" | "glide" | "isolation" | "gesture"
    reps: int | None                   # None: continuous (until the block duration / session timer)
    sets: int
    holds: Holds
    rest_s: float
    speed: Speed
    start: Posture                     # the rest end of every excursion
    targets: tuple[Posture, ...]       # cycle: (to,); glide: one per pose; isolation: one per finger
    target_names: tuple[str, ...]
    fingers: tuple[str, ...] = ()      # isolation only
    gesture_path: str | None = None
    duration_s: float | None = None    # continuous blocks: how long to keep cycling
    warmup: Warmup | None = None
    progression: Progression = field(default_factory=Progression)
    rom: RomSpec = field(default_factory=RomSpec)
    key_lines: dict[str, int | None] = field(default_factory=dict)


@dataclass
class SessionScript:
    name: str
    source: str
    sha256: str
    description: str
    timer_s: float | None
    rom: RomSpec
    blocks: list[Block]
    poses: dict[str, NamedPose]
    key_lines: dict[str, int | None] = field(default_factory=dict)   # top-level keys (defaults: speed, hold, ...)


def _holds(fields: Fields, default: Holds) -> Holds:
    if not fields.has("hold"):
        return default
    raw = fields.raw("hold")
    if isinstance(raw, dict):
        sub = fields.mapping("hold", what="hold")
        sub.reject_unknown({"flexed", "extended"})
        return Holds(read_duration(sub, "flexed", default.flexed, hi=MAX_HOLD_S),
                     read_duration(sub, "extended", default.extended, hi=MAX_HOLD_S))
    seconds = read_duration(fields, "hold", None, hi=MAX_HOLD_S)
    return Holds(seconds, seconds)


def _warmup(fields: Fields) -> Warmup | None:
    if not fields.has("warmup"):
        return None
    raw = fields.raw("warmup")
    if raw is False:
        return None
    if isinstance(raw, int) and not isinstance(raw, bool):
        if raw < 1:
            raise fields.error(f"warmup must be a number of cycles >= 1 (or {{cycles: N, start: 50%}}), got {raw}", "warmup")
        return Warmup(raw, DEFAULT_WARMUP_START)
    if raw is True:
        return Warmup(DEFAULT_WARMUP_CYCLES, DEFAULT_WARMUP_START)
    sub = fields.mapping("warmup", what="warmup")
    sub.reject_unknown({"cycles", "start"})
    return Warmup(sub.integer("cycles", DEFAULT_WARMUP_CYCLES, lo=1, hi=MAX_REPS),
                  read_fraction(sub, "start", DEFAULT_WARMUP_START, lo=0.0, hi=1.0, lo_open=True))


def _progression(fields: Fields, gesture: bool) -> Progression:
    if not fields.has("progression"):
        return Progression()
    sub = fields.mapping("progression", what="progression")
    sub.reject_unknown({"rom_start", "rom_step", "speed_step"})
    rom_start = read_fraction(sub, "rom_start", 1.0, lo=0.0, hi=1.0, lo_open=True)
    rom_step = read_fraction(sub, "rom_step", 0.0, lo=0.0, hi=1.0)
    step_dps, step_factor = 0.0, 1.0
    if sub.has("speed_step"):
        speed = read_speed(sub, "speed_step", None, allow_dps=not gesture)
        if speed.dps is not None:
            step_dps = speed.dps
        else:
            step_factor = float(speed.factor or 1.0)
    return Progression(rom_start, rom_step, step_dps, step_factor)


def _fingers(fields: Fields) -> tuple[str, ...]:
    items = fields.sequence("fingers", None)
    if items is None:
        return ("index", "middle", "ring", "little")
    out: list[str] = []
    for i, name in enumerate(items):
        if name not in FINGERS:
            raise UserError(f"unknown finger {name!r} in fingers; expected some of {', '.join(FINGERS)}",
                            fields.source, items.line_of(i))
        out.append(name)
    if not out:
        raise fields.error("fingers must list at least one finger", "fingers")
    return tuple(out)


@dataclass(frozen=True)
class _Postures:
    """Where a block's excursions start and go (an exercise), or the gesture file it plays."""

    start: Posture
    targets: tuple[Posture, ...] = ()
    names: tuple[str, ...] = ()
    fingers: tuple[str, ...] = ()
    gesture_path: str | None = None


def _block(raw: Any, index: int, line: int | None, script: Fields, poses: dict[str, NamedPose],
           defaults: dict[str, Any]) -> Block:
    if not isinstance(raw, dict):
        raise UserError(f"block {index + 1} must be a mapping (name:, exercise: or gesture:, reps:, ...)",
                        script.source, line)
    fields = Fields(raw, script.source, f"block {index + 1}")
    kind = _block_kind(fields)
    name = fields.string("name", f"block{index + 1}")
    reps, sets, duration_s = _reps_sets(fields, defaults["timer_s"])
    gesture = kind == "gesture"
    speed = read_speed(fields, "speed", defaults["speed"] if not gesture else Speed(factor=1.0),
                       allow_dps=not gesture)
    postures = _block_postures(fields, kind, poses)
    key_lines = {k: fields.line(k) for k in fields.data}
    return Block(
        index=index,
        name=name,
        line=line,
        kind=kind,
        reps=reps,
        sets=sets,
        holds=_holds(fields, defaults["holds"]),
        rest_s=read_duration(fields, "rest", defaults["rest_s"], hi=MAX_REST_S),
        speed=speed,
        start=postures.start,
        targets=postures.targets,
        target_names=postures.names,
        fingers=postures.fingers,
        gesture_path=postures.gesture_path,
        duration_s=duration_s,
        warmup=_warmup(fields),
        progression=_progression(fields, gesture),
        rom=read_rom(fields.mapping("rom", what=f"rom of block {name!r}")) if fields.has("rom") else RomSpec(),
        key_lines=key_lines,
    )


def _block_kind(fields: Fields) -> str:
    """The block's kind (an exercise or "gesture"), refusing the keys that kind does not take."""
    common = {"name", "reps", "sets", "hold", "rest", "speed", "warmup", "progression", "rom", "duration"}
    if fields.has("gesture") and fields.has("exercise"):
        raise fields.error("a block plays either an exercise or a gesture, not both", "gesture")
    if fields.has("gesture"):
        fields.reject_unknown(common | {"gesture"})
        return "gesture"
    exercise = fields.string("exercise", choices=EXERCISES) if fields.has("exercise") else None
    if exercise is None:
        raise fields.error("block needs `exercise: cycle|glide|isolation` or `gesture: FILE`")
    extra = {"cycle": {"from", "to"}, "glide": {"from", "poses"}, "isolation": {"from", "to", "fingers"}}
    fields.reject_unknown(common | {"exercise"} | extra[exercise])
    return exercise


def _reps_sets(fields: Fields, timer_s: float | None) -> tuple[int | None, int, float | None]:
    """(reps, or None for continuous; sets; duration) of a block, checked against each other."""
    reps: int | None
    raw_reps = fields.raw("reps", 1)
    if raw_reps == "continuous":
        reps = None
    else:
        if isinstance(raw_reps, bool) or not isinstance(raw_reps, int):
            raise fields.error(f"reps must be a whole number or `continuous` (until the timer), got {raw_reps!r}", "reps")
        reps = fields.integer("reps", 1, lo=1, hi=MAX_REPS)
    sets = fields.integer("sets", 1, lo=1, hi=MAX_SETS)
    duration_s = read_duration(fields, "duration", None, lo=0.0, lo_open=True)
    if reps is None:
        if sets != 1:
            raise fields.error("a continuous block has one set (it cycles until its duration or the timer)", "sets")
        if duration_s is None and timer_s is None:
            raise fields.error("reps: continuous needs a block `duration:` or a session `timer:`", "reps")
    elif duration_s is not None:
        raise fields.error("duration is for `reps: continuous` blocks; this block has a fixed number of reps", "duration")
    return reps, sets, duration_s


def _block_postures(fields: Fields, kind: str, poses: dict[str, NamedPose]) -> _Postures:
    """The start and targets of an exercise block (from the pose library), or a gesture block's file."""
    straight = poses["straight"].angles
    if kind == "gesture":
        return _Postures(straight, gesture_path=_resolve_path(fields, "gesture"))
    start = read_posture(fields, "from", poses, default=straight)
    if kind == "cycle":
        return _Postures(start, (read_posture(fields, "to", poses),), (_posture_name(fields.raw("to")),))
    if kind == "isolation":
        fingers = _fingers(fields)
        return _Postures(start, (read_posture(fields, "to", poses, default=poses["full_fist"].angles),),
                         tuple(fingers), fingers)
    items = fields.sequence("poses")
    if not items:
        raise fields.error("glide needs a list of poses, e.g. [hook, tabletop, straight_fist, full_fist]", "poses")
    targets = tuple(read_posture(Fields(_one(item, items.line_of(i)), fields.source, "poses"), "pose", poses)
                    for i, item in enumerate(items))
    return _Postures(start, targets, tuple(_posture_name(p) for p in items))


def _one(value: Any, line: int) -> Any:
    from controller.formats.yamlio import LineDict

    out = LineDict(pose=value)
    out.line = line
    out.key_lines = {"pose": line}
    return out


def _posture_name(raw: Any) -> str:
    if isinstance(raw, str):
        return raw
    if isinstance(raw, dict):
        return f"{raw.get('pose', 'straight')}*"
    return str(raw)


def _resolve_path(fields: Fields, key: str) -> str:
    """A file named in a script: relative to the script's folder, else to the working directory."""
    name = fields.string(key)
    here = Path(fields.source).parent / name
    if here.exists():
        return str(here)
    if Path(name).exists():
        return name
    raise fields.error(f"{key} file {name!r} not found (looked next to the script and in the working directory)", key)


def _script_name(top: Fields, source: str) -> str:
    """The session's name, which names its log file: a plain name (never a path)."""
    if not top.has("name"):
        return safe_stem(Path(source).stem)
    name = top.string("name")
    problem = plain_name_problem(name)
    if problem:
        raise top.error(f"name {name!r} {problem}", "name")
    return name


def parse_script(data: Any, source: str, sha256: str = "") -> SessionScript:
    top = Fields(data, source, "session script")
    top.reject_unknown({"name", "description", "speed", "hold", "rest", "timer", "rom", "poses", "blocks"})
    poses = dict(library())
    if top.has("poses"):
        poses.update(parse_pose_table(top.mapping("poses", what="poses"), base_library=poses))
    timer_s = read_duration(top, "timer", None, lo=0.0, lo_open=True)
    holds = _holds(top, Holds(DEFAULT_HOLD_S, DEFAULT_HOLD_S))
    defaults = {
        "speed": read_speed(top, "speed", DEFAULT_SPEED, allow_factor=False),
        "holds": holds,
        "rest_s": read_duration(top, "rest", DEFAULT_REST_S, hi=MAX_REST_S),
        "timer_s": timer_s,
    }
    blocks_raw = top.sequence("blocks")
    if not blocks_raw:
        raise top.error("blocks must list at least one block", "blocks")
    if len(blocks_raw) > MAX_BLOCKS:
        raise UserError(f"{len(blocks_raw)} blocks; a session has at most {MAX_BLOCKS}", source,
                        blocks_raw.line_of(MAX_BLOCKS))
    blocks = [_block(raw, i, blocks_raw.line_of(i), top, poses, defaults) for i, raw in enumerate(blocks_raw)]
    planned = 0
    for block in blocks:
        planned += (block.reps or 0) * block.sets
        if planned > MAX_PLAN_REPS:
            raise UserError(f"the blocks up to {block.name!r} ask for {planned} reps; a session has at most "
                            f"{MAX_PLAN_REPS} (split it into several sessions)", source, block.line)
    seen: dict[str, Block] = {}
    for block in blocks:
        if block.name in seen:
            raise UserError(f"block name {block.name!r} is used twice (also at line {seen[block.name].line}); "
                            f"names identify blocks in logs and reports", source, block.key_lines.get("name", block.line))
        seen[block.name] = block
    return SessionScript(
        name=_script_name(top, source),
        source=source,
        sha256=sha256,
        description=top.string("description", ""),
        timer_s=timer_s,
        rom=read_rom(top.mapping("rom", what="rom")) if top.has("rom") else RomSpec(),
        blocks=blocks,
        poses=poses,
        key_lines={k: top.line(k) for k in top.data},
    )


def load_script(path: str | Path) -> SessionScript:
    """Load and validate a session script; UserError (FILE:LINE) on bad input."""
    name = str(path)
    data = load_file(name, MAX_FILE_BYTES)
    if data is None:   # nothing but blanks and comments: say so, not what a gesture would need
        raise UserError("empty session script: expected a top-level 'blocks:' list of exercises "
                        "(docs/rehab.md)", name)
    if not isinstance(data, dict) or "blocks" not in data:
        raise UserError("not a session script: expected a top-level 'blocks:' list", name,
                        getattr(data, "line", None))
    digest = hashlib.sha256(read_bytes(name, MAX_FILE_BYTES)).hexdigest()
    return parse_script(data, name, digest)
