"""How a session ends when its source has a bug: hand safe, the log says so, then the traceback."""
from __future__ import annotations

import pytest


def test_an_unexpected_error_mid_session_is_logged_as_error(tmp_path, break_on_call):
    """A bug in the session source: the loop ramps to rest, the log's session_end says "error", then
    the exception propagates (the traceback of a bug)."""
    from controller.rehab import executor
    from controller.rehab.log import read_log
    from controller.rehab.runner import SessionOptions, run_session

    script, profile = tmp_path / "s.yaml", tmp_path / "p.yaml"
    script.write_text("name: s\nspeed: 300\nhold: 0.1\nblocks:\n  - {name: fist, exercise: cycle, to: full_fist, reps: 3}\n")
    profile.write_text('patient: t\nrom: {"*": [0, 80]}\nmax_speed: 300\n')
    break_on_call(executor.SessionSource, "target", 80, ZeroDivisionError("a bug"))
    logs = tmp_path / "logs"
    with pytest.raises(ZeroDivisionError):
        run_session(SessionOptions(script=str(script), profile=str(profile), log_dir=str(logs), keys=False))
    (log,) = logs.glob("*.jsonl")
    end = read_log(log).end
    assert end["reason"] == "error" and "a bug" in end["detail"]
