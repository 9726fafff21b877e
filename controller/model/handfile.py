"""Where the default hand config is, for commands whose ``--hand`` was not given.

The default hand ships as ``configs/hand.yaml`` at the project root. It is found next to the
installed package (an editable install or a clone: ``<root>/controller`` → ``<root>/configs``), or
else under the current directory, so the commands work from anywhere in a checkout and from the repo
root of a plain install.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from controller.errors import UserError

if TYPE_CHECKING:
    from controller.model.hand import HandModel

DEFAULT_HAND_RELATIVE = os.path.join("configs", "hand.yaml")


def default_hand_path() -> str:
    """Path of the default hand config; ``UserError`` if there is none to be found."""
    from controller.model.hand import default_hand_path as next_to_package
    candidates = [Path(next_to_package()), Path.cwd() / DEFAULT_HAND_RELATIVE]
    for path in candidates:
        if path.is_file():
            return str(path)
    raise UserError(f"no default hand config ({DEFAULT_HAND_RELATIVE} not found next to the package or in the "
                    f"current directory); pass --hand FILE")


def load_hand_arg(path: str | None) -> HandModel:
    """Load the hand a command was given (``--hand``), or the default one."""
    from controller.model.hand import load_hand
    return load_hand(path if path else default_hand_path())
