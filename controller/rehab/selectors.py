"""Per-joint maps written with joint selectors: ``index.pip``, ``index.*``, ``*.pip``, ``*``.

Profiles and scripts give per-joint values (allowed ROM, max speed, load thresholds). Writing all 15
joints is tedious and error-prone, so a key may select several joints; the most specific key wins:
``*`` < ``*.pip`` < ``index.*`` < ``index.pip``. Two different keys of the same specificity never
select the same joint (and YAML refuses duplicate keys), so the order of the lines does not matter.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from controller.formats.fields import Fields, Key
from controller.names import CHANNELS, FINGERS, joints_of

T = TypeVar("T")

ALL_JOINTS = sorted({j for f in FINGERS for j in joints_of(f)})


@dataclass(frozen=True)
class Selected(Generic[T]):
    """A value for one channel and where it was written."""

    value: T
    key: str
    line: int | None


def select(key: str) -> tuple[int, tuple[str, ...]] | None:
    """(specificity, channels) of a selector key, or None if the key is not a selector."""
    if key == "*":
        return 0, CHANNELS
    if key.count(".") != 1:
        return None
    finger, joint = key.split(".")
    if finger == "*":
        if joint not in ALL_JOINTS:
            return None
        return 1, tuple(c for c in CHANNELS if c.split(".")[1] == joint)
    if finger not in FINGERS:
        return None
    if joint == "*":
        return 2, tuple(f"{finger}.{j}" for j in joints_of(finger))
    if joint not in joints_of(finger):
        return None
    return 3, (key,)


def selector_help(key: str) -> str:
    """Why ``key`` is not a selector, and what is expected."""
    if key.count(".") == 1:
        finger, joint = key.split(".")
        if finger in FINGERS and joint not in joints_of(finger) and joint != "*":
            return (f"{finger} has no joint {joint!r} ({finger} joints: {', '.join(joints_of(finger))})")
        if finger not in FINGERS and finger != "*":
            return f"unknown finger {finger!r} (fingers: {', '.join(FINGERS)})"
        if finger == "*" and joint not in ALL_JOINTS:
            return f"unknown joint {joint!r} (joints: {', '.join(ALL_JOINTS)})"
    return (f"unknown joint selector {key!r}; expected FINGER.JOINT (index.pip), FINGER.* (index.*), "
            f"*.JOINT (*.pip) or *")


def read_joint_map(fields: Fields, parse: Callable[[Fields, str], T],
                   skip: tuple[Key, ...] = ()) -> dict[str, Selected[T]]:
    """Resolve every selector key of ``fields`` (except ``skip``) into one value per channel it selects."""
    chosen: dict[str, tuple[int, Selected[T]]] = {}
    for key in fields.data:
        if key in skip:
            continue
        if not isinstance(key, str):
            raise fields.error(f"{key!r} is not a joint selector; expected FINGER.JOINT (index.pip), "
                               f"FINGER.* , *.JOINT or *", key)
        found = select(key)
        if found is None:
            raise fields.error(selector_help(key), key)
        rank, channels = found
        value = parse(fields, key)
        entry = Selected(value, key, fields.line(key))
        for channel in channels:
            old = chosen.get(channel)
            if old is None or old[0] < rank:
                chosen[channel] = (rank, entry)
    return {channel: entry for channel, (_, entry) in chosen.items()}
