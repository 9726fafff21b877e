"""The network form of live commands, parsed without Zenoh: each bad message rejected by its kind."""
from __future__ import annotations

import pytest

from controller.live.wire import (
    MAX_PAYLOAD,
    Malformed,
    Rejected,
    check_name,
    client_id,
    parse_play,
    parse_pose,
    token_digest,
)
from controller.names import CHANNELS

TOKEN = "Zm9vYmFyYmF6cXV4cXV1eDEyMzQ1Njc4"
T = f', "token": "{TOKEN}"'.encode()


def test_a_pose_command_becomes_indices_and_degrees():
    cmd = parse_pose(b'{"joints": {"index.mcp": 30, "thumb.ip": 12.5}, "t": 1.5, "seq": 7, "client": "a"' + T + b"}",
                     CHANNELS)
    assert cmd.joints == {CHANNELS.index("index.mcp"): 30.0, CHANNELS.index("thumb.ip"): 12.5}
    assert (cmd.t, cmd.seq, cmd.client, cmd.u, cmd.release) == (1.5, 7, "a", None, False)
    assert parse_pose(b'{"u": {"ring.pip": 0.5}' + T + b"}", CHANNELS).u == {CHANNELS.index("ring.pip"): 0.5}
    assert parse_pose(b'{"release": true, "client": "a"' + T + b"}", CHANNELS).release


def test_a_command_is_its_tokens_and_shows_only_a_fingerprint_of_it():
    cmd = parse_pose(b'{"joints": {"index.mcp": 1}, "client": "a"' + T + b"}", CHANNELS)
    assert cmd.sender.digest == token_digest(TOKEN) and cmd.sender.id == client_id(TOKEN)
    assert TOKEN not in cmd.sender.id and len(cmd.sender.id) == 12
    assert client_id(TOKEN) != client_id(TOKEN[:-1] + "9")
    for bad in (b"", b', "token": "short"', b', "token": 12345678901234567890123',
                b', "token": "' + b"a" * 21 + b'"', b', "token": "' + b"!" * 30 + b'"'):
        with pytest.raises(Rejected) as caught:
            parse_pose(b'{"joints": {"index.mcp": 1}' + bad + b"}", CHANNELS)
        assert caught.value.kind is Malformed.NO_TOKEN


@pytest.mark.parametrize("payload, kind", [
    (b"\xff\xfe", Malformed.NOT_JSON),
    (b"{", Malformed.NOT_JSON),
    (b"3", Malformed.NOT_OBJECT),
    (b'{"joints": {"index.mcp": 1}, "force": 1}', Malformed.UNKNOWN_FIELD),
    (b'{"joints": {"index.knuckle": 1}}', Malformed.UNKNOWN_CHANNEL),
    (b'{"joints": {"index.mcp": NaN}}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": -Infinity}}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": 1e308}}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": 1e999}}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": true}}', Malformed.BAD_VALUE),
    (b'{"u": {"index.mcp": 2}}', Malformed.BAD_VALUE),
    (b'{"joints": {}, "u": {}}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": 1}, "seq": -1}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": 1}, "t": "now"}', Malformed.BAD_VALUE),
    (b'{"joints": {"index.mcp": 1}, "duration": 0}', Malformed.BAD_VALUE),
    (b"[" * 100_000, Malformed.TOO_LARGE),
])
def test_bad_pose_messages_are_rejected_by_kind(payload, kind):
    with pytest.raises(Rejected) as caught:
        parse_pose(payload, CHANNELS)
    assert caught.value.kind is kind


def test_a_large_payload_is_refused_by_its_size_alone():
    with pytest.raises(Rejected) as caught:
        parse_pose(b"", CHANNELS, size=10 * 1024 * 1024)       # never read: measured, then dropped
    assert caught.value.kind is Malformed.TOO_LARGE and str(MAX_PAYLOAD) in str(caught.value)


def test_play_messages_take_library_names_only():
    assert parse_play(b'{"gesture": "three"' + T + b"}").gesture == "three"
    assert parse_play(b'{"gesture": "asl/b"' + T + b"}").gesture == "asl/b"
    assert parse_play(b'{"stop": true' + T + b"}").stop
    for bad in (b'"../etc/x.yaml"', b"3", b'"/etc/shadow"', b'"a/b/c"', b'"three.yaml"', b'"./three"', b'"a\\b"',
                b'"~root"', b'""', b'"' + b"x" * 65 + b'"'):
        with pytest.raises(Rejected) as caught:
            parse_play(b'{"gesture": ' + bad + T + b"}")
        assert caught.value.kind is Malformed.BAD_GESTURE, bad
        assert "etc" not in str(caught.value) and "shadow" not in str(caught.value)
    with pytest.raises(Rejected):
        parse_play(b"{}")


def test_names_are_one_key_chunk():
    assert check_name("left_hand-2") == "left_hand-2"
    for bad in ("", "a/b", "*", "h$", "x" * 65):
        with pytest.raises(ValueError):
            check_name(bad)
