"""The session-log events, one TypedDict per kind: what ``SessionLog`` writes and what the readers
(``report``, ``session --resume``) may rely on. The checks a read applies to a forged or edited log
(``log_schema``) are derived from these definitions, so the writer, the readers and the checks agree
on one shape. ``Annotated`` text is how a check names what it expected (and an int the exact
length of a list)."""
from __future__ import annotations

from enum import Enum
from typing import Annotated, TypedDict

Number = float | None   # finite, or null where a value was not measured
Range = Annotated[list[float], "[low, high] degrees", 2]   # the int: the list's exact length


class EventKind(Enum):
    SESSION_START = "session_start"
    SESSION_RESUME = "session_resume"
    REP_START = "rep_start"
    REP = "rep"
    TRACE = "trace"
    REVERSAL = "reversal"
    PAUSE = "pause"
    RESUME = "resume"
    SKIP = "skip"
    STOP = "stop"
    FAULT = "fault"
    SESSION_END = "session_end"


class _BlockKeys(TypedDict):
    index: int
    name: str
    kind: str
    sets: int
    reps_per_set: list[int]


class BlockInfo(_BlockKeys, total=False):
    """One block of the plan, as the session_start event lists it."""

    cut_by_timer: int             # reps the session timer left out of the block


class _Event(TypedDict, total=False):
    event: str
    wall: float                   # wall-clock seconds of the write


class SessionStart(_Event, total=False):
    """The first line of a log (``session_resume`` for each resumed run)."""

    format: str
    version: int
    started: str
    blocks: Annotated[list[BlockInfo], "a list of blocks {index, name, kind, sets, reps_per_set}"]
    planned_reps: int
    planned_s: float
    speed_factor: float
    timer_s: Number
    notices: list[str]
    servos: Annotated[dict[str, str], "a mapping of servo -> joint"]
    thresholds: Annotated[dict[str, Number], "a mapping of servo -> load"]
    script: str
    script_sha256: str
    script_name: str
    profile: str
    profile_sha256: str
    patient: str
    hand: str
    hand_sha256: str
    bus: str
    next_rep: int
    elapsed_s: float


class _Place(_Event, total=False):
    """Where in the plan an event happened (with ``rep_index``, optional or required by kind)."""

    block_name: str
    set: int
    rep: int
    session_s: float


class Where(_Place, total=False):
    rep_index: int


class _RepKey(TypedDict):
    rep_index: int


class RepStart(_Place, _RepKey, total=False):
    block: int


class Rep(_Place, _RepKey, total=False):
    """One rep, completed or cut short (``reason``)."""

    block: int
    completed: bool
    t_start: float
    t_end: float
    target_deg: Annotated[dict[str, Range], "a mapping of joint -> [low, high] degrees"]
    rom_deg: Annotated[dict[str, Range], "a mapping of joint -> [low, high] degrees"]
    peak_load: Annotated[dict[str, float], "a mapping of joint -> load"]
    reversals: int
    pauses: int
    faults: list[str]
    motion_s: float
    hold_s: float
    rest_s: float
    rom_fraction: float
    speed_dps: float
    time_scale: float
    reason: str


class Trace(_Event, total=False):
    """One second of a rep's joint angles and loads at 10 Hz."""

    rep_index: int
    block: int
    t: Annotated[list[float], "a list of numbers"]
    load: Annotated[dict[str, list[Number]], "a mapping of joint -> numbers"]
    deg: Annotated[dict[str, list[Number]], "a mapping of joint -> numbers"]


class Reversal(Where, total=False):
    """Reverse-on-load: a joint met more load than its threshold."""

    servo: int
    joint: str | None             # null: a servo with no channel in the plan
    angle_deg: Number
    commanded_deg: Number
    load: float
    threshold: float
    in_a_row: int


class Pause(Where, total=False):
    pass


class Resume(Where, total=False):
    paused_s: float


class Skip(Where, total=False):
    pass


class StopRequest(Where, total=False):
    pass


class Fault(Where, total=False):
    servo: int
    errors: list[str]


class _EndReason(TypedDict):
    reason: str


class SessionEnd(_Event, _EndReason, total=False):
    """The last line of a run: why it ended and where a resume starts."""

    reps_completed: int
    next_rep: int
    session_s: float
    detail: str


Event = SessionStart | RepStart | Rep | Trace | Reversal | Pause | Resume | Skip | StopRequest | Fault | SessionEnd

EVENT_TYPES: dict[EventKind, type] = {
    EventKind.SESSION_START: SessionStart, EventKind.SESSION_RESUME: SessionStart, EventKind.REP_START: RepStart,
    EventKind.REP: Rep, EventKind.TRACE: Trace, EventKind.REVERSAL: Reversal, EventKind.PAUSE: Pause,
    EventKind.RESUME: Resume, EventKind.SKIP: Skip, EventKind.STOP: StopRequest, EventKind.FAULT: Fault,
    EventKind.SESSION_END: SessionEnd,
}
