"""Tendon tensioning: the chosen servos hold where they are at a low current while their tendons are
wound or tightened by hand (``handctl tension``; orca-core 0.12.0's ``tension()`` does the same job).

Each chosen servo goes, torque off, into current-based position mode with its goal current at the
tension current, is given its present position as goal (clamped to its calibrated range) and its
torque. A tendon pulled tighter by hand meets a servo that holds with no more force than that
current; ``rows()`` reads position and current for the live lines. ``finish()``, whatever ended the
hold, turns the chosen servos limp, puts them back in the mode play runs them in (position, or
extended position for a 1:1 servo: controller/play/frame.py) with the goal current at their
Current Limit, then has ``controller.play.hygiene.check_servo_modes`` read every register play
expects and put back any that still differs.

Before anything moves: only servos with current-based position mode (a model without it — SCS0009,
STS3215, the XC430 of ORCA's wrist — cannot hold at a limited current) and a current within
``current_bound`` (the model's stall current times the servo's ``safety.load_threshold``, and the
servo's own Current Limit once the bus is open).

``pull`` (``--pull DEG``, opt-in: orca-core pulls 15° by default) then turns every chosen servo that
many degrees in its reel-in sense (a tendon servo's ``direction``; a 1:1 servo positive, as orca-core
turns its finger motors) at PULL_SPEED_DPS under the same current, the goals clamped to the
calibrated range, waits until they stop moving (a taut tendon stalls short of the goal) and holds
them where they stopped, so no servo is left pushing toward a goal it cannot reach.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from controller.bus.base import Bus, BusError, PortVanished, StateField
from controller.bus.tables import OperatingMode, Reg, ServoModel, TableRegistry, default_registry
from controller.config.safety import SafetyConfig
from controller.config.servos import ServoSpec
from controller.errors import UserError
from controller.names import PARTS
from controller.play.ending import critical
from controller.transmission.mapping import TendonMapping

DEFAULT_CURRENT_MA = 100.0     # orca-core 0.12.0's guided tensioning holds at HOLD_CURRENT_MA = 100
MIN_CURRENT_MA = 5.0           # below this an X-series servo does not hold its own horn
CLAMP_MARGIN = 0.03            # a present position this far outside its range (of the span) is refused
READ_FIELDS = frozenset({StateField.POSITION, StateField.CURRENT, StateField.TEMPERATURE})
MAX_PULL_DEG = 45.0            # at most this far per pull (orca-core pulls 15°, then 15° more per ask)
PULL_SPEED_DPS = 10.0          # orca-core's PULL_SPEED_DEG_S
PULL_STEP_S = 0.05             # orca-core's PULL_STEP_S
SETTLE_TICKS = 6               # still: no servo moved more than this (orca-core: 0.01 rad, 6.5 ticks) ...
SETTLE_HOLD_S = 0.5            # ... for this long (orca-core's SETTLE_HOLD_S)
SETTLE_TIMEOUT_S = 5.0         # then held where they are anyway (orca-core's SETTLE_TIMEOUT_S)


class Ending(enum.Enum):
    """Why a hold ended."""

    ENTER = "Enter"
    TIME = "time up"
    SIGNAL = "signal"
    HOT = "too hot"


@dataclass(frozen=True)
class Row:
    """One servo's live line: where it is, what it holds, what it draws."""

    servo_id: int
    channel: str
    position: int | None
    goal: int
    current_ma: float | None
    limit_ma: float
    temperature_c: float | None = None


def finger_of(spec: ServoSpec) -> str:
    """The part (finger or wrist) a servo belongs to: its channel's first half."""
    return spec.channel.split(".", 1)[0]


def select_servos(specs: Sequence[ServoSpec], fingers: str | None) -> list[ServoSpec]:
    """The servos of ``--fingers`` (a comma list of parts), default every finger's (not the wrist,
    which orca-core's routine leaves alone too). UserError naming a part the hand has no servo of."""
    parts = [p for p in PARTS if any(finger_of(s) == p for s in specs)]
    if fingers is None:
        chosen = [p for p in parts if p != "wrist"]
    else:
        chosen = [w.strip() for w in fingers.split(",") if w.strip()]
        if not chosen:
            raise UserError(f"--fingers: give one or more of {', '.join(parts)}, separated by commas")
        for word in chosen:
            if word not in parts:
                what = "unknown finger" if word not in PARTS else "no servo of this hand drives"
                raise UserError(f"--fingers: {what} {word!r}; this hand's: {', '.join(parts)}")
    out = [s for s in specs if finger_of(s) in chosen]
    if not out:
        raise UserError("--fingers: no servo to tension")
    return out


def model_of(spec: ServoSpec, registry: TableRegistry | None = None) -> ServoModel | None:
    """The control table's model a servo's config names (None: the config names none)."""
    if spec.model is None:
        return None
    return (registry or default_registry()).model(spec.model)


def has_current_control(model: ServoModel) -> bool:
    return (model.supports(OperatingMode.CURRENT_POSITION) and model.table.has(Reg.GOAL_CURRENT)
            and model.info.current_unit_ma is not None)


def check_current_control(specs: Sequence[ServoSpec], models: dict[int, ServoModel]) -> None:
    """UserError, one line, if a chosen servo's model cannot hold at a limited current."""
    from controller.bus.serialbus import format_ids

    without = [s for s in specs if s.id in models and not has_current_control(models[s.id])]
    if not without:
        return
    by_model: dict[str, list[ServoSpec]] = {}
    for s in without:
        by_model.setdefault(models[s.id].name, []).append(s)
    def servos(group: list[ServoSpec]) -> str:
        if len(group) > 3:
            return format_ids([s.id for s in group])
        return ", ".join(f"{s.id} ({s.channel})" for s in group)

    which = "; ".join(f"servo {servos(group)} is {name}" for name, group in by_model.items())
    fix = ("tension the other fingers (--fingers)" if len(without) < len(specs)
           else "tighten its tendons with the servos limp (handctl torque off)")
    raise UserError(f"tension: {which}, which has no current-based position mode (no goal current in its control "
                    f"table), so it cannot hold at a low current while a tendon is tightened; {fix}")


def current_bound(spec: ServoSpec, model: ServoModel, safety: SafetyConfig) -> float:
    """The highest tension current for a servo: its model's stall current times its load threshold."""
    stall = model.info.stall_current_ma
    if stall is None:
        raise UserError(f"tension: servo {spec.id}: {model.name} has no stall current in its control table")
    return stall * safety.threshold_of(spec.id)


def check_current(current_ma: float, specs: Sequence[ServoSpec], models: dict[int, ServoModel],
                  safety: SafetyConfig) -> None:
    """``--current`` within MIN_CURRENT_MA and every chosen servo's ``current_bound``; UserError else."""
    if not math.isfinite(current_ma) or current_ma < MIN_CURRENT_MA:
        raise UserError(f"--current must be at least {MIN_CURRENT_MA:g} mA, got {current_ma:g}")
    for s in specs:
        if s.id not in models:
            continue
        top = current_bound(s, models[s.id], safety)
        if current_ma > top:
            raise UserError(f"--current {current_ma:g} mA is above servo {s.id}'s bound, {top:.0f} mA "
                            f"({models[s.id].name}: stall current {models[s.id].info.stall_current_ma:g} mA × "
                            f"safety.load_threshold {safety.threshold_of(s.id):g})")


def hold_goals(mapping: TendonMapping, present: dict[int, int]) -> dict[int, int]:
    """Each servo's present position, clamped to its calibrated range; UserError for one further out
    than CLAMP_MARGIN of its span (holding it there is outside its limits, moving it is no tension)."""
    limits = mapping.limits()
    goals, far = {}, []
    for sid, pos in present.items():
        lo, hi = limits[sid]
        goal = min(max(pos, lo), hi)
        if abs(goal - pos) > CLAMP_MARGIN * (hi - lo):
            far.append(f"servo {sid} at {pos} (calibrated {lo}..{hi})")
        goals[sid] = goal
    if far:
        raise UserError(f"tension: {'; '.join(far)}: outside its calibrated range, so it cannot hold where it is; "
                        f"turn it into range by hand with the servo limp, or re-calibrate (handctl calibrate)")
    return goals


def _clamp(ticks: int, limits: tuple[int, int]) -> int:
    return min(max(ticks, limits[0]), limits[1])


class Tensioner:
    """One hold on an open bus (module docstring): ``start``, ``rows`` while it lasts, ``finish``."""

    def __init__(self, bus: Bus, mapping: TendonMapping, specs: Sequence[ServoSpec], current_ma: float,
                 safety: SafetyConfig, read_attempts: int = 3) -> None:
        self.bus = bus
        self.mapping = mapping
        self.specs = list(specs)
        self.ids = [s.id for s in self.specs]
        self.channels = {s.id: s.channel for s in self.specs}
        self.current_ma = current_ma
        self.safety = safety
        self.read_attempts = read_attempts
        self.goals: dict[int, int] = {}
        self.started = False
        self.restored: list[str] = []    # the hygiene lines of the end (registers that still differed)

    # -- start ---------------------------------------------------------------------------------------
    def models(self) -> dict[int, ServoModel]:
        return {sid: self.bus.models[sid] for sid in self.ids} if hasattr(self.bus, "models") else {}

    def check(self) -> None:
        """What only the servos can tell: their models (as they answer) and Current Limits."""
        models = self.models()
        check_current_control(self.specs, models)
        check_current(self.current_ma, self.specs, models, self.safety)
        for s in self.specs:
            model = models.get(s.id)
            if model is None or not model.table.has(Reg.CURRENT_LIMIT):
                continue
            limit = self._limit_ma(s.id)
            if self.current_ma > limit:
                raise UserError(f"--current {self.current_ma:g} mA is above servo {s.id}'s Current Limit, {limit:.0f} "
                                f"mA (its EEPROM); give at most that")

    def start(self) -> dict[int, int]:
        """Torque off, current-based position mode at the tension current, hold where each servo is."""
        self.check()
        present = {sid: st.position for sid, st in self._read([StateField.POSITION]).items()}
        goals = hold_goals(self.mapping, present)
        with critical():     # the switch is whole or not begun; ``finish`` undoes it either way
            self.started = True
            self.bus.set_torque(self.ids, False)
            self.bus.set_operating_mode(self.ids, OperatingMode.CURRENT_POSITION)
            set_current = getattr(self.bus, "set_goal_current", None)
            if set_current is not None:
                set_current({sid: self.current_ma for sid in self.ids})
            self.bus.set_goal_limits(self.mapping.limits())
            self.bus.write_goals(goals)
            self.bus.set_torque(self.ids, True)
            self.bus.write_goals(goals)
        self.goals = goals
        return goals

    def pull(self, degrees: float, sleep: Callable[[float], None], ended: Callable[[], object | None],
             clock: Callable[[], float]) -> dict[int, int]:
        """Turn every servo ``degrees`` in its reel-in sense, then hold where they settle (module
        docstring); stops early (holding where they are) when ``ended()`` says so."""
        from controller.config.servos import Transmission

        if not 0.0 < degrees <= MAX_PULL_DEG:
            raise UserError(f"--pull must be within 0..{MAX_PULL_DEG:g} degrees, got {degrees:g}")
        limits = self.mapping.limits()
        start = dict(self.goals)
        reach = {}
        for s in self.specs:
            sign = s.direction if s.transmission is Transmission.TENDON else 1
            reach[s.id] = sign * degrees * s.ticks_per_rev / 360.0
        steps = max(1, math.ceil(degrees / (PULL_SPEED_DPS * PULL_STEP_S)))
        for k in range(1, steps + 1):
            goals = {sid: _clamp(round(start[sid] + reach[sid] * k / steps), limits[sid]) for sid in self.ids}
            self.bus.write_goals(goals)
            self.goals = goals
            if ended() is not None:
                break
            sleep(PULL_STEP_S)
        return self.settle(sleep, ended, clock)

    def settle(self, sleep: Callable[[float], None], ended: Callable[[], object | None],
               clock: Callable[[], float]) -> dict[int, int]:
        """Wait until no servo moves (or SETTLE_TIMEOUT_S), then hold each where it is (clamped)."""
        deadline = clock() + SETTLE_TIMEOUT_S
        still_since = None
        before = self._positions()
        while clock() < deadline and ended() is None:
            sleep(PULL_STEP_S)
            now = self._positions()
            if max(abs(now[sid] - before[sid]) for sid in self.ids) <= SETTLE_TICKS:
                still_since = clock() if still_since is None else still_since
                if clock() - still_since >= SETTLE_HOLD_S:
                    break
            else:
                still_since = None
            before = now
        limits = self.mapping.limits()
        goals = {sid: _clamp(pos, limits[sid]) for sid, pos in self._positions().items()}
        self.bus.write_goals(goals)
        self.goals = goals
        return goals

    def _positions(self) -> dict[int, int]:
        return {sid: st.position for sid, st in self._read([StateField.POSITION]).items()}

    # -- while it holds ------------------------------------------------------------------------------
    def rows(self) -> list[Row]:
        """One read: each servo's live line."""
        states = self._read(READ_FIELDS)
        return [Row(sid, self.channels[sid], states[sid].position, self.goals.get(sid, states[sid].position),
                    states[sid].current_ma, self.current_ma, states[sid].temperature_c) for sid in self.ids]

    def too_hot(self, rows: Sequence[Row]) -> str | None:
        """The line for a servo over ``safety.max_temperature_c``, or None."""
        top = self.safety.max_temperature_c
        hot = [r for r in rows if r.temperature_c is not None and r.temperature_c > top]
        if not hot:
            return None
        return ", ".join(f"servo {r.servo_id} at {r.temperature_c:g} °C" for r in hot) + \
            f" (over safety.max_temperature_c {top:g} °C)"

    # -- the end -------------------------------------------------------------------------------------
    def finish(self, write_eeprom: bool = True) -> list[str]:
        """Limp, play's mode, goal current at the Current Limit; then every register play expects,
        checked (``check_servo_modes``). Returns its lines. Raises the bus's error if it could not."""
        from controller.play.frame import play_modes
        from controller.play.hygiene import check_servo_modes

        if not self.started:
            return []
        with critical():
            self.bus.set_torque(self.ids, False)
            # the mode play runs each servo in: extended position keeps a 1:1 servo's turn (a switch
            # to position mode would restart its count within one turn: controller/play/frame.py)
            modes = play_modes(self.specs, self.bus)
            for mode in sorted({modes.get(sid, OperatingMode.POSITION) for sid in self.ids}, key=lambda m: m.value):
                self.bus.set_operating_mode([sid for sid in self.ids if modes.get(sid, OperatingMode.POSITION) is mode],
                                            mode)
            write = getattr(self.bus, "write_setting", None)
            read = getattr(self.bus, "read_register", None)
            if write is not None and read is not None:
                for sid in self.ids:
                    table = self.bus.models[sid].table          # type: ignore[attr-defined]
                    if table.has(Reg.GOAL_CURRENT) and table.has(Reg.CURRENT_LIMIT):
                        write(sid, Reg.GOAL_CURRENT, int(read(sid, Reg.CURRENT_LIMIT)))
            self.restored = [f.text for f in check_servo_modes(self.bus, self.ids, write_eeprom, modes=modes)]
            self.started = False
        return self.restored

    def finish_each(self) -> None:
        """After a failed ``finish``: each servo on its own, so one off the bus leaves the others limp."""
        from controller.play.frame import play_modes

        modes = play_modes(self.specs, self.bus)
        for sid in self.ids:
            try:
                self.bus.set_torque([sid], False)
                self.bus.set_operating_mode([sid], modes.get(sid, OperatingMode.POSITION))
            except PortVanished:
                return
            except BusError:
                continue

    # -- bus helpers ---------------------------------------------------------------------------------
    def _limit_ma(self, sid: int) -> float:
        model = self.bus.models[sid]          # type: ignore[attr-defined]
        raw = self.bus.read_register(sid, Reg.CURRENT_LIMIT)   # type: ignore[attr-defined]
        return float(raw) * (model.info.current_unit_ma or 1.0)

    def _read(self, fields: Sequence[StateField] | frozenset[StateField]) -> dict:
        for attempt in range(self.read_attempts):
            try:
                return self.bus.read_states(self.ids, fields=fields)
            except PortVanished:
                raise
            except BusError:
                if attempt + 1 == self.read_attempts:
                    raise
        raise AssertionError("unreachable")


def hold(tensioner: Tensioner, show: Callable[[list[Row]], None], ended: Callable[[], Ending | None],
         sleep: Callable[[float], None], refresh_s: float = 0.1) -> tuple[Ending, str | None]:
    """Read and show the live lines every ``refresh_s`` until ``ended()`` says why (or a servo runs
    hot: ``Ending.HOT`` and its line). The caller finishes the tensioner."""
    while True:
        rows = tensioner.rows()
        show(rows)
        hot = tensioner.too_hot(rows)
        if hot is not None:
            return Ending.HOT, hot
        why = ended()
        if why is not None:
            return why, None
        sleep(refresh_s)
        why = ended()
        if why is not None:
            return why, None
