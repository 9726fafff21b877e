"""MJCF (MuJoCo's XML) for a tendon hand, from a plain description both packages can build.

`HandDesc` holds only facts from the hand config and its calibration (bones, joint ranges, tendon
routing, pulleys, servo limits) plus the plant's three physics constants. `build_mjcf` turns it into
a model whose statics are the quasi-static plant's (firmware_sim/hand.py), term by term:

- every tendon is a fixed tendon, length = −Σ r_j θ_j (m; it shortens as the joints flex);
- every servo is a `general` actuator on its tendon whose control is the excursion reeled in (m):
  force = −K·(ctrl + δ0 + length) = −tension, clamped to [−T_max, 0] — a stiff spring that can only
  pull, with T_max the servo's stall torque over its pulley (the shaft gives way beyond it);
- every joint has the extension spring τ = −(τ0 + kθ): stiffness k and springref −τ0/k, with
  τ0 = Σ r T0 and k = gain·τ0/θmax, as the plant has them;
- hard stops are the config's ranges (stiff joint limits);
- a passive joint (no actuator, `θ = k·θ_of` in the config) is held to its driver by a joint
  equality, `q = k·q_of`.

Dynamics the quasi-static plant does not have are kept out of the way: an armature and damping per
joint sized from the tendon stiffness it sees (so a 1 ms step is stable and the joint settles in a
few ms), and no self-contact (hand geoms collide with objects only). Layout follows MuJoCo
Menagerie's conventions: one file per side, names without a side prefix, nested default classes
(joint kinds, visual/collision geoms, the tendon servo), the left hand mirrored in x with the joint
axes mirrored too, so a joint angle means the same anatomical motion on either side.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from xml.sax.saxutils import quoteattr

TIMESTEP_S = 0.0005
PALM_THICKNESS_M = 0.020     # estimate: a 3D-printed palm
FINGER_PITCH_M = 0.022       # estimate: knuckle spacing across the palm
PALM_OVER_FINGER = 1.3       # estimate: palm length / longest finger length
DENSITY = 1200.0             # kg/m³, printed plastic (estimate)
LIMIT_SOLREF = "0.0015 1.5"  # stiff, overdamped stops: 3 steps (2 steps, critically damped, can cycle)
LIMIT_SOLIMP = "0.98 0.999 0.0005 0.5 2"
FOLLOW_SOLREF = "0.002 1"    # a passive joint's equality: critically damped over 4 steps
STEP_STIFFNESS = 0.5         # armature so that ω·dt = √(K_j/I)·dt stays near √0.5 ≈ 0.7 (stable below 2;
                             # less armature means lower dynamic loads but softer stops)
DAMPING_RATIO = 1.0          # the joint springs alone (a limp finger)
TENDON_DAMPING_RATIO = 0.3   # taut tendons: enough to stop ringing within ~10 ms, small enough that the
                             # damping force adds little load at speed (~0.1 of stall at 300°/s)


class Side(enum.Enum):
    RIGHT = "right"
    LEFT = "left"


class Axis(enum.Enum):
    """What a hinge does: flexion curls toward the palm, abduction spreads across it."""

    FLEXION = "flexion"
    ABDUCTION = "abduction"


# joint name -> (axis kind, bone it moves); abduction joints share the next flexion joint's bone
BONE_OF = {"cmc": "metacarpal", "mcp": "proximal", "pip": "middle", "dip": "distal", "ip": "distal"}
ABDUCTION_JOINTS = frozenset({"abd", "dev"})
# right hand: flexion curls toward the palm face (−y); positive abduction turns toward the little finger
# (−x; docs/hands.md, both sides alike: the left mirrors the axes)
AXIS_VECTOR = {Axis.FLEXION: (1.0, 0.0, 0.0), Axis.ABDUCTION: (0.0, -1.0, 0.0)}


def mjcf_name(channel: str) -> str:
    """`index.mcp` -> `index_mcp` (MJCF names: no dots, Menagerie style)."""
    return channel.replace(".", "_")


def joint_axis(joint: str) -> Axis:
    return Axis.ABDUCTION if joint in ABDUCTION_JOINTS else Axis.FLEXION


WRIST = "wrist"                # its joints turn the palm itself (about the palm's base), no bones
NOMINAL_BONES = Path(__file__).with_name("nominal_bones.yaml")


@cache
def _nominal() -> dict:
    from firmware_sim.yamlfile import load_yaml

    data = load_yaml(NOMINAL_BONES)
    return data if isinstance(data, dict) else {}


def nominal_bones(finger: str, joints: Sequence[str]) -> tuple[float, ...]:
    """Bone lengths (m) for a finger the config gives no geometry (nominal_bones.yaml): one per
    flexion joint; none for the wrist."""
    flexing = sum(1 for j in joints if joint_axis(j) is Axis.FLEXION)
    if finger == WRIST or flexing == 0:
        return ()
    data = _nominal()
    entry = data.get("fingers", {}).get(finger, {})
    length = float(entry.get("length_mm", data.get("default_length_mm", 75))) / 1000.0
    ratios = data.get("ratios", {}).get(flexing) or [1] * flexing
    total = float(sum(ratios))
    return tuple(length * float(r) / total for r in ratios)


@dataclass(frozen=True)
class JointDesc:
    channel: str                 # <finger>.<joint>
    lo_rad: float
    hi_rad: float
    attach_m: tuple[float, float] | None = None   # tendon attachments before/after the joint
    follows: tuple[str, float] | None = None      # a passive joint: (driver channel, k), θ = k·θ_driver


@dataclass(frozen=True)
class FingerDesc:
    name: str
    bones_m: tuple[float, ...]   # one per flexion joint, proximal to distal
    joints: tuple[JointDesc, ...]


@dataclass(frozen=True)
class ServoDesc:
    id: int
    channel: str
    arms_m: tuple[tuple[str, float], ...]   # (joint channel, moment arm m/rad)
    pulley_m: float
    excursion_m: tuple[float, float]        # reeled-in range the calibration allows (min, max)
    force_max_n: float                      # stall torque / pulley radius
    stiffness_n_per_m: float | None = None  # a two-way link's (a 1:1 servo); None: a tendon, the hand's K

    @property
    def two_way(self) -> bool:
        """A 1:1 servo's link pulls both ways (the plant's antagonistic pair): it pushes as well."""
        return self.stiffness_n_per_m is not None

    def stiffness(self, desc: HandDesc) -> float:
        return desc.tendon_stiffness_n_per_m if self.stiffness_n_per_m is None else self.stiffness_n_per_m


@dataclass(frozen=True)
class HandDesc:
    name: str
    fingers: tuple[FingerDesc, ...]
    servos: tuple[ServoDesc, ...]
    tendon_stiffness_n_per_m: float
    preload_n: float
    spring_gain: float
    side: Side = Side.RIGHT
    gravity: bool = False          # the quasi-static plant neglects the phalanges' weight

    def joints(self) -> list[JointDesc]:
        return [j for f in self.fingers for j in f.joints]


@dataclass(frozen=True)
class Spring:
    tau0_nm: float
    k_nm_per_rad: float

    @property
    def springref(self) -> float:
        return -self.tau0_nm / self.k_nm_per_rad


def joint_springs(desc: HandDesc) -> dict[str, Spring]:
    """The plant's extension springs: τ0 = Σ r·T0 over the tendons crossing, k = gain·τ0/θmax."""
    tau0 = {j.channel: 0.0 for j in desc.joints()}
    for s in desc.servos:
        for ch, arm in s.arms_m:
            tau0[ch] += arm * desc.preload_n
    out = {}
    for j in desc.joints():
        span = j.hi_rad if j.hi_rad > 0 else 1.0
        t = tau0[j.channel]
        # a joint no tendon crosses keeps the plant's unit spring (1 N·mm/rad) at rest
        out[j.channel] = Spring(t, desc.spring_gain * t / span) if t > 0 else Spring(0.0, 1e-3)
    return out


def tendon_stiffness_at(desc: HandDesc) -> dict[str, float]:
    """Σ K r² per joint (N·m/rad): the stiffness a joint feels from its taut tendons."""
    out = {j.channel: 0.0 for j in desc.joints()}
    for s in desc.servos:
        for ch, arm in s.arms_m:
            out[ch] += s.stiffness(desc) * arm * arm
    return out


def excursion_m(pulley_mm: float, ticks: float, zero_ticks: float, direction: int, ticks_per_rev: float) -> float:
    """Tendon reeled in (m) at a shaft position, as the plant and the controller's mapping define it."""
    return pulley_mm / 1000.0 * (ticks - zero_ticks) * direction * 2.0 * math.pi / ticks_per_rev


def servo_desc(servo_id: int, channel: str, arms_mm: Sequence[tuple[str, float]], pulley_mm: float,
               direction: int, ticks_per_rev: float, zero: float, lo_ticks: float, hi_ticks: float,
               stall_nm: float, link_n_per_mm: float | None = None) -> ServoDesc:
    """A servo from config units (mm, ticks, N·m) — the one conversion both packages use;
    `link_n_per_mm`: a 1:1 servo's two-way link stiffness (None: a tendon)."""
    a = excursion_m(pulley_mm, lo_ticks, zero, direction, ticks_per_rev)
    b = excursion_m(pulley_mm, hi_ticks, zero, direction, ticks_per_rev)
    return ServoDesc(servo_id, channel, tuple((ch, arm / 1000.0) for ch, arm in arms_mm), pulley_mm / 1000.0,
                     (min(a, b), max(a, b)), stall_nm / (pulley_mm / 1000.0),
                     None if link_n_per_mm is None else link_n_per_mm * 1000.0)


# ------------------------------------------------------------------------------------ objects
class Shape(enum.Enum):
    CYLINDER = "cylinder"
    SPHERE = "sphere"
    BOX = "box"


@dataclass(frozen=True)
class ObjectDesc:
    """A rigid object fixed in the world for the hand to close on (sizes in m)."""

    shape: Shape
    size: tuple[float, ...]        # cylinder (radius, half height), sphere (radius,), box half sizes
    pos: tuple[float, float, float]
    axis: str = "x"                # cylinder axis: x (across the palm), y or z
    name: str = "object"


OBJECT_FORM = ("cylinder:radius=R,height=H,pos=X,Y,Z[,axis=x|y|z] | sphere:radius=R,pos=X,Y,Z | "
               "box:size=SX,SY,SZ,pos=X,Y,Z (metres, full sizes)")


def parse_object(spec: str) -> ObjectDesc:
    """`cylinder:radius=0.03,height=0.12,pos=0,-0.04,0.12` -> ObjectDesc; ValueError says what is wrong."""
    kind, _, rest = spec.strip().partition(":")
    try:
        shape = Shape(kind.strip().lower())
    except ValueError:
        raise ValueError(f"object {spec!r}: unknown shape {kind!r}; expected {OBJECT_FORM}") from None
    fields: dict[str, list[str]] = {}
    key = ""
    for part in rest.split(","):
        if "=" in part:
            key, _, value = part.partition("=")
            key = key.strip().lower()
            fields[key] = [value]
        elif key:
            fields[key].append(part)
        elif part.strip():
            raise ValueError(f"object {spec!r}: {part!r} is not key=value; expected {OBJECT_FORM}")
    need = {Shape.CYLINDER: ("radius", "height"), Shape.SPHERE: ("radius",), Shape.BOX: ("size",)}[shape]
    allowed = {*need, "pos", "axis"} if shape is Shape.CYLINDER else {*need, "pos"}
    unknown = sorted(set(fields) - allowed)
    if unknown or any(k not in fields for k in (*need, "pos")):
        raise ValueError(f"object {spec!r}: expected {OBJECT_FORM}")

    def numbers(k: str, count: int, positive: bool) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in fields[k])
        except ValueError:
            raise ValueError(f"object {spec!r}: {k} must be numbers, got {','.join(fields[k])!r}") from None
        if len(values) != count or any(not math.isfinite(v) for v in values) or (positive and min(values) <= 0):
            raise ValueError(f"object {spec!r}: {k} must be {count} finite{' positive' if positive else ''} "
                             f"number(s), got {','.join(fields[k])!r}")
        return values

    pos = numbers("pos", 3, False)
    axis = fields.get("axis", ["x"])[0].strip().lower()
    if axis not in ("x", "y", "z"):
        raise ValueError(f"object {spec!r}: axis must be x, y or z, got {axis!r}")
    size: tuple[float, ...]
    if shape is Shape.CYLINDER:
        size = (numbers("radius", 1, True)[0], 0.5 * numbers("height", 1, True)[0])
    elif shape is Shape.SPHERE:
        size = numbers("radius", 1, True)
    else:
        size = tuple(0.5 * v for v in numbers("size", 3, True))
    return ObjectDesc(shape, size, (pos[0], pos[1], pos[2]), axis)


# ------------------------------------------------------------------------------------ geometry
def _fmt(*values: float) -> str:
    return " ".join(f"{v:.9g}" if abs(v) > 1e-12 else "0" for v in values)


def _quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def _quat_axis(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    s = math.sin(angle / 2.0)
    return (math.cos(angle / 2.0), axis[0] * s, axis[1] * s, axis[2] * s)


@dataclass
class _Mirror:
    """x -> -x for positions; rotations and axial vectors transform as P·R·P (det P = -1)."""

    on: bool

    def pos(self, p: Sequence[float]) -> tuple[float, ...]:
        return (-p[0], p[1], p[2]) if self.on else tuple(p)

    def quat(self, q: Sequence[float]) -> tuple[float, ...]:
        return (q[0], q[1], -q[2], -q[3]) if self.on else tuple(q)

    def axis(self, a: Sequence[float]) -> tuple[float, ...]:
        return (a[0], -a[1], -a[2]) if self.on else tuple(a)


@dataclass
class _Xml:
    lines: list[str] = field(default_factory=list)
    depth: int = 0

    def open(self, tag: str, **attrs: object) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{_attrs(attrs)}>")
        self.depth += 1

    def close(self, tag: str) -> None:
        self.depth -= 1
        self.lines.append("  " * self.depth + f"</{tag}>")

    def leaf(self, tag: str, **attrs: object) -> None:
        self.lines.append("  " * self.depth + f"<{tag}{_attrs(attrs)}/>")

    def comment(self, text: str) -> None:
        self.lines.append("  " * self.depth + f"<!-- {text} -->")


def _attrs(attrs: dict[str, object]) -> str:
    out = []
    for key, value in attrs.items():
        if value is None:
            continue
        name = key.rstrip("_")
        out.append(f" {name}={quoteattr(str(value))}")
    return "".join(out)


def _finger_layout(desc: HandDesc) -> dict[str, tuple[tuple[float, float, float], tuple[float, ...]]]:
    """Right-hand base position and orientation of each finger on the palm (estimates).

    Palm in the x-z plane, its face toward −y, fingers along +z, thumb on the +x side; the long
    fingers stand in a row on the palm's top edge, the thumb on its side, turned across the palm."""
    longs = [f for f in desc.fingers if f.name not in ("thumb", WRIST)]
    n = len(longs)
    top = palm_length(desc)
    out: dict[str, tuple[tuple[float, float, float], tuple[float, ...]]] = {}
    longest = max((sum(f.bones_m) for f in longs), default=0.0)
    for i, f in enumerate(longs):
        x = (0.5 * (n - 1) - i) * FINGER_PITCH_M
        drop = 0.25 * (longest - sum(f.bones_m))       # shorter fingers sit lower on the palm
        out[f.name] = ((x, 0.0, top - drop), (1.0, 0.0, 0.0, 0.0))
    for f in desc.fingers:
        if f.name == "thumb":
            q = _quat_mul(_quat_axis((0.0, 1.0, 0.0), math.radians(40.0)),
                          _quat_axis((0.0, 0.0, 1.0), math.radians(-70.0)))
            out[f.name] = ((0.5 * n * FINGER_PITCH_M, -0.5 * PALM_THICKNESS_M, 0.3 * top), q)
    return out


def palm_length(desc: HandDesc) -> float:
    longest = max((sum(f.bones_m) for f in desc.fingers if f.name != WRIST), default=0.06)
    return PALM_OVER_FINGER * longest


def _bone_radius(length: float) -> float:
    return max(0.004, min(0.009, 0.25 * length + 0.002))


# ------------------------------------------------------------------------------------ the model
def build_mjcf(desc: HandDesc, objects: Sequence[ObjectDesc] = (), timestep: float = TIMESTEP_S) -> str:
    """The MJCF text of the hand (and objects to grasp)."""
    mirror = _Mirror(desc.side is Side.LEFT)
    side = desc.side.value
    inertia = joint_inertia(desc, timestep)
    cls = f"handctl_{side}"
    x = _Xml()
    x.open("mujoco", model=f"{desc.name} ({side} hand)")
    x.comment("generated by handctl from the hand config; edit the config, not this file")
    x.leaf("compiler", angle="radian", autolimits="true")
    # gravity off by default, as in the quasi-static plant: a joint held only by its weak extension
    # spring (its one taut tendon also crosses another joint) would sag by ~1-2° under its own weight
    x.leaf("option", timestep=f"{timestep:g}", integrator="implicitfast",
           gravity="0 0 -9.81" if desc.gravity else "0 0 0")
    _defaults(x, desc, cls, mirror)
    _worldbody(x, desc, objects, cls, mirror, inertia)
    _tendons(x, desc)
    _actuators(x, desc, inertia)
    _equalities(x, desc)
    _sensors(x, desc)
    x.close("mujoco")
    return "\n".join(x.lines) + "\n"


def _defaults(x: _Xml, desc: HandDesc, cls: str, mirror: _Mirror) -> None:
    """The default classes: the hand's joints, the two joint axes, visual and collision geoms, the servo."""
    x.open("default")
    x.open("default", class_=cls)
    x.leaf("joint", type="hinge", limited="true", solreflimit=LIMIT_SOLREF, solimplimit=LIMIT_SOLIMP)
    x.open("default", class_="flexion")
    x.leaf("joint", axis=_fmt(*mirror.axis(AXIS_VECTOR[Axis.FLEXION])))
    x.close("default")
    x.open("default", class_="abduction")
    x.leaf("joint", axis=_fmt(*mirror.axis(AXIS_VECTOR[Axis.ABDUCTION])))
    x.close("default")
    x.open("default", class_="visual")
    x.leaf("geom", group="1", contype="0", conaffinity="0", density="0", rgba="0.85 0.82 0.76 1")
    x.close("default")
    x.open("default", class_="collision")
    # hand geoms touch objects only (contype 1 meets an object's conaffinity 1), never each other
    x.leaf("geom", group="3", contype="1", conaffinity="0", density=f"{DENSITY:g}", condim="3",
           friction="1 0.005 0.0001", rgba="0.3 0.5 0.8 0.4")
    x.close("default")
    x.open("default", class_="tendon_servo")
    k = desc.tendon_stiffness_n_per_m
    x.leaf("general", dyntype="none", gaintype="fixed", biastype="affine", ctrllimited="true",
           forcelimited="true", gainprm=_fmt(-k))
    x.close("default")
    x.close("default")
    x.close("default")


def _worldbody(x: _Xml, desc: HandDesc, objects: Sequence[ObjectDesc], cls: str, mirror: _Mirror,
               inertia: dict[str, float]) -> None:
    """A light, the palm (turned by the wrist's joints, if any) with its fingers, and the objects."""
    springs = joint_springs(desc)
    carried = carried_inertia(desc)
    x.open("worldbody")
    x.leaf("light", name="key", pos="0.3 -0.5 0.6", dir="-0.4 0.6 -0.6", directional="true")
    top = palm_length(desc)
    layout = _finger_layout(desc)
    x.open("body", name="palm", childclass=cls, pos="0 0 0")
    for f in desc.fingers:
        if f.name == WRIST:                 # the wrist turns the palm about its base
            for j in f.joints:
                _joint(x, j, springs, inertia, carried)
    half = (0.5 * (max(4, len(layout)) * FINGER_PITCH_M), 0.5 * PALM_THICKNESS_M, 0.5 * top)
    x.leaf("geom", name="palm_visual", class_="visual", type="box", size=_fmt(*half), pos=_fmt(0, 0, 0.5 * top))
    x.leaf("geom", name="palm_collision", class_="collision", type="box", size=_fmt(*half),
           pos=_fmt(0, 0, 0.5 * top))
    for f in desc.fingers:
        if f.name in layout:
            pos, quat = layout[f.name]
            _finger(x, f, pos, quat, mirror, springs, inertia, carried)
    x.close("body")
    for i, o in enumerate(objects):
        _object(x, o, i, mirror)
    x.close("worldbody")


def _tendons(x: _Xml, desc: HandDesc) -> None:
    """One fixed tendon per servo: length = −Σ r_j θ_j over the joints it crosses."""
    x.open("tendon")
    for s in desc.servos:
        x.open("fixed", name=f"{mjcf_name(s.channel)}_tendon")
        for ch, arm in s.arms_m:
            x.leaf("joint", joint=mjcf_name(ch), coef=_fmt(-arm))
        x.close("fixed")
    x.close("tendon")


def _actuators(x: _Xml, desc: HandDesc, inertia: dict[str, float]) -> None:
    """One stiff pull-only spring per servo on its tendon (a 1:1 servo's link pushes as well)."""
    x.open("actuator")
    for s in desc.servos:
        ks = s.stiffness(desc)
        if s.two_way:       # a 1:1 servo's link pushes too: stiffer, and its force range is both ways
            x.comment(f"servo {s.id}: ctrl = link reeled in (m), force = -tension (N), both ways")
        else:
            x.comment(f"servo {s.id}: ctrl = tendon reeled in (m), force = -tension (N)")
        x.leaf("general", name=f"{mjcf_name(s.channel)}_act", class_="tendon_servo",
               tendon=f"{mjcf_name(s.channel)}_tendon", ctrlrange=_fmt(*s.excursion_m),
               forcerange=_fmt(-s.force_max_n, s.force_max_n if s.two_way else 0.0),
               gainprm=_fmt(-ks) if s.two_way else None,
               biasprm=_fmt(-desc.preload_n, -ks, -tendon_damping(desc, s, inertia)))
    x.close("actuator")


def _equalities(x: _Xml, desc: HandDesc) -> None:
    """A joint equality per passive joint (none, and no section, when the hand has none)."""
    followers = [j for j in desc.joints() if j.follows is not None]
    if not followers:
        return
    # a passive joint has no actuator: a joint equality keeps it at k times its driver, as the
    # hand config's rule says (a soft constraint, settling in a few ms)
    x.open("equality")
    for j in followers:
        driver, k = j.follows or ("", 0.0)
        x.leaf("joint", name=f"{mjcf_name(j.channel)}_follows", joint1=mjcf_name(j.channel),
               joint2=mjcf_name(driver), polycoef=_fmt(0.0, k, 0.0, 0.0, 0.0), solref=FOLLOW_SOLREF)
    x.close("equality")


def _sensors(x: _Xml, desc: HandDesc) -> None:
    """Every joint's angle and every servo's actuator force."""
    x.open("sensor")
    for j in desc.joints():
        x.leaf("jointpos", name=f"{mjcf_name(j.channel)}_pos", joint=mjcf_name(j.channel))
    for s in desc.servos:
        x.leaf("actuatorfrc", name=f"{mjcf_name(s.channel)}_force", actuator=f"{mjcf_name(s.channel)}_act")
    x.close("sensor")

def _bodies(f: FingerDesc) -> list[tuple[JointDesc, list[JointDesc]]]:
    """The finger's bodies: each flexion joint with the joints that turn its bone. An abduction joint
    shares the bone of the flexion joint before it (the thumb's cmc + abd: a two-axis base), or of the
    next one when it comes first (a long finger's abd + mcp)."""
    out: list[tuple[JointDesc, list[JointDesc]]] = []
    pending: list[JointDesc] = []
    for j in f.joints:
        if joint_axis(j.channel.split(".", 1)[1]) is Axis.ABDUCTION:
            if out:
                out[-1][1].append(j)
            else:
                pending.append(j)
            continue
        out.append((j, [*pending, j]))
        pending = []
    return out


def _finger(x: _Xml, f: FingerDesc, pos: Sequence[float], quat: Sequence[float], mirror: _Mirror,
            springs: dict[str, Spring], inertia: dict[str, float], carried: dict[str, float]) -> None:
    depth = 0
    bones = iter(f.bones_m)
    here = tuple(pos)
    orient: Sequence[float] | None = quat
    for j, moved_by in _bodies(f):
        joint = j.channel.split(".", 1)[1]
        length = next(bones, 0.02)
        body = f"{f.name}_{BONE_OF.get(joint, joint + '_link')}"
        attrs: dict[str, object] = {"name": body, "pos": _fmt(*mirror.pos(here))}
        if orient is not None and tuple(orient) != (1.0, 0.0, 0.0, 0.0):
            attrs["quat"] = _fmt(*mirror.quat(orient))
        x.open("body", **attrs)
        for jj in moved_by:
            _joint(x, jj, springs, inertia, carried)
        r = _bone_radius(length)
        for kind in ("visual", "collision"):
            x.leaf("geom", name=f"{body}_{kind}", class_=kind, type="capsule",
                   fromto=_fmt(0, 0, 0, *mirror.pos((0.0, 0.0, length))), size=_fmt(r))
        if j.attach_m is not None:
            x.leaf("site", name=f"{mjcf_name(j.channel)}_insertion", pos=_fmt(*mirror.pos((0.0, -r, j.attach_m[1]))),
                   size="0.0015", group="4")
        depth += 1
        here = (0.0, 0.0, length)
        orient = None
    x.leaf("site", name=f"{f.name}_tip", pos=_fmt(*mirror.pos(here)), size="0.002", group="4")
    for _ in range(depth):
        x.close("body")


def joint_inertia(desc: HandDesc, dt: float) -> dict[str, float]:
    """Armature per joint: enough that its stiffest mode (all its tendons taut) stays at ω·dt ≈ 0.7."""
    springs = joint_springs(desc)
    return {ch: max(k, springs[ch].k_nm_per_rad) * dt * dt / STEP_STIFFNESS
            for ch, k in tendon_stiffness_at(desc).items()}


def tendon_damping(desc: HandDesc, servo: ServoDesc, inertia: dict[str, float]) -> float:
    """Damping along a tendon (N·s/m), TENDON_DAMPING_RATIO of critical on the joints it moves; it
    acts only while the tendon is taut (the actuator force is clamped at 0 when slack)."""
    mobility = sum(arm * arm / inertia[ch] for ch, arm in servo.arms_m)
    return 2.0 * TENDON_DAMPING_RATIO * math.sqrt(servo.stiffness(desc) / mobility)


def _capsule_mass(length: float) -> float:
    r = _bone_radius(length)
    return DENSITY * (math.pi * r * r * length + 4.0 / 3.0 * math.pi * r ** 3)


def carried_inertia(desc: HandDesc) -> dict[str, float]:
    """What each joint turns, as inertia about it (kg·m², the hand straight): the bones beyond it,
    and for the wrist the palm and every finger. A joint held by its spring alone (a slack 1:1
    tendon, an abduction between two opposed tendons, the wrist) is damped against this, not only
    against its armature, so that it settles as the quasi-static plant assumes instead of ringing."""
    out: dict[str, float] = {}
    for f in desc.fingers:
        if f.name == WRIST:
            continue
        masses = [_capsule_mass(b) for b in f.bones_m]
        for k, (_flexion, moved_by) in enumerate(_bodies(f)):
            reach, inertia = 0.0, 0.0
            for b, m in zip(f.bones_m[k:], masses[k:], strict=False):
                inertia += m * (reach + 0.5 * b) ** 2
                reach += b
            for jj in moved_by:
                out[jj.channel] = inertia
    wrist = [f for f in desc.fingers if f.name == WRIST]
    if wrist:
        top = palm_length(desc)
        width = max(4, len(_finger_layout(desc))) * FINGER_PITCH_M
        inertia = DENSITY * width * PALM_THICKNESS_M * top * (top / 2.0) ** 2
        for f in desc.fingers:
            if f.name != WRIST:
                inertia += sum(_capsule_mass(b) for b in f.bones_m) * (top + 0.5 * sum(f.bones_m)) ** 2
        for j in wrist[0].joints:
            out[j.channel] = inertia
    return out


def _joint(x: _Xml, j: JointDesc, springs: dict[str, Spring], inertia: dict[str, float],
           carried: dict[str, float]) -> None:
    spring = springs[j.channel]
    armature = inertia[j.channel]
    # critical for the spring alone (a limp joint) with what the joint carries
    damping = 2.0 * DAMPING_RATIO * math.sqrt(spring.k_nm_per_rad * (armature + carried.get(j.channel, 0.0)))
    axis = joint_axis(j.channel.split(".", 1)[1])
    x.leaf("joint", name=mjcf_name(j.channel), class_=axis.value, range=_fmt(j.lo_rad, j.hi_rad),
           stiffness=_fmt(spring.k_nm_per_rad), springref=_fmt(spring.springref),
           armature=_fmt(armature), damping=_fmt(damping))


def _object(x: _Xml, o: ObjectDesc, index: int, mirror: _Mirror) -> None:
    name = o.name if index == 0 else f"{o.name}{index + 1}"
    attrs: dict[str, object] = {"name": name, "pos": _fmt(*mirror.pos(o.pos))}
    if o.shape is Shape.CYLINDER and o.axis != "z":
        attrs["quat"] = _fmt(*(_quat_axis((0.0, 1.0, 0.0), math.pi / 2) if o.axis == "x"
                               else _quat_axis((1.0, 0.0, 0.0), math.pi / 2)))
    x.open("body", **attrs)
    x.leaf("geom", name=f"{name}_geom", type=o.shape.value, size=_fmt(*o.size), contype="0", conaffinity="1",
           condim="3", friction="1 0.005 0.0001", rgba="0.8 0.45 0.2 1", group="0")
    x.close("body")
