"""`handctl view` in headless Chromium: the page loads from 127.0.0.1 alone, the scene has the hand,
and a joint value on the page changes while the gesture plays (screenshot kept in the tmp dir)."""
from __future__ import annotations

import base64
import itertools
import json
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("viser", reason="the [view] extra (viser) is not installed")
pytest.importorskip("mujoco", reason="the [view] extra (mujoco) is not installed")
websockets_sync = pytest.importorskip("websockets.sync.client", reason="websockets (a viser dependency) missing")

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (apt-get install chromium)")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         # only 127.0.0.1 resolves: the page must not need anything from elsewhere
         "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:     # a whole HTTP request: a bare connect makes the websocket server log a failed handshake
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as reply:
                if reply.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"nothing serves on port {port}")


class DevTools:
    """A headless Chromium driven over the DevTools protocol (one page)."""

    def __init__(self, profile: Path) -> None:
        self.proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
                                      "--window-size=900,600", "about:blank"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        active = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (active.exists() and active.read_text().strip()):
            assert time.monotonic() < deadline and self.proc.poll() is None, "Chromium did not start"
            time.sleep(0.1)
        port = int(active.read_text().split()[0])
        pages = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10).read())
        page = next(p for p in pages if p["type"] == "page")
        self.ws = websockets_sync.connect(page["webSocketDebuggerUrl"], max_size=None)
        self.ids = itertools.count(1)
        self.requests: list[str] = []

    def call(self, method: str, **params):
        mid = next(self.ids)
        self.ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=120))
            if msg.get("method") == "Network.requestWillBeSent":
                self.requests.append(msg["params"]["request"]["url"])
            if msg.get("id") == mid:
                assert "error" not in msg, msg
                return msg.get("result", {})

    def text(self) -> str:
        return self.call("Runtime.evaluate", expression="document.body ? document.body.innerText : ''",
                         returnByValue=True)["result"].get("value", "")

    def close(self) -> None:
        try:
            self.ws.close()
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _hand_pixels(png: Path) -> int:
    """Pixels of the hand's blue (HAND_RGB, shaded) left of the panel (900 px wide window, the panel on the right)."""
    import matplotlib.image

    img = matplotlib.image.imread(png)[:, :560, :3] * 255.0
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((b - r > 50) & (b > 90) & (g > r)).sum())


def test_the_view_page_shows_the_hand_moving(tmp_path):
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "controller", "view", str(ROOT / "gestures" / "ten.yaml"),
                               "--port", str(port)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
    try:
        _wait_port(port)
    except AssertionError:
        server.kill()
        raise AssertionError(f"view did not serve: {server.communicate()[1]}") from None
    browser = DevTools(tmp_path / "profile")
    try:
        browser.call("Network.enable")
        browser.call("Page.enable")
        browser.call("Page.navigate", url=f"http://127.0.0.1:{port}/")
        t_nav = time.monotonic()
        values: list[float] = []
        line = re.compile(r"index\.mcp\s+u\s+[\d.]+\s+#*\s+(-?[\d.]+)°")
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and len(set(values)) < 2:
            m = line.search(browser.text())
            if m:
                values.append(float(m.group(1)))
            time.sleep(0.2)
        print(f"values after {time.monotonic() - t_nav:.1f} s")
        assert len(set(values)) >= 2, f"the index.mcp value on the page did not change: {values}"
        assert "active constraints" in browser.text()
        assert _panel_fits(browser) is None, _panel_fits(browser)
        canvases = browser.call("Runtime.evaluate", expression="document.querySelectorAll('canvas').length",
                                returnByValue=True)["result"]["value"]
        assert canvases >= 1
        shot_path = tmp_path / "view.png"     # kept: the test's artifact
        deadline = time.monotonic() + 20       # software WebGL: the first frames can take a while
        while True:
            shot = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
            shot_path.write_bytes(shot)
            if _hand_pixels(shot_path) > 2000 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        print(f"screenshot: {shot_path} after {time.monotonic() - t_nav:.1f} s")
        assert shot[:8] == b"\x89PNG\r\n\x1a\n"
        assert _hand_pixels(shot_path) > 2000          # the hand is drawn, in its colour
        outside = [u for u in browser.requests if not u.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:",
                                                                       "blob:"))]
        assert outside == [], outside
    finally:
        browser.close()
        server.send_signal(signal.SIGINT)          # Ctrl-C: the normal end of a view
        try:
            code = server.wait(20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
            code = None
    assert code == 0, server.stderr.read() if server.stderr else ""


MEASURED = re.compile(r"index\.mcp\s+(?:u\s+[\d.]+\s+#*\s+)?(-?[\d.]+)°\s+hand\s+(-?[\d.]+)°")
STAMP = re.compile(r"t =\s+(-?[\d.]+) s")


def _panel_fits(browser: DevTools) -> str | None:
    """None when the spectrum panel's text is no wider than its panel (no horizontal scrolling) and
    starts at the panel's top (nothing empty above it: it was ~250 px); else what is wrong."""
    js = ("(() => { const pre = document.querySelector('pre'); if (!pre) return 'no panel text';"
          " const area = pre.closest('.mantine-ScrollArea-viewport') || pre.parentElement;"
          " const wide = pre.scrollWidth - pre.parentElement.clientWidth;"
          " const gap = pre.getBoundingClientRect().top - area.getBoundingClientRect().top;"
          " if (wide <= 0 && gap < 40) return null;"
          " const above = Array.from(area.querySelectorAll('*')).filter(e => e.children.length === 0"
          " && e.getBoundingClientRect().bottom <= pre.getBoundingClientRect().top"
          " && e.getBoundingClientRect().height > 0).map(e => `${e.tagName}.${e.className}:${Math.round("
          "e.getBoundingClientRect().height)}:${e.innerText || ''}`.slice(0, 80)).join(' | ');"
          " return `text ${pre.scrollWidth} px in ${pre.parentElement.clientWidth} px, ${gap} px above it (${above}); `"
          " + pre.innerText.split('\\n').reduce((a, b) => b.length > a.length ? b : a, ''); })()")
    return browser.call("Runtime.evaluate", expression=js, returnByValue=True)["result"].get("value")


def _watch_live(tmp_path: Path, argv: list[str], want: str, changes: re.Pattern[str] = MEASURED,
                group: int = 2) -> tuple[str, str]:
    """Run `handctl ARGV --view` on the built-in emulator, open its page in headless Chromium and wait
    until the value `changes` captures (default: the measured index.mcp) has changed on the page and
    `want` is shown; then stop it with Ctrl-C. Returns (page text, the command's stderr)."""
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "controller", *argv, "--view", "--view-port", str(port)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    browser = None
    text = ""
    try:
        _wait_port(port)
        browser = DevTools(tmp_path / "profile")
        browser.call("Page.navigate", url=f"http://127.0.0.1:{port}/")
        seen: list[float] = []
        deadline = time.monotonic() + 90          # a loaded machine: software WebGL beside the loop
        # the panel's layout, judged while the command runs (a page whose server ended shows viser's
        # connection panel above the GUI, as it does while the page connects, collapsing once it has the GUI)
        fits: list[str | None] = []
        while time.monotonic() < deadline and (len(set(seen)) < 2 or want not in text):
            text = browser.text()
            m = changes.search(text)
            if m:
                seen.append(float(m.group(group)))
                running = proc.poll() is None
                fit = _panel_fits(browser)
                if running and proc.poll() is None:
                    fits.append(fit)
            time.sleep(0.5)
        assert len(set(seen)) >= 2, f"no live value on the page: {seen}"
        assert want in text, text
        assert fits and fits[-1] is None, fits
    finally:
        if browser is not None:
            browser.close()
        proc.send_signal(signal.SIGINT)              # ends the run: ramp to rest, torque off
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    err = proc.stderr.read() if proc.stderr else ""
    assert "live view at http://127.0.0.1:" in err and "Traceback" not in err, err
    return text, err


def test_play_view_shows_the_hand_measured_live(tmp_path):
    """`play --view` on the built-in emulator: the page shows the commanded and the measured angles."""
    _watch_live(tmp_path, ["play", str(ROOT / "gestures" / "ten.yaml"), "--loop", "0"], "playing")


@pytest.mark.slow
def test_pose_view_shows_the_posture_held_and_its_constraints(tmp_path):
    """`pose --view`: the posture is held (the measured index.mcp reaches it), the panel runs on (its
    time advances: the angles are constant by design) and lists the constraints acting."""
    text, _ = _watch_live(tmp_path, ["pose", "index.mcp=80", "index.pip=0"], "holding the posture", STAMP, 1)
    m = MEASURED.search(text)
    assert m and float(m.group(1)) < 80.0 and abs(float(m.group(2)) - float(m.group(1))) < 3.0, text
    assert "active constraints:\n" in text and "index.mcp" in text.split("active constraints:")[1], text


@pytest.mark.slow
def test_session_view_shows_the_rep_running(tmp_path):
    """`session --view`: the hand moves through the exercise; the panel names the block and rep."""
    _watch_live(tmp_path, ["session", str(ROOT / "sessions" / "tendon-gliding.yaml"), "--profile",
                           str(ROOT / "profiles" / "healthy.yaml"), "--log", str(tmp_path / "logs"), "--no-keys"],
                "rep 1/")


@pytest.mark.slow
def test_teleop_view_shows_the_retargeted_angles(tmp_path):
    """`teleop --view` replaying a landmark clip: the retargeted angles move on the page."""
    sys.path.insert(0, str(ROOT / "tests" / "teleop"))
    import numpy as np
    from teleop_clips import gesture_clip, write_jsonl

    t, pts, _ = gesture_clip("ten", 30.0, seed=3)
    span = float(t[-1]) + 1.0 / 30.0
    repeats = 20                                   # a minute of fists: the clip outlasts a slow page load
    t = np.concatenate([t + k * span for k in range(repeats)])
    clip = write_jsonl(tmp_path / "clip.jsonl", t, np.concatenate([pts] * repeats), "Right", world=True)
    _watch_live(tmp_path, ["teleop", str(clip)], "teleop: frame")


@pytest.mark.slow
def test_serve_view_shows_the_served_hand(tmp_path):
    """`serve --view`: a client sends a posture; the page shows the served hand's state moving to it."""
    pytest.importorskip("zenoh", reason="the [net] extra (eclipse-zenoh) is not installed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        zport = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{zport}"
    client = subprocess.Popen([sys.executable, "-c", CLIENT, endpoint], cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    try:
        _watch_live(tmp_path, ["serve", "--name", "viewed", "--listen", endpoint, "--watchdog", "0"], "serving viewed")
    finally:
        client.kill()
        client.wait()


CLIENT = """
import sys, time
from controller import Hand
for _ in range(100):
    try:
        hand = Hand.connect(sys.argv[1], name="viewed")
        break
    except Exception:
        time.sleep(0.3)
k = 0
while True:
    hand.set_pose({"index.mcp": 60.0 if k % 2 else 10.0})
    k += 1
    time.sleep(1.0)
"""
