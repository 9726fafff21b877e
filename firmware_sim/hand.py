"""The simulated tendon hand the servos pull on (read from a hand config, without `controller`).

Model (quasi-static; the hand's inertia is negligible next to the servos'):
- Each servo reels tendon in by e = pulley_radius · shaft_angle, where shaft_angle (rad) =
  (ticks − zero_ticks) · direction · 2π / ticks_per_rev and zero_ticks (calibration) is the open hand.
- A tendon crosses joints with moment arms r (mm/rad). Its stretch is δ = e + δ0 − Σ r_j θ_j; it is a
  stiff spring: tension T = K · max(δ, 0) (slack tendons pull nothing). δ0 = T0/K is the preload.
- Each joint has an extension spring τ_j = τ0_j + k_j θ_j, preloaded so that at the open hand (θ = 0,
  e = 0) every tendon carries T0 and the hand rests there; τ0 = Rᵀ·T0, k_j = gain · τ0_j / θmax_j.
  A limp joint (no taut tendon) rests at its extension stop. Hard stops at the config's min/max.
- Equilibrium minimises the total elastic energy over the box of joint limits (convex, piecewise
  quadratic): a projected Newton method with backtracking, per group of joints that share tendons.
- A servo's shaft torque is T · pulley_radius. When that exceeds what the servo can produce (its
  current/torque limit, or the gearbox's back-drive torque with torque off) the shaft gives way until
  the two balance — so a servo driven past a hard stop stalls with high load instead of infinite force.
Faults: `spasm` adds stiffness × gain inside a joint range; `snap` cuts a tendon (T = 0).

A 1:1 servo (`transmission: linear`, ORCA style) is simulated as a tendon on its joint alone with
the arm that makes the joint turn ``1 / ratio`` degrees per motor radian: arm = spool radius ·
ratio (motor rad per joint rad), the spool `spool_radius_mm` (default 8 mm); ``inverted`` turns the
direction round. The ratio is the servo's ``travel_deg`` (motor degrees between the joint's stops,
ORCA's joint_motor_travel_v21) over the joint's range, else the calibration's (``ratio_rad_per_deg``,
else its ticks over the range); the joint sits at 0° with the servo at the calibration's zero_ticks.
Its link pulls both ways (an antagonistic tendon pair, stiffness ``linear_stiffness_n_per_mm``), so
the motor stalls, its current rising, at either hard stop: at ``zero + ratio·θ_stop`` (the joint's
mechanical stops; ``handctl calibrate`` finds them).
A coupled servo (one servo, joints with a fixed distribution d_j) is one tendon over its joints
with arms spool · ratio · d_j / Σ d_j², so that joints following the distribution put the first one
where the servo points; how the joints share it then is up to the springs (an
approximation of the mechanism). Tendons may cross an abduction joint with a signed arm (a flexor
pair). Passive joints carry no tendon and are not simulated.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_sim.calibration import read_calibration
from firmware_sim.yamlfile import LineMap, SimConfigError, line_of, load_yaml

if TYPE_CHECKING:
    from firmware_sim.bus import SimBus
    from firmware_sim.servo import Servo

DEG = math.pi / 180.0
DEFAULTS = {
    "tendon_stiffness_n_per_mm": 30.0,   # estimate: braided line plus its sheath
    "tendon_preload_n": 5.0,             # estimate: tension of every tendon at the open hand
    "spring_gain": 0.5,                  # estimate: spring torque rises 50% over the flexion range
    "linear_stiffness_n_per_mm": 1000.0,  # estimate: a 1:1 joint's antagonistic, pretensioned tendon pair
}


@dataclass
class Joint:
    name: str
    lo: float            # rad (extension stop, negative)
    hi: float            # rad (flexion stop)
    tau0: float = 0.0    # N·mm
    k: float = 0.0       # N·mm/rad
    theta: float = 0.0   # rad, current equilibrium


@dataclass(frozen=True)
class FingerGeometry:
    """A finger's bones and tendon attachments (mm), for the MuJoCo model; the quasi-static solve
    needs none of it."""

    bones_mm: tuple[float, ...]
    attach_mm: tuple[tuple[float, float], ...]     # (a, b) per joint, proximal to distal


@dataclass(frozen=True)
class PassiveJoint:
    """A joint without an actuator that follows another of its finger, θ = k·θ_driver. The
    quasi-static plant solves without it; the MuJoCo model holds it there by a joint equality."""

    name: str
    driver: str
    k: float
    lo: float            # rad
    hi: float            # rad


@dataclass
class Tendon:
    servo_id: int
    channel: str
    routing: dict[str, float]          # joint name -> mm/rad
    pulley_mm: float
    direction: int
    zero_ticks: float
    model: str | None
    line: int = 0
    min_ticks: float | None = None     # calibrated limits, when the calibration file gives them
    max_ticks: float | None = None
    excursion: float = 0.0             # mm reeled in
    stretch: float = 0.0               # mm
    tension: float = 0.0               # N (negative: a two-way link pushed toward extension)
    snapped: bool = False
    two_way: bool = False              # a 1:1 servo: the link pulls both ways (stalls at both stops)
    stiffness: float | None = None     # N/mm; None: the hand's tendon stiffness


@dataclass
class Group:
    """Joints coupled by shared tendons, solved together."""

    joints: list[Joint]
    tendons: list[Tendon]
    arms: list[list[float]] = field(default_factory=list)   # per tendon, arm per joint of the group


def _solve_linear(a: list[list[float]], b: list[float]) -> list[float]:
    """Gaussian elimination with partial pivoting for the tiny systems here."""
    n = len(b)
    m = [[*row[:], b[i]] for i, row in enumerate(a)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[piv][col]) < 1e-15:
            continue
        m[col], m[piv] = m[piv], m[col]
        inv = 1.0 / m[col][col]
        for r in range(col + 1, n):
            f = m[r][col] * inv
            if f:
                row_r, row_c = m[r], m[col]
                for c in range(col, n + 1):
                    row_r[c] -= f * row_c[c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        d = m[r][r]
        if abs(d) < 1e-15:
            continue
        s = m[r][n] - sum(m[r][c] * x[c] for c in range(r + 1, n))
        x[r] = s / d
    return x


_Energy = Callable[[list[float]], tuple[float, list[float], list[list[float]]]]


def _energy_of(g: Group, exc: list[float], stiff: list[float], pres: list[float],
               spasm_list: list[Sequence[tuple[float, float, float]]]) -> _Energy:
    """The group's elastic energy as a function of its joint angles, with its gradient and Hessian:
    the joints' extension springs (stiffened over a spasm's range) and the taut tendons (a slack
    one stores nothing; a two-way link pushes as well)."""
    joints = g.joints
    n = len(joints)
    two_way = [t.two_way for t in g.tendons]
    arms = g.arms
    live = [i for i, t in enumerate(g.tendons) if not t.snapped]

    def energy_grad(th: list[float]) -> tuple[float, list[float], list[list[float]]]:
        e = 0.0
        grad = [0.0] * n
        hess = [[0.0] * n for _ in range(n)]
        for a, j in enumerate(joints):
            x = th[a]
            e += j.tau0 * x + 0.5 * j.k * x * x
            grad[a] = j.tau0 + j.k * x
            hess[a][a] = j.k
            for lo, hi, gain in spasm_list[a]:
                extra = (gain - 1.0) * j.k
                if x > lo:
                    d = min(x, hi) - lo
                    grad[a] += extra * d
                    e += extra * (0.5 * d * d + (d * (x - hi) if x > hi else 0.0))
                    if x < hi:
                        hess[a][a] += extra
        for i in live:
            r = arms[i]
            K = stiff[i]
            d = exc[i] + pres[i] - sum(r[a] * th[a] for a in range(n))
            if d > 0.0 or two_way[i]:
                e += 0.5 * K * d * d
                for a in range(n):
                    if r[a]:
                        grad[a] -= K * d * r[a]
                        for b in range(n):
                            if r[b]:
                                hess[a][b] += K * r[a] * r[b]
        return e, grad, hess

    return energy_grad


def _least_energy(energy_grad: _Energy, theta: list[float], lo: list[float], hi: list[float]) -> list[float]:
    """Projected Newton with backtracking from `theta` (clamped into [lo, hi]): joints pressed against
    a stop are held there, the rest take a Newton step on their sub-Hessian."""
    n = len(theta)
    theta = [min(max(x, lo[a]), hi[a]) for a, x in enumerate(theta)]
    e0, grad, hess = energy_grad(theta)
    for _ in range(40):
        free = [a for a in range(n)
                if not ((theta[a] <= lo[a] + 1e-12 and grad[a] > 0) or (theta[a] >= hi[a] - 1e-12 and grad[a] < 0))]
        if not free or max(abs(grad[a]) for a in free) < 1e-7:
            break
        sub = [[hess[a][b] for b in free] for a in free]
        step = _solve_linear(sub, [-grad[a] for a in free])
        alpha = 1.0
        while True:
            trial = theta[:]
            for idx, a in enumerate(free):
                trial[a] = min(max(theta[a] + alpha * step[idx], lo[a]), hi[a])
            e1, g1, h1 = energy_grad(trial)
            if e1 <= e0 + 1e-12 or alpha < 1e-6:
                break
            alpha *= 0.5
        moved = max(abs(trial[a] - theta[a]) for a in range(n))
        theta, e0, grad, hess = trial, e1, g1, h1
        if moved < 1e-12:
            break
    return theta


class TendonHand:
    """The hand's joints and tendons, and the equilibrium solver."""

    def __init__(self, source: str, joints: dict[str, Joint], tendons: list[Tendon], protocol: str | None,
                 protocol_line: int | None, params: dict[str, float]) -> None:
        self.source = source
        self.joints = joints
        self.tendons = tendons
        self.by_servo = {t.servo_id: t for t in tendons}
        self.protocol = protocol
        self.protocol_line = protocol_line
        self.K = params["tendon_stiffness_n_per_mm"]
        self.T0 = params["tendon_preload_n"]
        self.gain = params["spring_gain"]
        for t in tendons:
            if t.two_way and t.stiffness is None:
                t.stiffness = params["linear_stiffness_n_per_mm"]
        self.geometry: dict[str, FingerGeometry] = {}
        self.passive: dict[str, PassiveJoint] = {}
        self.joint_order: tuple[str, ...] = tuple(joints)      # every joint in config order, passive ones too
        self.bus: SimBus | None = None
        self._init_springs()
        self.groups = self._make_groups()
        self._group_keys: list[tuple | None] = [None] * len(self.groups)   # per group, its last converged inputs

    # --- set-up ----------------------------------------------------------------------------
    def _init_springs(self) -> None:
        for j in self.joints.values():
            j.tau0 = 0.0
        for t in self.tendons:
            for name, arm in t.routing.items():
                self.joints[name].tau0 += arm * self.T0
        for j in self.joints.values():
            span = j.hi if j.hi > 0 else 1.0
            j.k = self.gain * j.tau0 / span if j.tau0 > 0 else 1.0

    def _make_groups(self) -> list[Group]:
        parent = {name: name for name in self.joints}

        def find(x: str) -> str:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for t in self.tendons:
            names = list(t.routing)
            for other in names[1:]:
                parent[find(other)] = find(names[0])
        buckets: dict[str, list[str]] = {}
        for name in self.joints:
            buckets.setdefault(find(name), []).append(name)
        groups = []
        for names in buckets.values():
            joints = [self.joints[n] for n in names]
            tendons = [t for t in self.tendons if t.routing and next(iter(t.routing)) in names]
            arms = [[t.routing.get(j.name, 0.0) for j in joints] for t in tendons]
            groups.append(Group(joints, tendons, arms))
        return groups

    def servo_models(self) -> dict[int, str | None]:
        return {t.servo_id: t.model for t in self.tendons}

    def place(self, servos: list[Servo]) -> None:
        """Start every tendon servo at its zero (the open hand) with its model's default model name."""
        for s in servos:
            t = self.by_servo.get(s.id)
            if t is not None:
                s.q = float(t.zero_ticks)
                s.traj_x = s.q

    def attach(self, bus: SimBus) -> None:
        self.bus = bus
        self.settle(bus.servos, bus.now)

    # --- physics ---------------------------------------------------------------------------
    def _excursion(self, t: Tendon, s: Servo) -> float:
        return t.pulley_mm * (s.q - t.zero_ticks) * t.direction / s.ticks_per_rad

    def settle(self, servos: list[Servo], now: float) -> None:
        """Solve the hand for the servos' shaft positions; shafts over their torque limit give way."""
        faults = self.bus.faults if self.bus is not None else None
        spasms = faults.spasms(now) if faults is not None and faults.faults else []
        snapped = set()
        if faults is not None and faults.faults:
            for f in faults.snaps(now):
                for t in self.tendons:
                    by_id_match = f.ids is not None and t.servo_id in f.ids
                    if by_id_match or (f.channel is not None and t.channel == f.channel):
                        snapped.add(t.servo_id)
        by_id = {s.id: s for s in servos}
        faulted = (tuple(sorted(snapped)), tuple(id(f) for f in spasms))
        spasm_by_joint: dict[str, list[tuple[float, float, float]]] = {}
        for f in spasms:
            spasm_by_joint.setdefault(f.joint or "", []).append((f.lo_deg * DEG, f.hi_deg * DEG, f.gain))
        keys = self._group_keys
        pause = self.bus.pause if self.bus is not None else None
        for index, g in enumerate(self.groups):
            if index and pause is not None:
                pause()     # each group is a solve of its own (see SimBus.pause)
            # groups share no joint or tendon: one whose shafts, torque and faults are as they were
            # when it last converged is at that equilibrium still (a finger at rest costs nothing)
            key = (self._group_shafts(g, by_id), faulted)
            if key == keys[index]:
                continue
            for t in g.tendons:
                t.snapped = t.servo_id in snapped
            converged = self._settle_group(g, by_id, spasm_by_joint)
            keys[index] = (self._group_shafts(g, by_id), faulted) if converged else None
        self._publish_loads(by_id)

    def forget_equilibrium(self) -> None:
        """Solve every group again on the next settle (its inputs are not all in the group keys)."""
        self._group_keys = [None] * len(self.groups)

    @staticmethod
    def _group_shafts(g: Group, by_id: dict[int, Servo]) -> tuple:
        """What a group's equilibrium depends on besides faults: its servos' shafts and torque."""
        return tuple((round(s.q, 6), s.torque_on) if (s := by_id.get(t.servo_id)) is not None else None
                     for t in g.tendons)

    def poked(self, servos: list[Servo], now: float) -> None:
        """A test moved a shaft or changed a servo at once (`Emulator.set_register`): settle on it."""
        self.settle(servos, now)

    def _settle_group(self, g: Group, by_id: dict[int, Servo], spasms: dict[str, list]) -> bool:
        """Solve one group; a shaft over its torque limit gives way until its tendon's tension
        equals what it can hold. Per tendon this is a 1-D root find on the excursion: a first step
        with the tendon's own stiffness K (the stiffest the hand can be, so it never overshoots),
        then secant steps, bracketed (regula falsi) once a step has gone too far — a soft joint
        cannot make the shaft overshoot into slack. False if not converged (the next step goes on)."""
        hi: dict[int, tuple[float, float]] = {}     # (excursion, tension) over the limit
        lo: dict[int, tuple[float, float]] = {}     # (excursion, tension) under it, after giving way
        signs: dict[int, float] = {}                # which way each link loads its shaft (two-way links)
        for _ in range(40):
            exc = []
            for t in g.tendons:
                s = by_id.get(t.servo_id)
                t.excursion = self._excursion(t, s) if s is not None else 0.0
                exc.append(t.excursion)
            self._equilibrium(g, exc, spasms)
            done = True
            for t in g.tendons:
                s = by_id.get(t.servo_id)
                if s is None or t.snapped:
                    continue
                sid = t.servo_id
                limit = s.torque_limit_nm() * 1000.0 / t.pulley_mm       # N the shaft can hold
                sign = -1.0 if t.tension < 0.0 else 1.0   # in the loaded direction tension rises with e
                if signs.setdefault(sid, sign) != sign:
                    signs[sid] = sign
                    hi.pop(sid, None)
                    lo.pop(sid, None)
                e, tension = sign * t.excursion, sign * t.tension
                if tension > limit * (1.0 + 1e-4) + 1e-9:
                    prev = hi.get(sid)
                    hi[sid] = (e, tension)
                    if sid in lo:
                        target = self._falsi(lo[sid], hi[sid], limit)
                    else:
                        k = self._stiffness(t)
                        if prev is not None and prev[0] > e and prev[1] > tension:
                            k = (prev[1] - tension) / (prev[0] - e)          # secant: the hand's stiffness
                        target = e - (tension - limit) / k
                elif sid in hi and tension < limit * (1.0 - 1e-4):
                    lo[sid] = (e, tension)
                    target = self._falsi(lo[sid], hi[sid], limit)
                else:
                    continue
                if abs(e - target) < 1e-9:
                    continue
                s.q -= sign * (e - target) * t.direction * s.ticks_per_rad / t.pulley_mm
                s.limited = True
                done = False
            if done:
                return True
        return False

    def _stiffness(self, t: Tendon) -> float:
        return self.K if t.stiffness is None else t.stiffness

    @staticmethod
    def _falsi(lo: tuple[float, float], hi: tuple[float, float], limit: float) -> float:
        """Excursion between lo (under) and hi (over) where the tension meets the limit, kept inside
        the bracket so it always shrinks."""
        (e0, t0), (e1, t1) = lo, hi
        x = e0 + (limit - t0) * (e1 - e0) / (t1 - t0) if t1 != t0 else 0.5 * (e0 + e1)
        w = e1 - e0
        return min(max(x, e0 + 0.05 * w), e1 - 0.05 * w)

    def _equilibrium(self, g: Group, exc: list[float], spasms: dict[str, list]) -> None:
        """The group's statics at these excursions: the joint angles of least elastic energy inside
        the joints' ranges, then each tendon's stretch and tension there."""
        joints = g.joints
        n = len(joints)
        stiff = [self._stiffness(t) for t in g.tendons]
        pres = [self.T0 / k for k in stiff]
        arms = g.arms
        energy_grad = _energy_of(g, exc, stiff, pres, [spasms.get(j.name, ()) for j in joints])
        theta = _least_energy(energy_grad, [j.theta for j in joints], [j.lo for j in joints],
                              [j.hi for j in joints])
        for a, j in enumerate(joints):
            j.theta = theta[a]
        for i, t in enumerate(g.tendons):
            r = arms[i]
            t.stretch = exc[i] + pres[i] - sum(r[a] * theta[a] for a in range(n))
            stretch = t.stretch if t.two_way else max(t.stretch, 0.0)
            t.tension = 0.0 if t.snapped else stiff[i] * stretch

    def _publish_loads(self, by_id: dict[int, Servo]) -> None:
        for t in self.tendons:
            s = by_id.get(t.servo_id)
            if s is not None:
                s.torque_nm = t.tension * t.pulley_mm / 1000.0

    # --- queries ---------------------------------------------------------------------------
    def joint_angles_deg(self) -> dict[str, float]:
        return {name: j.theta / DEG for name, j in self.joints.items()}

    def tendon_state(self) -> dict[int, dict[str, float | bool | str]]:
        return {t.servo_id: {"channel": t.channel, "excursion_mm": t.excursion, "stretch_mm": t.stretch,
                             "tension_n": t.tension, "snapped": t.snapped} for t in self.tendons}


def _num(m: Any, key: str, source: str, what: str, default: float | None = None) -> float:
    if not isinstance(m, dict) or key not in m:
        if default is not None:
            return default
        raise SimConfigError(f"{what}: missing `{key}`", source, getattr(m, "line", None))
    v = m[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        line = line_of(m, key)
        raise SimConfigError(f"{what}: `{key}` is {v!r}, expected a number", source, line)
    return float(v)


def load_hand_sim(path: str | Path, calibration: str | Path | None = None) -> TendonHand:
    """Build the simulated hand from a hand config and its calibration file (the one the config
    names, if any, or ``calibration``: handctl's or LeRobot's, ``firmware_sim.calibration``)."""
    source = str(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise SimConfigError("hand config: expected a mapping at the top", source, 1)
    fingers = _read_fingers(data, source)
    tendons = _read_servos(data, Path(path), fingers.joints, source, calibration)
    raw_bus = data.get("bus")
    bus = raw_bus if isinstance(raw_bus, dict) else {}
    protocol = bus.get("protocol")
    if protocol is not None and protocol not in ("dynamixel", "feetech"):
        raise SimConfigError(f"bus.protocol {protocol!r}, expected dynamixel or feetech", source,
                             line_of(bus, "protocol"))
    hand = TendonHand(source, fingers.joints, tendons, protocol, line_of(bus, "protocol"),
                      _read_params(data, source))
    hand.geometry = fingers.geometry
    hand.passive = fingers.passive
    hand.joint_order = tuple(fingers.order)
    return hand


@dataclass
class _Fingers:
    """What the `fingers` section gives the plant: its joints, passive joints, bone geometry, and
    every joint name in config order."""

    joints: dict[str, Joint] = field(default_factory=dict)
    geometry: dict[str, FingerGeometry] = field(default_factory=dict)
    passive: dict[str, PassiveJoint] = field(default_factory=dict)
    order: list[str] = field(default_factory=list)


def _read_fingers(data: Any, source: str) -> _Fingers:
    """The joints of every finger (a passive one by its rule) and the fingers' geometry."""
    fingers = data.get("fingers")
    if not isinstance(fingers, dict):
        raise SimConfigError("hand config: missing `fingers` mapping", source, getattr(data, "line", 1))
    out = _Fingers()
    for fname, f in fingers.items():
        fj = f.get("joints") if isinstance(f, dict) else None
        if not isinstance(fj, dict):
            raise SimConfigError(f"finger {fname}: missing `joints` mapping", source,
                                 line_of(fingers, fname))
        for jname, spec in fj.items():
            what = f"joint {fname}.{jname}"
            out.order.append(f"{fname}.{jname}")
            if isinstance(spec, dict) and spec.get("kind") == "passive":
                out.passive[f"{fname}.{jname}"] = _passive(fname, jname, spec, fj, source)
                continue
            lo = _num(spec, "min_deg", source, what)
            hi = _num(spec, "max_deg", source, what)
            if not lo <= 0.0 <= hi or lo >= hi:
                raise SimConfigError(f"{what}: min_deg {lo} / max_deg {hi}, expected min_deg <= 0 <= max_deg",
                                     source, spec.line if isinstance(spec, LineMap) else None)
            out.joints[f"{fname}.{jname}"] = Joint(f"{fname}.{jname}", lo * DEG, hi * DEG)
        geo = _geometry(f, len(fj))
        if geo is not None:
            out.geometry[fname] = geo
    return out


def _read_servos(data: Any, path: Path, joints: dict[str, Joint], source: str,
                 calibration: str | Path | None = None) -> list[Tendon]:
    """One tendon per entry of `servos.list` (a 1:1 or coupled servo as a tendon too)."""
    servos = data.get("servos")
    if not isinstance(servos, dict) or not isinstance(servos.get("list"), list):
        raise SimConfigError("hand config has no `servos.list`; expected the servos to simulate "
                             "(id, channel, routing per servo)", source, getattr(servos, "line", None) or 1)
    defaults = servos.get("defaults") or {}
    calib = read_calibration(calibration) if calibration is not None else _load_calibration(data, path)
    tendons: list[Tendon] = []
    seen: set[int] = set()
    for entry in servos["list"]:
        line = getattr(entry, "line", None)
        if not isinstance(entry, dict):
            raise SimConfigError("servo entry: expected {id, channel, routing}", source, line)
        sid = entry.get("id")
        if not isinstance(sid, int) or isinstance(sid, bool) or not 0 <= sid <= 252:
            raise SimConfigError(f"servo id {sid!r}, expected an integer 0..252", source, line)
        if sid in seen:
            raise SimConfigError(f"servo id {sid} appears twice", source, line)
        seen.add(sid)
        kind = entry.get("transmission", defaults.get("transmission", "tendon"))
        if kind in ("linear", "coupled"):
            tendons.append(_linear_tendon(entry, defaults, sid, joints, calib, source, line))
        elif kind == "tendon":
            tendons.append(_routed_tendon(entry, defaults, sid, joints, calib, source, line))
        else:
            raise SimConfigError(f"servo {sid}: transmission {kind!r}, expected tendon, linear or coupled",
                                 source, line)
    return tendons


def _routed_tendon(entry: Any, defaults: Any, sid: int, joints: dict[str, Joint], calib: dict[int, dict[str, float]],
                   source: str, line: int | None) -> Tendon:
    """A tendon servo: its routing (moment arms per joint), pulley, direction and calibrated zero."""
    routing = entry.get("routing") or {}
    if not isinstance(routing, dict) or not routing:
        raise SimConfigError(f"servo {sid}: `routing` must map joints to moment arms (mm/rad)", source, line)
    for jname, arm in routing.items():
        if jname not in joints:
            raise SimConfigError(f"servo {sid}: routing names unknown joint {jname!r}", source, line)
        signed = jname.endswith(".abd") and jname != entry.get("channel")
        if isinstance(arm, bool) or not isinstance(arm, (int, float)) or (arm <= 0 and not signed) or arm == 0:
            raise SimConfigError(f"servo {sid}: moment arm at {jname} is {arm!r}, expected a number > 0",
                                 source, line)
    pulley = _num(entry, "pulley_radius_mm", source, f"servo {sid}",
                  _num(defaults, "pulley_radius_mm", source, "servos.defaults", 12.0))
    direction = int(entry.get("direction", defaults.get("direction", 1)))
    if direction not in (1, -1) or pulley <= 0:
        raise SimConfigError(f"servo {sid}: direction must be 1 or -1 and pulley_radius_mm > 0", source, line)
    model = entry.get("model", defaults.get("model"))
    cal = calib.get(sid, {})
    zero = cal.get("zero_ticks")
    return Tendon(sid, str(entry.get("channel", "")), {k: float(v) for k, v in routing.items()},
                  pulley, direction, float(zero) if zero is not None else 2048.0,
                  str(model) if model else None, line or 0, cal.get("min_ticks"), cal.get("max_ticks"))


def _read_params(data: Any, source: str) -> dict[str, float]:
    """The plant's physics constants: DEFAULTS, overridden by the config's `sim:` section."""
    params = dict(DEFAULTS)
    sim = data.get("sim")
    if isinstance(sim, dict):
        for key in DEFAULTS:
            if key in sim:
                params[key] = _num(sim, key, source, "sim")
                if params[key] < 0 or (key.endswith("stiffness_n_per_mm") and params[key] <= 0):
                    raise SimConfigError(f"sim: {key} must be positive", source, line_of(sim, key))
    return params


DEFAULT_BONE_RATIO = (5.0, 3.0, 2.0)                           # the controller's defaults (docs/model.md)
DEFAULT_PASSIVE_K = 2.0 / 3.0                                  # θ = k·θ_of, the paper's eq. (2), as the controller
DEFAULT_ATTACH_RATIO = ((3.0, 1.0), (1.0, 1.0), (1.0, 3.0))


def _ratio(value: Any, count: int, default: tuple[float, ...]) -> tuple[float, ...]:
    if (isinstance(value, list) and len(value) == count
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in value)):
        return tuple(float(v) for v in value)
    return default


def _passive(finger: str, joint: str, spec: Any, finger_joints: Any, source: str) -> PassiveJoint:
    """A passive joint's rule and range: ``of`` another joint of the finger, ``k`` (2/3 by default),
    the range k times the driver's unless given."""
    what = f"joint {finger}.{joint}"
    of = spec.get("of")
    driver = finger_joints.get(of) if isinstance(of, str) and of != joint else None
    if not isinstance(driver, dict):
        raise SimConfigError(f"{what} is passive: `of` is {of!r}, expected another joint of the {finger}",
                             source, line_of(spec, "of") or getattr(spec, "line", None))
    k = _fraction(spec.get("k", DEFAULT_PASSIVE_K))
    if k is None:
        raise SimConfigError(f"{what}: `k` is {spec.get('k')!r}, expected a number or a fraction such as 2/3",
                             source, line_of(spec, "k"))
    d_lo, d_hi = sorted((k * _num(driver, "min_deg", source, f"joint {finger}.{of}"),
                         k * _num(driver, "max_deg", source, f"joint {finger}.{of}")))
    lo = _num(spec, "min_deg", source, what, default=d_lo)
    hi = _num(spec, "max_deg", source, what, default=d_hi)
    return PassiveJoint(f"{finger}.{joint}", f"{finger}.{of}", k, lo * DEG, hi * DEG)


def _geometry(f: Any, njoints: int) -> FingerGeometry | None:
    """Bones and attachment distances as the controller's model derives them (docs/model.md);
    None when the finger gives no length_mm (the quasi-static plant does without)."""
    length = f.get("length_mm")
    if isinstance(length, bool) or not isinstance(length, (int, float)) or length <= 0 or njoints != 3:
        return None
    ratio = _ratio(f.get("bone_ratio"), 3, DEFAULT_BONE_RATIO)
    bones = tuple(length * r / sum(ratio) for r in ratio)
    s = f.get("s_mm", 5.0 * length / 9.0)
    s = float(s) if isinstance(s, (int, float)) and not isinstance(s, bool) and s > 0 else 5.0 * length / 9.0
    given = f.get("attach_ratio") if isinstance(f.get("attach_ratio"), dict) else {}
    names = list(f["joints"])
    att = [_ratio(given.get(n), 2, DEFAULT_ATTACH_RATIO[i]) for i, n in enumerate(names)]
    attach = ((s, bones[0] * att[0][0] / sum(att[0])),
              (bones[0] * att[0][1] / sum(att[0]), bones[1] * att[1][0] / sum(att[1])),
              (bones[1] * att[1][1] / sum(att[1]), bones[2] * att[2][0] / sum(att[2])))
    return FingerGeometry(bones, attach)


def _linear_tendon(entry: Any, defaults: Any, sid: int, joints: dict[str, Joint], calib: dict[int, dict[str, float]],
                   source: str, line: int | None) -> Tendon:
    """A 1:1 or coupled servo as a tendon (module docstring)."""
    channel = str(entry.get("channel", ""))
    if channel not in joints:
        raise SimConfigError(f"servo {sid}: channel {channel!r} is not a joint of the hand", source, line)
    dist = {channel: 1.0}
    if isinstance(entry.get("joints"), dict):
        dist = {}
        for jname, w in entry["joints"].items():
            value = _fraction(w)
            if jname not in joints or value is None or value == 0:
                raise SimConfigError(f"servo {sid}: joints: {jname}: {w!r}, expected a joint and a weight",
                                     source, line)
            dist[jname] = value
    spool = _num(entry, "spool_radius_mm", source, f"servo {sid}",
                 _num(defaults, "spool_radius_mm", source, "servos.defaults", 8.0))
    cal = calib.get(sid)
    if cal is None:
        raise SimConfigError(f"servo {sid}: a linear servo needs its calibration (ratio and limits) to be "
                             f"simulated", source, line)
    j = joints[channel]
    travel = entry.get("travel_deg")
    if isinstance(travel, bool) or not isinstance(travel, (int, float)) or travel <= 0:
        travel = None
    span = cal["max_ticks"] - cal["min_ticks"] if "min_ticks" in cal and "max_ticks" in cal else None
    tpr = _num(entry, "ticks_per_rev", source, f"servo {sid}",
               _num(defaults, "ticks_per_rev", source, "servos.defaults", 4096.0))
    try:
        ratio = link_ratio((j.hi - j.lo) / DEG, len(dist) == 1, travel, cal.get("ratio_rad_per_deg"), span, tpr)
    except ValueError as err:
        raise SimConfigError(f"servo {sid}: {err}", source, line) from None
    direction = -1 if entry.get("inverted", False) else 1
    model = entry.get("model", defaults.get("model"))
    routing = link_arms_mm(spool, dist, channel, ratio)
    return Tendon(sid, channel, routing, spool, direction, float(cal["zero_ticks"]),
                  str(model) if model else None, line or 0, cal.get("min_ticks"), cal.get("max_ticks"),
                  two_way=len(dist) == 1)


def link_ratio(range_deg: float, one_joint: bool, travel_deg: float | None, ratio_rad_per_deg: float | None,
               span_ticks: float | None, ticks_per_rev: float) -> float:
    """A 1:1 or coupled servo's motor radians per joint radian, as the plant simulates it: a 1:1 servo's
    ``travel_deg`` over its joint's range (the hand's own travel, whatever the calibration says), else
    the calibration's ratio, else its calibrated ticks over the range. ValueError if it has none."""
    if travel_deg is not None and one_joint:
        ratio_deg = travel_deg * DEG / range_deg
    elif ratio_rad_per_deg is not None:
        ratio_deg = ratio_rad_per_deg
    elif span_ticks is not None:
        ratio_deg = span_ticks * (2 * math.pi / ticks_per_rev) / range_deg
    else:
        raise ValueError("a linear servo's calibration needs ratio_rad_per_deg or min_ticks and max_ticks")
    return ratio_deg / DEG


def link_arms_mm(spool_mm: float, weights: Mapping[str, float], channel: str, ratio: float) -> dict[str, float]:
    """The moment arms (mm/rad) of a 1:1 or coupled servo's link on its spool: ``channel`` turns 1/ratio
    rad per motor rad, the other joints in their weights' proportion (module docstring)."""
    first = weights[channel]
    norm = sum((w / first) ** 2 for w in weights.values())
    return {joint: spool_mm * ratio * (w / first) / norm for joint, w in weights.items()}


def _fraction(value: Any) -> float | None:
    """A number, or a fraction written as a string ("2/3")."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str) and value.count("/") == 1:
        a, b = value.split("/")
        try:
            return float(a) / float(b)
        except (ValueError, ZeroDivisionError):
            return None
    return None


def _load_calibration(data: Any, path: Path) -> dict[int, dict[str, float]]:
    """The calibration the hand config names (relative to it); none if it names none or it is missing."""
    ref = data.get("calibration")
    if not ref:
        return {}
    cpath = (path.parent / str(ref)) if not Path(str(ref)).is_absolute() else Path(str(ref))
    if not cpath.is_file():
        return {}
    return read_calibration(cpath)
