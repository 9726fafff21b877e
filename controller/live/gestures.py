"""The gestures a served hand plays on ``cmd/play``: library names only, never a path.

A peer names a gesture (``three``, ``asl/b``); the server looks it up in the directory its operator
named with ``serve --gestures DIR`` first, then in the project's gesture library. The file found
must lie inside that directory once every symbolic link is followed, so no name reaches a file
elsewhere. Whatever goes wrong (no such name, an ambiguous name, a file that does not parse), the
peer learns only ``unknown gesture 'NAME'``; the reason is for the server's own log.
"""
from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from controller.live.wire import GESTURE_RE
from controller.motion.library import default_library, library_names

RESCAN_S = 2.0       # a directory's names are listed again at most this often


class UnknownGesture(LookupError):
    """A name that is no served gesture: ``str()`` is what the peer sees, ``detail`` the server's log."""

    def __init__(self, name: str, detail: str = "") -> None:
        super().__init__(f"unknown gesture {name!r}")
        self.name = name
        self.detail = detail


class ServedGestures:
    """Name → gesture file, within the directories given (in order) and the project's library."""

    def __init__(self, dirs: Sequence[str | os.PathLike[str]] = (), library: bool = True) -> None:
        roots = [Path(d) for d in dirs] + ([Path(default_library())] if library else [])
        self.dirs = tuple(r.resolve() for r in roots if r.is_dir())
        self._lock = threading.Lock()
        self._names: dict[Path, tuple[float, dict[str, list[str]]]] = {}

    def resolve(self, name: str) -> Path:
        """The file ``name`` means; ``UnknownGesture`` if none (or it would leave its directory)."""
        if not isinstance(name, str) or not GESTURE_RE.match(name):
            raise UnknownGesture(str(name)[:64], "not a library name")
        for root in self.dirs:
            paths = self._names_in(root).get(name)
            if not paths:
                continue
            if len(paths) > 1:
                raise UnknownGesture(name, f"ambiguous in {root}: {', '.join(sorted(paths))}")
            real = Path(os.path.realpath(paths[0]))
            if not real.is_relative_to(root) or not real.is_file():
                raise UnknownGesture(name, f"{paths[0]} leads outside {root}")
            return real
        raise UnknownGesture(name, "no such file in " + ", ".join(str(d) for d in self.dirs))

    def names(self) -> list[str]:
        """Every name some directory answers to (what ``info`` lists)."""
        out: set[str] = set()
        for root in self.dirs:
            out.update(self._names_in(root))
        return sorted(out)

    def _names_in(self, root: Path) -> dict[str, list[str]]:
        now = time.monotonic()
        with self._lock:
            cached = self._names.get(root)
            if cached is not None and now - cached[0] < RESCAN_S:
                return cached[1]
        names = library_names(str(root))
        with self._lock:
            self._names[root] = (now, names)
        return names
