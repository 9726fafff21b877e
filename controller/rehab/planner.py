"""Turn a session script + profile + hand into a plan: a timeline of reps, each a list of steps.

Steps are ``Move`` (a coordinated move to a posture under per-joint speed caps), ``Hold`` (stay; a
hold at an end position or a rest between sets) and ``Play`` (a gesture block's motion). Every
posture in the plan is already limited (effective ROM, the hand's constraints), and every speed is
already capped, so the executor only follows it. The planner also says what it changed
(``Plan.notices``): a script that asks for more than the profile allows is reported, not obeyed.

Warm-up: the first ``cycles`` reps of a block run at a ROM fraction growing from ``start`` to 1,
around the middle of the range (both ends move inwards, as CPM devices do). Progression: set k runs
at ``rom_start + k·rom_step`` of the way from the start posture to the target, and at
``speed + k·step`` (or ``speed·factor^k``). A session timer cuts the plan at the last rep that fits.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from controller.errors import UserError
from controller.names import CHANNELS, joints_of
from controller.rehab.limits import EffectiveLimits, HandView, Limiter, intersect
from controller.rehab.poses import Posture
from controller.rehab.profile import Profile
from controller.rehab.script import MAX_PLAN_REPS, Block, SessionScript
from controller.rehab.trajectory import move_duration

MOVING_DEG = 0.5           # a joint whose planned travel exceeds this is "exercised" by the rep
NOTICE_TOL_DEG = 0.05


class Notice(UserError):
    """Something the plan will do differently from what the script says (not an error)."""

    severity = "note"


@dataclass(frozen=True)
class Move:
    target: Posture
    caps_dps: tuple[float, ...]
    flexion: bool                  # reverse-on-load is armed during flexion moves
    retreat: Posture               # where a reversal retreats to (this excursion's start)
    label: str


@dataclass(frozen=True)
class Hold:
    seconds: float
    label: str
    rest: bool = False             # a rest between sets (not time under motion)
    retreat: Posture | None = None # a hold in flexion: reverse-on-load is armed, retreating here


@dataclass(frozen=True)
class Play:
    """Play a gesture block's motion once; ``frames(t)`` gives limited joint angles at play time t."""

    duration_s: float
    frames: Callable[[float], list[float]]
    caps_dps: tuple[float, ...]
    retreat: Posture
    label: str


Step = Move | Hold | Play
RepParts = tuple[list[Step], float, float, dict[str, tuple[float, float]]]   # steps, ROM fraction, speed, span


@dataclass(frozen=True)
class Rep:
    index: int                     # 0-based position in the plan
    block: int                     # 0-based block index
    block_name: str
    set: int                       # 1-based
    rep: int                       # 1-based within the set
    rom_fraction: float            # progression × warm-up fraction of the block's ROM
    speed_dps: float               # the block's speed for this set (before per-joint caps); gestures: time scale
    steps: tuple[Step, ...]
    joints: tuple[str, ...]        # channels this rep moves
    targets_deg: dict[str, tuple[float, float]]   # planned [min, max] per exercised joint
    planned_s: float


@dataclass
class BlockPlan:
    index: int
    name: str
    kind: str
    sets: int
    reps_per_set: list[int]        # planned reps per set (after the timer)
    limits: EffectiveLimits
    cut_by_timer: int = 0          # reps the script asks for that the timer leaves out


@dataclass
class Plan:
    script: SessionScript
    profile: Profile | None
    hand: HandView
    speed_factor: float
    reps: list[Rep]
    blocks: list[BlockPlan]
    notices: list[Notice] = field(default_factory=list)
    rest_posture: Posture = ()

    @property
    def planned_s(self) -> float:
        return sum(r.planned_s for r in self.reps)

    def remaining_s(self, from_rep: int) -> float:
        return sum(r.planned_s for r in self.reps[from_rep:])


@dataclass
class _Excursion:
    start: Posture
    target: Posture
    label: str


def _blend(a: Sequence[float], b: Sequence[float], f: float) -> Posture:
    return tuple(x + (y - x) * f for x, y in zip(a, b, strict=False))


def _excursions(block: Block, rom_f: float, warm_f: float,
                clamp: Callable[[Sequence[float]], list[float]] | None = None) -> list[_Excursion]:
    """Excursions of one rep of an exercise block at the given ROM fractions.

    With ``clamp`` (the effective-limits box) the fractions apply to the *allowed* range, so a warm-up
    starts inside the range the patient may use; without it, they are what the script asks for.
    """
    out: list[_Excursion] = []
    box = clamp or (lambda p: list(p))
    start = tuple(box(block.start))
    if block.kind == "isolation":
        target = block.targets[0]
        raw = []
        for finger in block.fingers:
            names = {f"{finger}.{j}" for j in joints_of(finger)}
            raw.append((tuple(target[i] if c in names else block.start[i] for i, c in enumerate(CHANNELS)),
                        f"flex {finger}"))
    else:
        raw = [(t, f"to {n}") for t, n in zip(block.targets, block.target_names, strict=False)]
    for target, label in raw:
        far = _blend(start, box(target), rom_f)
        mid = _blend(start, far, 0.5)
        out.append(_Excursion(_blend(mid, start, warm_f), _blend(mid, far, warm_f), label))
    return out


@dataclass
class _Timeline:
    """The plan so far, as the blocks are planned in order."""

    reps: list[Rep] = field(default_factory=list)
    total: float = 0.0                 # planned seconds
    current: Posture | None = None     # where the last planned rep ends
    timer_hit: bool = False            # the session timer cut the plan


@dataclass
class _BlockTally:
    """What one block's planning adds up across its sets."""

    k: int = 0                         # reps planned in the block (warm-up counts them)
    block_time: float = 0.0            # planned seconds of the block
    asked_dps: float = 0.0             # the fastest speed a rep asked for
    exercised: set[str] = field(default_factory=set)


def warmup_fraction(block: Block, k: int) -> float:
    """ROM fraction of the block's 0-based rep ``k`` during warm-up (1.0 after it)."""
    w = block.warmup
    if w is None or k >= w.cycles:
        return 1.0
    return w.start + (1.0 - w.start) * k / w.cycles


class Planner:
    def __init__(self, script: SessionScript, profile: Profile | None, hand: HandView,
                 speed_factor: float = 1.0,
                 gesture_loader: Callable[[Block, EffectiveLimits, Limiter, str, float], GesturePlan] | None = None) -> None:
        if not speed_factor > 0:
            raise UserError(f"--speed must be > 0, got {speed_factor:g}")
        self.script = script
        self.profile = profile
        self.hand = hand
        self.factor = speed_factor
        self.gesture_loader = gesture_loader
        self.notices: list[Notice] = []

    # -- limits and notices -------------------------------------------------------------------
    def _limits(self, block: Block) -> EffectiveLimits:
        try:
            return intersect(self.hand, self.profile, self.script.rom, block.rom, block.name)
        except UserError as err:
            if err.file is None:
                err.file, err.line = self.script.source, block.line
            raise

    def _note(self, block: Block, key: str, message: str) -> None:
        line = block.key_lines.get(key) or self.script.key_lines.get(key) or block.line
        self.notices.append(Notice(message, self.script.source, line))

    def _rom_notices(self, block: Block, limits: EffectiveLimits, limiter: Limiter) -> None:
        asked = [block.start, *[e.target for e in _excursions(block, 1.0, 1.0)]]
        key = "to" if block.kind in ("cycle", "isolation") else "poses"
        for side in ("hi", "lo"):
            groups: dict[tuple[float, str], list[tuple[str, float]]] = {}
            for i, channel in enumerate(CHANNELS):
                want = max(p[i] for p in asked) if side == "hi" else min(p[i] for p in asked)
                bound = limits.hi[i] if side == "hi" else limits.lo[i]
                beyond = want > bound + NOTICE_TOL_DEG if side == "hi" else want < bound - NOTICE_TOL_DEG
                if beyond:
                    origin = (limits.hi_from if side == "hi" else limits.lo_from)[i]
                    groups.setdefault((bound, origin.says()), []).append((channel, want))
            word = "up to" if side == "hi" else "down to"
            for (bound, who), items in groups.items():
                wants = {w for _, w in items}
                if len(wants) == 1:
                    asks = f"{', '.join(c for c, _ in items)} {word} {items[0][1]:g}°"
                else:
                    asks = ", ".join(f"{c} {word} {w:g}°" for c, w in items)
                them = "it" if len(items) == 1 else "they"
                self._note(block, key, f"block {block.name!r} asks {asks} but {who} allows {bound:g}°; "
                           f"{them} will be limited to {bound:g}°")
        # The hand's coupling constraints, applied after the box, can change postures further.
        for exc in _excursions(block, 1.0, 1.0):
            boxed = limits.clamp(exc.target)
            final, active = limiter(boxed)
            changed = [(CHANNELS[i], boxed[i], final[i]) for i in range(len(CHANNELS))
                       if abs(final[i] - boxed[i]) > NOTICE_TOL_DEG]
            if changed and active:
                what = ", ".join(f"{c} {a:g}°→{b:.1f}°" for c, a, b in changed)
                self._note(block, key, f"block {block.name!r} {exc.label}: the hand's constraints "
                           f"({', '.join(active)}) change {what}")

    def _speed_notices(self, block: Block, limits: EffectiveLimits, joints: set[str], asked_dps: float) -> None:
        groups: dict[tuple[float, str], list[str]] = {}
        for i, channel in enumerate(CHANNELS):
            if channel in joints and asked_dps > limits.max_speed_dps[i] + 1e-9:
                groups.setdefault((limits.max_speed_dps[i], limits.speed_from[i].says()), []).append(channel)
        for (cap, who), channels in groups.items():
            scaled = f" (x{self.factor:g} from --speed)" if self.factor != 1.0 else ""
            which = "every joint it moves" if set(channels) == joints else ", ".join(channels)
            self._note(block, "speed", f"block {block.name!r} asks {asked_dps:g}°/s{scaled} but {who} allows "
                       f"{cap:g}°/s for {which}; it will move at {cap:g}°/s")

    def _threshold_notices(self) -> None:
        """A reversal threshold at or above the hand's own safety back-off never gets to act."""
        if self.profile is None or not self.hand.safety_load:
            return
        late = []
        for sid, channel in sorted(self.hand.servo_channels.items()):
            mine = self.profile.reversal.threshold_for(sid, channel)
            safety = self.hand.safety_load.get(sid)
            if mine is not None and safety is not None and mine >= safety:
                late.append((channel, mine, safety))
        if late:
            who = ", ".join(c for c, _, _ in late)
            _, mine, safety = late[0]
            self.notices.append(Notice(f"profile {self.profile.name}'s load-reversal threshold {mine:g} for {who} is "
                                       f"not below the hand's safety back-off ({safety:g}); the safety layer acts "
                                       f"first and the session cannot reverse", self.profile.source,
                                       self.profile.reversal.default.line if self.profile.reversal.default else None))

    # -- reps ---------------------------------------------------------------------------------
    def _exercise_rep(self, block: Block, limits: EffectiveLimits, limiter: Limiter, set_i: int, k: int,
                      first_in_set: bool) -> RepParts:
        rom_f = block.progression.rom_fraction(set_i)
        warm_f = warmup_fraction(block, k)
        base = block.speed.resolve(self._default_dps())
        speed = block.progression.speed(base, set_i) * self.factor
        caps = tuple(min(speed, cap) for cap in limits.max_speed_dps)
        hold_f = block.holds.flexed / self.factor
        hold_e = block.holds.extended / self.factor
        steps: list[Step] = []
        if first_in_set and set_i > 0 and block.rest_s > 0:
            steps.append(Hold(block.rest_s / self.factor, f"rest before set {set_i + 1}", rest=True))
        span: dict[str, tuple[float, float]] = {}
        for exc in _excursions(block, rom_f, warm_f, limits.clamp):
            a = limiter.posture(exc.start)
            b = limiter.posture(exc.target)
            steps.append(Move(a, caps, False, a, "to start"))
            steps.append(Move(b, caps, True, a, exc.label))
            if hold_f > 0:
                steps.append(Hold(hold_f, f"hold {exc.label.removeprefix('to ')}", retreat=a))
            steps.append(Move(a, caps, False, a, "back"))
            if hold_e > 0:
                steps.append(Hold(hold_e, "hold start"))
            for i, channel in enumerate(CHANNELS):
                if abs(b[i] - a[i]) > MOVING_DEG:
                    lo, hi = span.get(channel, (min(a[i], b[i]), max(a[i], b[i])))
                    span[channel] = (min(lo, a[i], b[i]), max(hi, a[i], b[i]))
        return steps, rom_f * warm_f, speed, span

    def _default_dps(self) -> float:
        from controller.rehab.script import DEFAULT_SPEED

        return DEFAULT_SPEED.dps or 30.0

    def _check_continuous(self, block: Block, duration: float, planned: int, total: float, block_time: float) -> None:
        """Refuse, before planning it, a continuous block that would fill its time with more reps than
        a session may hold (a timer of days, reps of no time)."""
        lefts = [t / self.factor - used for t, used in ((self.script.timer_s, total), (block.duration_s, block_time))
                 if t is not None]
        left = min(lefts) if lefts else 0.0
        if duration <= 0.0 or planned + left / duration > MAX_PLAN_REPS:
            more = "ever more" if duration <= 0.0 else f"about {left / duration:.0f} more"
            raise UserError(f"block {block.name!r} would cycle {more} reps of {duration:.3g} s to fill {left:.0f} s; "
                            f"a session has at most {MAX_PLAN_REPS} reps (shorten the timer or the block's "
                            f"duration, or slow the reps down)", self.script.source, block.line)

    def plan(self) -> Plan:
        line = _Timeline()
        blocks: list[BlockPlan] = []
        for block in self.script.blocks:
            blocks.append(self._plan_block(block, line))
            if line.timer_hit:
                blocks += [self._left_out(rest) for rest in self.script.blocks[block.index + 1:]]
                break
        if line.timer_hit:
            cut = sum(b.cut_by_timer for b in blocks)
            if cut:
                self.notices.append(Notice(f"the session timer ({self.script.timer_s:g} s) leaves out {cut} of the "
                                           f"reps the script asks for", self.script.source, None))
        if not line.reps:
            raise UserError("the plan has no reps (the timer is shorter than the first rep?)", self.script.source)
        self._threshold_notices()
        session_limits = intersect(self.hand, self.profile, self.script.rom)
        rest_posture = Limiter(session_limits, self.hand.constrain).posture(self.script.poses["straight"].angles)
        return Plan(self.script, self.profile, self.hand, self.factor, line.reps, blocks, self.notices, rest_posture)

    def _plan_block(self, block: Block, line: _Timeline) -> BlockPlan:
        """Plan a block's sets onto the timeline, up to the timer; its notices go to ``self.notices``."""
        limits = self._limits(block)
        limiter = Limiter(limits, self.hand.constrain)
        gesture = self._load_gesture(block, limits, limiter) if block.kind == "gesture" else None
        if gesture is None:
            self._rom_notices(block, limits, limiter)

        def make(set_i: int, k: int, first_in_set: bool) -> RepParts:
            if gesture is not None:
                return gesture.rep(set_i, k, first_in_set, self.factor)
            return self._exercise_rep(block, limits, limiter, set_i, k, first_in_set)

        bp = BlockPlan(block.index, block.name, block.kind, block.sets, [], limits)
        tally = _BlockTally()
        for set_i in range(block.sets):
            bp.reps_per_set.append(self._plan_set(block, set_i, make, line, tally))
            if line.timer_hit:
                break
        if block.reps is not None and line.timer_hit:
            bp.cut_by_timer = block.reps * block.sets - sum(bp.reps_per_set)
        if gesture is None:
            self._speed_notices(block, limits, tally.exercised, tally.asked_dps)
        return bp

    def _load_gesture(self, block: Block, limits: EffectiveLimits, limiter: Limiter) -> GesturePlan:
        if self.gesture_loader is None:
            raise UserError(f"block {block.name!r} plays a gesture, which needs the gesture modules "
                            f"(controller.motion.load)", self.script.source, block.line)
        gesture = self.gesture_loader(block, limits, limiter, self.script.source, self.factor)
        self.notices.extend(gesture.notices)
        return gesture

    def _plan_set(self, block: Block, set_i: int, make: Callable[[int, int, bool], RepParts], line: _Timeline,
                  tally: _BlockTally) -> int:
        """Append one set's reps to the timeline until the set, the block's duration or the timer ends;
        how many reps it got."""
        n = 0
        while block.reps is None or n < block.reps:
            steps, frac, speed, span = make(set_i, tally.k, n == 0)
            tally.asked_dps = max(tally.asked_dps, speed)
            if line.current is None:
                line.current = next(s for s in steps if isinstance(s, Move)).target
            duration, current_after = _simulate(steps, line.current)
            if block.reps is None:
                self._check_continuous(block, duration, len(line.reps), line.total, tally.block_time)
                if block.duration_s is not None and tally.block_time + duration > block.duration_s / self.factor:
                    break
            if self.script.timer_s is not None and line.total + duration > self.script.timer_s / self.factor:
                line.timer_hit = True
                break
            line.reps.append(Rep(len(line.reps), block.index, block.name, set_i + 1, n + 1, frac, speed,
                                 tuple(steps), tuple(c for c in CHANNELS if c in span), span, duration))
            tally.exercised.update(span)
            line.current = current_after
            line.total += duration
            tally.block_time += duration
            n += 1
            tally.k += 1
        return n

    def _left_out(self, block: Block) -> BlockPlan:
        """A block the timer leaves out entirely: no reps, all of them cut."""
        return BlockPlan(block.index, block.name, block.kind, block.sets, [0] * block.sets, self._limits(block),
                         (block.reps or 0) * block.sets)


@dataclass
class GesturePlan:
    """What a gesture block contributes: reps built from its motion, and notices."""

    rep: Callable[[int, int, bool, float], RepParts]
    notices: list[Notice]


def _simulate(steps: Sequence[Step], start: Posture) -> tuple[float, Posture]:
    """Planned duration of steps starting at ``start``, and the posture they end in."""
    t = 0.0
    here = start
    for step in steps:
        if isinstance(step, Move):
            t += move_duration(here, step.target, step.caps_dps)
            here = step.target
        elif isinstance(step, Hold):
            t += step.seconds
        else:
            t += step.duration_s
            here = tuple(step.frames(step.duration_s))
    return t, here


def plan_session(script: SessionScript, profile: Profile | None, hand: HandView, speed_factor: float = 1.0,
                 gesture_loader=None) -> Plan:
    return Planner(script, profile, hand, speed_factor, gesture_loader).plan()
