"""Track.at remembers the segment of its last call (the realtime tick moves forward): at any sequence of
times it returns exactly what a fresh bisection returns."""
from __future__ import annotations

from bisect import bisect_right

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.motion.curves import Hold, LinearTo, Track


def reference(track: Track, t: float) -> float:
    """Track.at without the remembered segment."""
    if t >= track.end:
        return track.end_value
    if t <= 0.0:
        return track.start_value
    i = bisect_right(track.starts, t) - 1
    return track.segments[i].at(t - track.starts[i])


# segment durations are > 0 (the gesture parser refuses others)
durations = st.lists(st.sampled_from([0.1, 0.25, 1 / 3, 0.5, 1.0]), min_size=1, max_size=8)
times = st.lists(st.one_of(st.floats(-1.0, 6.0, allow_nan=False), st.sampled_from([0.0, 0.1, 0.25, 0.35, 0.5, 1.0])),
                 min_size=1, max_size=60)


@settings(max_examples=300, deadline=None)
@given(durations, times)
def test_remembered_segment_gives_the_bisection_result(ds: list[float], ts: list[float]) -> None:
    segments = [LinearTo(k / 10, 1 - k / 10, d) if k % 2 else Hold(k / 10, d) for k, d in enumerate(ds)]
    track = Track(segments)
    for t in ts + sorted(ts) + sorted(ts, reverse=True):
        assert track.at(t) == reference(track, t), (ds, t)
