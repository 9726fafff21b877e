"""`--plant mujoco`: the simulated hand in MuJoCo (the optional `[sim]` extra), with objects to grasp.

The servos stay firmware_sim's (profile, torque limit, thermal model, alarms); the plant replaces
only the quasi-static solve. Each physics step sets every tendon actuator's control to its servo's
excursion, integrates MuJoCo over the step (1 ms steps), and reads back the tendon tensions. A
tendon whose tension hits what its shaft can hold (its actuator force range, updated every step
from the servo's torque limit, back-drive torque with torque off, or 0 for a snapped tendon) makes
the shaft give way to where the tension equals it, as in the quasi-static plant. `spasm` faults
add their stiffness as an applied joint torque.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from firmware_sim.hand import DEG, FingerGeometry, TendonHand
from firmware_sim.mjcf import (
    FingerDesc,
    HandDesc,
    JointDesc,
    ObjectDesc,
    Side,
    build_mjcf,
    joint_springs,
    mjcf_name,
    nominal_bones,
    servo_desc,
)
from firmware_sim.tables import load_table
from firmware_sim.yamlfile import SimConfigError

if TYPE_CHECKING:
    from firmware_sim.servo import Servo

SETTLE_S = 0.3          # the open hand settles this long before the first read


def describe(hand: TendonHand, side: Side = Side.RIGHT, gravity: bool = False,
             default_model: str = "XL330-M288") -> HandDesc:
    """The MJCF description of a simulated hand (config facts only; see firmware_sim/mjcf.py)."""
    fingers: dict[str, list[str]] = {}
    for name in hand.joint_order:
        fingers.setdefault(name.split(".", 1)[0], []).append(name)
    fdescs = []
    for fname, names in fingers.items():
        geo = hand.geometry.get(fname)     # None: linear joints, a wrist (ORCA, HopeJr), no tendon attachments

        def joint(i: int, n: str, geo: FingerGeometry | None = geo) -> JointDesc:
            p = hand.passive.get(n)
            if p is not None:              # held to its driver by a joint equality
                return JointDesc(n, p.lo, p.hi, None, (p.driver, p.k))
            attach = None if geo is None else (geo.attach_mm[i][0] / 1000.0, geo.attach_mm[i][1] / 1000.0)
            return JointDesc(n, hand.joints[n].lo, hand.joints[n].hi, attach)

        joints = tuple(joint(i, n) for i, n in enumerate(names))
        if geo is None:
            bones = nominal_bones(fname, [n.split(".", 1)[1] for n in names])
        else:
            bones = tuple(b / 1000.0 for b in geo.bones_mm)
        fdescs.append(FingerDesc(fname, bones, joints))
    servos = []
    for t in hand.tendons:
        phys = load_table(t.model or default_model).physics
        rev = phys["ticks_per_rev"]
        lo = t.min_ticks if t.min_ticks is not None else t.zero_ticks - 0.5 * rev
        hi = t.max_ticks if t.max_ticks is not None else t.zero_ticks + 0.5 * rev
        servos.append(servo_desc(t.servo_id, t.channel, list(t.routing.items()), t.pulley_mm, t.direction, rev,
                                 t.zero_ticks, lo, hi, phys["stall_torque_nm"], t.stiffness if t.two_way else None))
    name = _hand_name(hand.source)
    return HandDesc(name, tuple(fdescs), tuple(servos), hand.K * 1000.0, hand.T0, hand.gain, side, gravity)


def _hand_name(source: str) -> str:
    from firmware_sim.yamlfile import load_yaml

    data = load_yaml(source)
    name = data.get("name") if isinstance(data, dict) else None
    return str(name) if name else source.rsplit("/", 1)[-1].removesuffix(".yaml")


def config_side(source: str) -> Side:
    """The hand config's `side:` (right when it has none), the plant's default side."""
    from firmware_sim.yamlfile import load_yaml

    data = load_yaml(source)
    side = data.get("side") if isinstance(data, dict) else None
    return Side.LEFT if str(side).lower() == "left" else Side.RIGHT


def import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        raise SimConfigError("--plant mujoco needs the mujoco package, the optional [sim] extra: "
                             "pip install -e '.[sim]'") from None
    return mujoco


class MujocoHand(TendonHand):
    """The tendon hand simulated by MuJoCo; same queries as the quasi-static `TendonHand`."""

    def __init__(self, base: TendonHand, objects: Sequence[ObjectDesc] = (), side: Side = Side.RIGHT) -> None:
        self.__dict__.update(base.__dict__)
        mujoco = import_mujoco()
        self._mj = mujoco
        self.desc = describe(base, side)
        self.xml = build_mjcf(self.desc, objects)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.model.actuator_ctrllimited[:] = 0     # a shaft outside its calibration still pulls
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = {n: int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, mjcf_name(n))])
                      for n in self.joints}
        self._dadr = {n: int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, mjcf_name(n))])
                      for n in self.joints}
        self._act = {t.servo_id: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{mjcf_name(t.channel)}_act")
                     for t in self.tendons}
        self._ten = {t.servo_id: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"{mjcf_name(t.channel)}_tendon")
                     for t in self.tendons}
        self._k_spring = {n: s.k_nm_per_rad for n, s in joint_springs(self.desc).items()}
        self._dt = float(m.opt.timestep)
        self._t0: float | None = None       # bus time at data.time == 0
        self._ctrl_target = self.data.ctrl.copy()

    def settle(self, servos: list[Servo], now: float) -> None:
        """Integrate MuJoCo from the last call to `now` (bus time) with the servos' new shafts."""
        faults = self.bus.faults if self.bus is not None else None
        active = faults if faults is not None and faults.faults else None
        snapped: set[int] = set()
        if active is not None:
            for f in active.snaps(now):
                for t in self.tendons:
                    named = f.ids is not None and t.servo_id in f.ids
                    if named or (f.channel is not None and t.channel == f.channel):
                        snapped.add(t.servo_id)
        by_id = {s.id: s for s in servos}
        m, d, mj = self.model, self.data, self._mj
        limits: dict[int, float] = {}
        target = self._ctrl_target
        for t in self.tendons:
            s = by_id.get(t.servo_id)
            a = self._act[t.servo_id]
            t.snapped = t.servo_id in snapped
            limit = 0.0 if (t.snapped or s is None) else s.torque_limit_nm() / (t.pulley_mm / 1000.0)
            limits[t.servo_id] = limit
            m.actuator_forcerange[a, 0] = -limit
            if t.two_way:
                m.actuator_forcerange[a, 1] = limit
            target[a] = self._excursion(t, s) / 1000.0 if s is not None else 0.0
        spasms = active.spasms(now) if active is not None else []
        if not spasms:
            d.qfrc_applied[:] = 0.0
        if self._t0 is None:
            steps = int(SETTLE_S / self._dt)
            self._t0 = now - steps * self._dt
            d.ctrl[:] = target
        else:
            steps = int((now - self._t0 - d.time) / self._dt + 0.5)
        # the shafts moved steadily over the step: ramp the controls, so no sub-step sees a jump
        start = d.ctrl.copy()
        for k in range(1, steps + 1):
            d.ctrl[:] = start + (target - start) * (k / steps)
            if spasms:
                self._apply_spasms(spasms)      # every sub-step: a stiff spring must not lag a step
            mj.mj_step(m, d)
        if steps == 0:
            mj.mj_forward(m, d)
        self._read_back(by_id, limits)

    def poked(self, servos: list[Servo], now: float) -> None:
        """A poked shaft is a jump no finger can follow: place the hand at the quasi-static plant's
        equilibrium for the new shafts (joints at rest there, controls at the shafts), then go on."""
        self.forget_equilibrium()
        TendonHand.settle(self, servos, now)
        d = self.data
        for name, j in self.joints.items():
            d.qpos[self._qadr[name]] = j.theta
        d.qvel[:] = 0.0
        by_id = {s.id: s for s in servos}
        for t in self.tendons:
            s = by_id.get(t.servo_id)
            d.ctrl[self._act[t.servo_id]] = self._excursion(t, s) / 1000.0 if s is not None else 0.0
        self.settle(servos, now)

    def _apply_spasms(self, spasms: list) -> None:
        d = self.data
        d.qfrc_applied[:] = 0.0
        for f in spasms:
            name = f.joint or ""
            if name not in self._qadr:
                continue
            x = d.qpos[self._qadr[name]]
            lo, hi = f.lo_deg * DEG, f.hi_deg * DEG
            if x > lo:
                d.qfrc_applied[self._dadr[name]] -= (f.gain - 1.0) * self._k_spring[name] * (min(x, hi) - lo)

    def _read_back(self, by_id: dict[int, Servo], limits: dict[int, float]) -> None:
        d = self.data
        for name, j in self.joints.items():
            j.theta = float(d.qpos[self._qadr[name]])
        for t in self.tendons:
            s = by_id.get(t.servo_id)
            k = self._stiffness(t)                                     # N/mm
            pre = self.T0 / k                                          # mm
            length_mm = float(d.ten_length[self._ten[t.servo_id]]) * 1000.0   # = −Σ r θ
            force = -float(d.actuator_force[self._act[t.servo_id]])
            t.tension = force if t.two_way else max(0.0, force)
            limit = limits[t.servo_id]
            t.excursion = self._excursion(t, s) if s is not None else 0.0
            t.stretch = t.excursion + pre + length_mm
            if s is None or t.snapped:
                t.tension = 0.0
                continue
            sign = -1.0 if (t.two_way and t.stretch < 0.0) else 1.0     # a two-way link pushed: gives way back
            if sign * k * t.stretch > limit * (1.0 + 1e-6) + 1e-9:
                # over what the shaft can hold: it gives way until the tension equals the limit
                target = sign * limit / k - pre - length_mm
                s.q -= (t.excursion - target) * t.direction * s.ticks_per_rad / t.pulley_mm
                s.limited = True
                t.excursion = target
                t.stretch = sign * limit / k
                t.tension = sign * limit
        self._publish_loads(by_id)
