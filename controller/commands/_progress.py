"""Progress of long work (a video render, a capture from a video, a fit, an import), one way for every command.

On a terminal a tqdm bar (count, rate, time left when the total is known) on standard error; elsewhere
(a pipe, a log, a test) one line per stage when it is done (what, how many, how long), so that a log
says what ran without a bar's carriage returns. A stage that fails prints nothing of its own: the
error stays the one line. tqdm is a dependency of handctl; without it a terminal gets the lines too.
"""
from __future__ import annotations

import importlib
import os
import sys
import time
from collections.abc import Iterable, Iterator
from types import TracebackType
from typing import IO, Any, TypeVar

T = TypeVar("T")


def _on_terminal(stream: IO[str]) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty()) and os.environ.get("TERM") != "dumb"


class Stage:
    """One stage: ``with Stage("rendering frames", total=318, unit="frame") as s: ... s.update()``,
    or ``for x in s.wrap(items)``."""

    def __init__(self, what: str, total: int | None = None, unit: str = "it", stream: IO[str] | None = None) -> None:
        self.what, self.total, self.unit = what, total, unit
        self.stream = stream if stream is not None else sys.stderr
        self.bar: Any = None
        self.count = 0
        self.start = 0.0

    def __enter__(self) -> Stage:
        self.start = time.monotonic()
        if _on_terminal(self.stream):
            try:
                tqdm = importlib.import_module("tqdm").tqdm
            except ImportError:
                return self
            self.bar = tqdm(total=self.total, desc=f"handctl: {self.what}", unit=self.unit, file=self.stream,
                            leave=False, dynamic_ncols=True)
        return self

    def update(self, n: int = 1) -> None:
        self.count += n
        if self.bar is not None:
            self.bar.update(n)

    def wrap(self, items: Iterable[T]) -> Iterator[T]:
        for item in items:
            yield item
            self.update()

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None) -> None:
        if self.bar is not None:
            self.bar.close()
        elif kind is None:
            plural = "" if self.count == 1 else "s"
            print(f"handctl: {self.what}: {self.count} {self.unit}{plural} in {time.monotonic() - self.start:.1f} s",
                  file=self.stream, flush=True)
