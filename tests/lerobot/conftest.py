"""The LeRobot tests run LeRobot's own code (its factories, its CLI scripts) against handctl's
plugins on the built-in emulator. They need LeRobot, which the main venv does not have:
``.ci/steps/lerobot.sh`` builds ``.venv-lerobot`` and runs them there (docs/lerobot.md). Elsewhere
every test here is skipped with that reason; with ``HANDCTL_REQUIRE_LEROBOT=1`` (the CI step) a
missing LeRobot is an error instead.

LeRobot and the Hugging Face libraries keep calibrations, datasets and caches under their home
directories: those point into one temporary directory for the session, and the hub is off.
"""
from __future__ import annotations

import atexit
import importlib.util
import os
import shutil
import tempfile

if importlib.util.find_spec("lerobot") is not None:
    _HOME = tempfile.mkdtemp(prefix="handctl-lerobot-")
    atexit.register(shutil.rmtree, _HOME, ignore_errors=True)
    for _name, _sub in (("HF_HOME", "hf"), ("HF_LEROBOT_HOME", "lerobot")):
        os.environ[_name] = os.path.join(_HOME, _sub)
    os.environ["HF_HUB_OFFLINE"] = "1"
elif os.environ.get("HANDCTL_REQUIRE_LEROBOT") == "1":
    raise RuntimeError("HANDCTL_REQUIRE_LEROBOT=1 but LeRobot is not installed in this venv (.ci/steps/lerobot.sh)")
