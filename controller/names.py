"""Names of fingers, joints and channels (docs/design.md §2; docs/hands.md).

CHANNELS is the default hand's 15 channels; a hand config lists its own (HandModel.channels) from
the vocabulary at the end of this module.

A channel is named ``<finger>.<joint>``; the same names are used in spectrum files, hand configs,
CSV columns (``<channel>.deg``, ``<channel>.u``), JSON, the API and code. The one other spelling is
MuJoCo's: names in an MJCF file have no dots, so ``index.mcp`` is ``index_mcp`` there (``mjcf_name``;
its tendon ``index_mcp_tendon``, actuator ``index_mcp_act``, sensors ``index_mcp_pos``,
``index_mcp_force``); ``channel_of_mjcf`` maps back (docs/design.md §2).
"""
from __future__ import annotations

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
LONG_FINGERS: tuple[str, ...] = ("index", "middle", "ring", "little")
FINGER_JOINTS: tuple[str, ...] = ("mcp", "pip", "dip")
THUMB_JOINTS: tuple[str, ...] = ("cmc", "mcp", "ip")


def joints_of(finger: str) -> tuple[str, ...]:
    """The three joints of a finger, proximal to distal."""
    if finger not in FINGERS:
        raise KeyError(finger)
    return THUMB_JOINTS if finger == "thumb" else FINGER_JOINTS


CHANNELS: tuple[str, ...] = tuple(f"{f}.{j}" for f in FINGERS for j in joints_of(f))
CHANNEL_INDEX: dict[str, int] = {name: i for i, name in enumerate(CHANNELS)}


def split_channel(name: str) -> tuple[str, str]:
    """``"index.pip"`` → ``("index", "pip")``; KeyError if not a modeled channel."""
    if name not in CHANNEL_INDEX:
        raise KeyError(name)
    finger, joint = name.split(".")
    return finger, joint


# -- every hand: the vocabulary hand configs draw their channels from (controller.model.hand) -------
PARTS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little", "wrist")
FINGER_JOINT_NAMES: tuple[str, ...] = ("cmc", "abd", "mcp", "pip", "dip", "ip")
WRIST_JOINT_NAMES: tuple[str, ...] = ("flex", "dev")


def is_channel_name(name: str) -> bool:
    """``<part>.<joint>`` from the vocabulary above (the hand decides which of them it has)."""
    part, _, joint = name.partition(".")
    if part == "wrist":
        return joint in WRIST_JOINT_NAMES
    return part in FINGERS and joint in FINGER_JOINT_NAMES


def known_channel_names() -> list[str]:
    """Every name ``is_channel_name`` accepts (for "did you mean" hints)."""
    return [f"{f}.{j}" for f in FINGERS for j in FINGER_JOINT_NAMES] + [f"wrist.{j}" for j in WRIST_JOINT_NAMES]


def mjcf_name(channel: str) -> str:
    """``index.mcp`` → ``index_mcp``: a channel's name in MJCF (no dots, MuJoCo Menagerie's style)."""
    return channel.replace(".", "_")


def channel_of_mjcf(name: str) -> str:
    """``index_mcp`` → ``index.mcp``, the inverse of ``mjcf_name``; KeyError for a name that is not
    a channel's (a body, a tendon's ``_tendon`` suffix, ...)."""
    part, sep, joint = name.partition("_")
    channel = f"{part}.{joint}"
    if not sep or not is_channel_name(channel):
        raise KeyError(name)
    return channel
