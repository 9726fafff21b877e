"""A streaming target source for the realtime loop: the newest frame's posture, held, then ramped to rest.

``StreamSource.target(t, feedback)`` is what the loop samples each tick (controller/play/loop.py's
``Source``): it takes the frames that arrived since the last call from its feed, runs each through
the ``Pipeline`` (every frame reaches the filter, in order) and returns the newest command. When no
usable frame has come for ``hold_s`` (no hand, low scores, a stalled camera) it moves linearly from
the held posture to the rest pose over ``ramp_s`` and stays there until a hand is seen again. A replay
ends when its last frame has been sent (the loop then ramps to rest itself).

Feeds: ``ReplayFeed`` releases a clip's frames at their own times from when it starts (no thread: a
frame's arrival is its due time); ``ThreadFeed`` runs a frame iterator (a camera) in a thread.

``has_news()`` tells the loop that a frame came after its sample was taken ahead of the deadline, so
it samples again and a frame waits for one write at most. Latency: ``on_wire()`` (called by the
command right after each sync write) closes the newest frame's frame-arrival → goal-on-wire
interval; ``latencies_s`` keeps them.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Protocol

from controller.formats.bounds import CLIP_S
from controller.teleop.frames import Clip, Frame
from controller.teleop.layout import Side
from controller.teleop.pipeline import Pipeline

MAX_LATENCIES = 100_000


class FrameFeed(Protocol):
    """Where frames come from, with the time each arrived (the source's clock)."""

    def start(self, now: float) -> None: ...

    def poll(self, now: float) -> list[tuple[Frame, float]]: ...

    def pending(self, now: float) -> bool:
        """Whether a frame has arrived that ``poll`` has not handed over yet."""
        ...

    @property
    def done(self) -> bool: ...

    def close(self) -> None: ...


class ReplayFeed:
    """A clip's frames in real time: frame k arrives ``(t_k − t_0)/speed`` after ``start``. A replay
    longer than ``bounds.CLIP_S`` (a day; a clip whose last frame is at t = 1e308) is a ValueError:
    it would never end (``load_clip`` refuses such a file with its line)."""

    def __init__(self, clip: Clip, speed: float = 1.0) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"replay speed must be a finite number > 0, got {speed!r}")
        span = float(clip.t[-1] - clip.t[0]) / speed if len(clip) else 0.0
        if not (math.isfinite(span) and CLIP_S.contains(span)):
            raise ValueError(f"{clip.source}: the replay would last {span:g} s; a clip lasts at most {CLIP_S.hi:g} s "
                             f"(a day)")
        self.clip = clip
        self.speed = speed
        self._t0 = float(clip.t[0]) if len(clip) else 0.0
        self._start: float | None = None
        self._next = 0
        self._present = clip.present

    def first(self) -> Frame | None:
        """The first frame that shows a hand (the posture to ramp to before the replay starts)."""
        for k in range(len(self.clip)):
            if self._present[k]:
                return self._frame(k)
        return None

    def start(self, now: float) -> None:
        self._start = now

    def poll(self, now: float) -> list[tuple[Frame, float]]:
        if self._start is None:
            return []
        out = []
        t = self.clip.t
        while self._next < len(t):
            due = self._start + (float(t[self._next]) - self._t0) / self.speed
            if due > now:
                break
            out.append((self._frame(self._next), due))
            self._next += 1
        return out

    def pending(self, now: float) -> bool:
        return (self._start is not None and self._next < len(self.clip)
                and self._start + (float(self.clip.t[self._next]) - self._t0) / self.speed <= now)

    @property
    def done(self) -> bool:
        return self._next >= len(self.clip)

    def close(self) -> None:
        self._next = len(self.clip)

    def _frame(self, k: int) -> Frame:
        c = self.clip
        pts = c.landmarks[k].tolist() if self._present[k] else None
        return Frame(float(c.t[k]), pts, Side.LEFT if c.left[k] else Side.RIGHT, float(c.score[k]), int(c.lines[k]),
                     c.world)


class ThreadFeed:
    """Frames from an iterator of ``(frame, arrival)`` pairs (a camera), read in a daemon thread."""

    def __init__(self, make: Callable[[Callable[[], bool]], Iterator[tuple[Frame, float]]], keep: int = 64) -> None:
        self._make = make
        self._queue: deque[tuple[Frame, float]] = deque(maxlen=keep)
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def start(self, now: float) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="handctl-camera", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        try:
            for item in self._make(self._stop.is_set):
                self._queue.append(item)
                if self._stop.is_set():
                    break
        except BaseException as err:
            self.error = err
        finally:
            self._finished.set()

    def poll(self, now: float) -> list[tuple[Frame, float]]:
        out = []
        while self._queue:
            out.append(self._queue.popleft())
        if not out and self.error is not None:
            raise self.error
        return out

    def pending(self, now: float) -> bool:
        return bool(self._queue)

    @property
    def done(self) -> bool:
        return self._finished.is_set() and not self._queue

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class StreamSource:
    """The loop's source for live frames (see the module docstring)."""

    # not sampled inside a read's wait but after it, in the slack before the deadline: the newest frames
    reacts_to_feedback = True

    def __init__(self, pipeline: Pipeline, feed: FrameFeed, rest: Sequence[float], hold_s: float, ramp_s: float,
                 now: Callable[[], float] = time.perf_counter, first: Frame | None = None) -> None:
        self.pipeline = pipeline
        self.feed = feed
        self.rest = [float(v) for v in rest]
        self.hold_s = hold_s
        self.ramp_s = max(ramp_s, 1e-3)
        self.now = now
        self._first = first
        self._started = False
        self._feed_started = False
        self._final_sent = False
        self.command: list[float] | None = None
        self.last_valid: float | None = None        # arrival time of the newest used frame
        self._pending: float | None = None           # arrival of a frame not yet on the wire
        self.frames = 0
        self.used = 0
        self.latencies_s: list[float] = []
        self.holding = False
        self.last_target: list[float] | None = None

    def target(self, t: float, feedback: object | None) -> list[float] | None:
        now = self.now()
        if not self._started:                      # the loop's startup: the posture its ramp goes to
            self._started = True
            if self._first is not None:            # a replay: its first posture
                f = self._first
                self.command = self.pipeline.step(f.t, f.landmarks, f.side is Side.LEFT, f.score)
            return list(self.command) if self.command is not None else list(self.rest)
        if not self._feed_started:                 # the motion starts: so do the frames
            self._feed_started = True
            self.feed.start(now)
            if self.command is not None:
                self.last_valid = now
        for frame, arrival in self.feed.poll(now):
            self.frames += 1
            command = self.pipeline.step(frame.t, frame.landmarks, frame.side is Side.LEFT, frame.score)
            if command is not None:
                self.command = command
                self.last_valid = arrival
                self._pending = arrival
                self.used += 1
        if self.feed.done and self.frames:           # the last frame's posture goes out once more, then the end
            if self._final_sent:
                return None
            self._final_sent = True
        out = self._held(now)
        self.last_target = out
        return out

    def _held(self, now: float) -> list[float]:
        if self.command is None or self.last_valid is None:
            self.holding = self.command is None
            return list(self.rest)
        gap = now - self.last_valid - self.hold_s
        if gap <= 0.0:
            self.holding = False
            return list(self.command)
        self.holding = True
        a = min(1.0, gap / self.ramp_s)
        return self.pipeline.feasible([c + a * (r - c) for c, r in zip(self.command, self.rest, strict=True)])

    def has_news(self) -> bool:
        """A frame arrived since the last sample: a sample the loop took ahead is stale (the loop
        samples again at the deadline where it supports this)."""
        return self._feed_started and self.feed.pending(self.now())

    def on_wire(self) -> None:
        """A sync write just went out: it carried the newest frame's command if one was pending."""
        if self._pending is not None:
            if len(self.latencies_s) < MAX_LATENCIES:
                self.latencies_s.append(self.now() - self._pending)
            self._pending = None

    @property
    def filter_delay_s(self) -> float:
        return self.pipeline.filter.delay_s
