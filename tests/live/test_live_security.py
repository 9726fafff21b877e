"""`handctl serve`'s door: who gets in (user/password, TLS with mTLS, Zenoh's access control), a
writer that cannot be copied from the state, gestures by name only, and the refusal of a network
endpoint without authentication. Everything on loopback; certificates made with openssl."""
from __future__ import annotations

import ipaddress
import json
import secrets
import shutil
import socket
import threading
import time

import pytest
from live_helpers import (
    HAND,
    ROOT,
    RawClient,
    Served,
    free_port,
    make_certs,
    needs_openssl,
    needs_zenoh,
)

from controller import Hand
from controller.cli import main
from controller.live.net import open_session
from controller.live.remote import RemoteHand
from firmware_sim import Emulator

pytestmark = needs_zenoh


def _wait(pred, timeout=30.0):
    deadline = time.monotonic() + timeout
    while True:
        try:
            if pred():
                return
        except (KeyError, AttributeError, TypeError, RuntimeError):
            pass
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.02)


def test_a_peer_without_a_client_token_moves_nothing(tmp_path):
    # before: a plain Zenoh peer was obeyed 100 times of 100, became writer "anonymous" and played three
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", emulator=emu) as served, RawClient(served.endpoint) as raw:
            for _ in range(100):
                raw.pose.put(json.dumps({"joints": {"index.mcp": 60.0}}).encode())
            raw.play.put(b'{"gesture": "three"}')
            state = raw.states.wait_for(lambda s: s["extra"]["counts"]["malformed"]["no_token"] == 101)
            assert state["extra"]["writer"] is None and state["extra"]["counts"]["accepted"] == 0
            assert state["seq"] == 0 and state["commanded"]["index.mcp"] == 0.0 and state["extra"]["motion"] is None


def test_the_writer_cannot_be_taken_by_copying_what_the_state_shows(tmp_path):
    # before: a peer sending "client": <the writer's id> was obeyed, and its release in that name
    # made it the writer; the real client then got PermissionError
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with (Served(tmp_path, "--watchdog", "0", emulator=emu) as served,
              Hand.connect(served.endpoint, name="h1", timeout_s=20) as hand,
              RawClient(served.endpoint) as raw):
            stop, errors = threading.Event(), []

            def stream():
                while not stop.is_set():
                    try:
                        hand.set_pose({"index.mcp": 20.0})
                    except Exception as err:       # PermissionError: the hand was taken
                        errors.append(err)
                    time.sleep(0.02)

            writer = threading.Thread(target=stream)
            writer.start()
            try:
                shown = raw.states.wait_for(lambda s: s["extra"]["writer"] == hand.client
                                            and s["commanded"]["index.mcp"] == 20.0)["extra"]
                label, wid = shown["writer"], shown["writer_id"]
                forged = wid + "x" * (22 - len(wid))           # its public fingerprint, used as a token
                raw.command({"joints": {"index.mcp": 70.0}, "client": label})
                raw.command({"release": True, "client": label})
                raw.command({"release": True, "client": label}, token=forged)
                raw.command({"joints": {"index.mcp": 70.0}, "client": label})
                raw.command({"joints": {"index.mcp": 70.0}, "client": label}, token=forged)
                raw.command({"gesture": "three", "client": label}, "play")
                raw.states.wait_for(lambda s: s["extra"]["counts"]["refused"] >= 4)
                time.sleep(0.5)
            finally:
                stop.set()
                writer.join()
            after = [s for s in raw.states.items if s["extra"]["writer_id"] is not None]
            assert errors == []
            assert {s["extra"]["writer_id"] for s in after} == {hand.client_id}
            assert max(s["commanded"]["index.mcp"] for s in raw.states.items) == 20.0
            # the refusals named the intruder's own fingerprints (cmd/pose and cmd/play may come in either order)
            assert hand.state().extra["refused"]["client_id"] in {raw_id(raw.token), raw_id(forged)}
    assert not any(hand._token.encode() in payload for payload in raw.raw)      # the secret never shown


def raw_id(token):
    from controller.live.wire import client_id

    return client_id(token)


def test_cmd_play_reads_no_file_a_peer_names_and_says_nothing_of_one(tmp_path):
    # before: {"gesture": "/etc/shadow"} published the shadow file's first line in extra.rejected
    secret = "s3cr3t-" + secrets.token_hex(8)
    private = tmp_path / "private"
    private.mkdir()
    shadow = private / "shadow"
    shadow.write_text(f"root:{secret}:19000:0:99999:7:::\n")
    config = private / "cfg.yaml"
    config.write_text(f"name: cfg\nduration: {secret}\nchannels: {{}}\n")
    mine = tmp_path / "mine"
    mine.mkdir()
    shutil.copy(ROOT / "gestures" / "one.yaml", mine / "wave.yaml")
    (mine / "evil.yaml").symlink_to(config)                          # a link out of the directory
    (mine / "out").symlink_to(private, target_is_directory=True)     # a folder link out of it
    names = [str(shadow), str(config)[:-5], str(config), "/etc/shadow", "../private/shadow", "../private/cfg",
             "mine/../private/cfg", "evil", "out/cfg", "out/shadow", "wave/../../private/cfg", "~/.ssh/id_rsa"]
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with (Served(tmp_path, "--watchdog", "0", "--gestures", str(mine), emulator=emu) as served,
              RawClient(served.endpoint) as raw):
            reasons = set()
            for seq, name in enumerate(names, 1):
                raw.command({"gesture": name, "seq": seq}, "play")
                state = raw.states.wait_for(lambda s, q=seq: s["extra"]["counts"]["malformed"]["bad_gesture"] == q)
                reasons.add((state["extra"]["rejected"] or {}).get("reason"))
            raw.command({"gesture": "wave", "seq": 100}, "play")        # a gesture of --gestures DIR plays
            raw.states.wait_for(lambda s: (s["extra"]["motion"] or {}).get("gesture") == "wave")
            info = json.loads(next(iter(raw.session.get(raw.keys.info, timeout=5))).ok.payload.to_bytes())
    # a name that is no library name is refused unread (counted only); one that is, but leads out, is unknown
    assert reasons == {None, "unknown gesture 'evil'", "unknown gesture 'out/cfg'", "unknown gesture 'out/shadow'"}
    seen = b"".join(raw.raw) + json.dumps(info).encode()
    for leak in (secret, str(tmp_path), "private", "root:", "bytes", str(ROOT)):
        assert leak.encode() not in seen, leak
    assert "wave" in info["gestures"] and "hand" not in info and "bus" not in info


def test_with_users_only_a_client_with_its_password_gets_in(tmp_path):
    users = tmp_path / "users.txt"
    users.write_text("policy:correct-horse-battery\nviewer:staple-2\n")
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", "--users", str(users), emulator=emu) as served:
            intruder = open_session(connect=[served.endpoint])          # a plain Zenoh peer, no password
            try:
                seen = []
                intruder.declare_subscriber("handctl/h1/state", lambda s: seen.append(s))
                pub = intruder.declare_publisher("handctl/h1/cmd/pose")
                for _ in range(50):
                    pub.put(json.dumps({"joints": {"index.mcp": 60.0}, "token": "t" * 32}).encode())
                    time.sleep(0.01)
                replies = [r for r in intruder.get("handctl/h1/info", timeout=1.0) if r.ok is not None]
                time.sleep(0.5)
                assert seen == [] and replies == [] and list(intruder.info.peers_zid()) == []
            finally:
                intruder.close()
            with pytest.raises(ConnectionError, match="refused this Zenoh session"):
                RemoteHand.connect(served.endpoint, "h1", timeout_s=3, user="policy", password="wrong")
            with Hand.connect(served.endpoint, "h1", timeout_s=20, user="policy",
                              password="correct-horse-battery") as hand:            # the public API takes them too
                hand.set_pose({"index.mcp": 30.0})
                _wait(lambda: hand.state().commanded["index.mcp"] == 30.0)
                counts = hand.state().extra["counts"]
                assert counts["accepted"] == 1 and counts["malformed_total"] == 0    # the intruder reached nothing


@needs_openssl
def test_tls_with_mtls_lets_in_only_a_client_whose_certificate_the_ca_signed(tmp_path):
    pki = make_certs(tmp_path / "pki")
    other = make_certs(tmp_path / "other", "other")
    port = free_port()
    endpoint = f"tls/localhost:{port}"
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", "--tls-cert", pki["server"], "--tls-key", pki["server_key"],
                    "--tls-ca", pki["ca"], "--mtls", endpoint=endpoint, emulator=emu):
            for kwargs in ({"tls_ca": pki["ca"]},                                        # no certificate
                           {"tls_ca": pki["ca"], "tls_cert": other["client"], "tls_key": other["client_key"]}):
                with pytest.raises(ConnectionError, match="refused this Zenoh session"):
                    RemoteHand.connect(endpoint, "h1", timeout_s=3, **kwargs)
            with pytest.raises(ConnectionError, match="refused this Zenoh session"):
                RemoteHand.connect(f"tcp/127.0.0.1:{port}", "h1", timeout_s=3)         # plain TCP to it
            with RemoteHand.connect(endpoint, "h1", timeout_s=20, tls_ca=pki["ca"], tls_cert=pki["client"],
                                    tls_key=pki["client_key"]) as hand:
                hand.set_pose({"index.mcp": 25.0})
                _wait(lambda: hand.state().commanded["index.mcp"] == 25.0)


@pytest.fixture
def pem(tmp_path):
    cert = tmp_path / "c.pem"
    cert.write_text("-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n")
    plain = tmp_path / "plain.txt"
    plain.write_text("not a certificate\n")
    users = tmp_path / "users.txt"
    users.write_text("policy:pw\nno colon here\n")
    return {"cert": str(cert), "plain": str(plain), "users": str(users), "missing": str(tmp_path / "missing.pem")}


@pytest.mark.parametrize("argv, words", [
    (["--listen", "tcp/0.0.0.0:7447"], "tcp/0.0.0.0:7447 is not encrypted"),
    (["--listen", "tcp/10.1.2.3:7447", "--users", "{users_ok}"], "is not encrypted"),
    (["--listen", "tls/0.0.0.0:7447", "--tls-cert", "{cert}", "--tls-key", "{cert}"], "lets any peer in"),
    (["--listen", "tcp/127.0.0.1:99999"], "needs a port in 1..65535"),
    (["--listen", "tls/127.0.0.1:7447"], "needs --tls-cert and --tls-key"),
    (["--listen", "tls/127.0.0.1:7447", "--tls-cert", "{missing}", "--tls-key", "{cert}"], "No such file"),
    (["--listen", "tls/127.0.0.1:7447", "--tls-cert", "{plain}", "--tls-key", "{cert}"], "not a PEM file"),
    (["--listen", "tls/127.0.0.1:7447", "--tls-cert", "{cert}"], "go together"),
    (["--listen", "tcp/127.0.0.1:7447", "--tls-ca", "{cert}"], "no endpoint is tls/"),
    (["--listen", "tls/127.0.0.1:7447", "--tls-cert", "{cert}", "--tls-key", "{cert}", "--mtls"],
     "--mtls needs --tls-ca"),
    (["--listen", "tcp/127.0.0.1:7447", "--users", "{users}"], "users.txt:2: expected user:password"),
    (["--listen", "tcp/127.0.0.1:7447", "--user", "x"], "needs a password"),
])
def test_unsafe_or_broken_security_flags_are_one_line_and_exit_1(capsys, tmp_path, pem, argv, words):
    ok = tmp_path / "ok.txt"
    ok.write_text("policy:pw\n")
    argv = [a.format(users_ok=ok, **pem) for a in argv]
    assert main(["serve", *argv]) == 1
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err, err


@needs_openssl
def test_a_tls_mistake_zenoh_finds_is_one_line_and_moves_nothing(capsys, tmp_path):
    pki = make_certs(tmp_path / "pki")
    code = main(["serve", "--listen", f"tls/localhost:{free_port()}", "--tls-cert", pki["server"],
                 "--tls-key", pki["client_key"]])                  # a key that is not the certificate's
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err and "KeyMismatch" in err, err
    assert "handctl: serving" not in err and ".rs:" not in err


def test_insecure_serves_beyond_loopback_warned_at_start_and_in_info(tmp_path):
    host = socket.gethostname()
    try:
        addresses = {ai[4][0] for ai in socket.getaddrinfo(host, None, socket.AF_INET)}
    except OSError:
        pytest.skip("this machine's name does not resolve")
    if not addresses or not all(ipaddress.ip_address(a).is_loopback for a in addresses):
        pytest.skip("this machine's name resolves beyond loopback: the test contacts loopback only")
    port = free_port()
    endpoint = f"tcp/{host}:{port}"       # a host name: serve cannot know it stays on this machine
    assert main(["serve", "--listen", endpoint]) == 1
    with Emulator(protocol="dynamixel", hand=HAND) as emu:
        with Served(tmp_path, "--watchdog", "0", "--insecure", endpoint=endpoint, emulator=emu) as served:
            with Hand.connect(f"tcp/127.0.0.1:{port}", name="h1", timeout_s=20) as hand:
                assert hand.info()["insecure"] is True
        assert f"warning: --listen {endpoint} is not encrypted" in served.stderr


@pytest.mark.parametrize("endpoint, local", [
    ("tcp/127.0.0.1:7447", True), ("tcp/127.0.0.2:7447", True), ("tls/localhost:7447", True),
    ("tcp/[::1]:7447", True), ("unixsock-stream//tmp/h.sock", True), ("tcp/0.0.0.0:7447", False),
    ("tcp/[::]:7447", False), ("tcp/192.168.1.5:7447", False), ("tls/robot.example:7447", False),
    ("tcp/127.0.0.1.example:7447", False),
])
def test_only_this_machines_addresses_count_as_loopback(endpoint, local):
    from controller.live.security import is_loopback

    assert is_loopback(endpoint) is local
