"""``handctl view GESTURE [--hand HAND] [--port 8080] [--speed S] [--for SECONDS]``: the gesture in 3D, in the browser.

Renders the gesture or sequence offline (kinematics, dip rule, constraints, as ``render``) and
plays it on a live 3D view of the hand served at http://127.0.0.1:PORT/ (viser, the optional
[view] extra; nothing is fetched from the internet). Only browsers that reach it by a loopback name
(or a name given with ``--allow-host``) are served (controller/physics/access.py). A time slider
scrubs, a checkbox pauses; the panel beside the hand shows the spectrum and the constraints acting.
Ctrl-C ends it.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

from controller.commands._flags import add_ignore_missing, bounded
from controller.formats.bounds import FPS, RUN_S, SPEED


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="show a gesture or sequence on a live 3D hand in the browser",
                       description="Serve a live 3D view of the hand playing a gesture at http://127.0.0.1:PORT/ "
                                   "(viser; the [view] extra), with the spectrum and active constraints beside it.")
    p.add_argument("gesture", metavar="GESTURE", help="gesture or sequence file (YAML)")
    p.add_argument("--hand", metavar="HAND", help="hand config (default: configs/hand.yaml)")
    p.add_argument("--side", choices=("right", "left"), help="which hand (default: the config's side, else right)")
    p.add_argument("--object", metavar="SPEC", action="append", default=[],
                   help="an object to show, e.g. cylinder:radius=0.02,height=0.1,pos=0,-0.035,0.115")
    p.add_argument("--port", type=int, default=8080, help="local port to serve on (default 8080; the next free one "
                                                        "if taken)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="also answer browsers that reach the view by NAME (a name of this machine that resolves to "
                        "127.0.0.1); repeatable. Default: localhost, 127.0.0.1 and [::1] only")
    p.add_argument("--speed", type=float, default=1.0, help=f"playback time scale, {SPEED.lo:g}..{SPEED.hi:g} "
                                                            f"(default 1)")
    p.add_argument("--fps", type=float, default=30.0, help=f"frames per second, {FPS.lo:g}..{FPS.hi:g} (default 30)")
    p.add_argument("--for", dest="for_s", type=float, metavar="SECONDS",
                   help=f"stop after this long, at most {RUN_S.hi:g} s (default: Ctrl-C)")
    add_ignore_missing(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from controller.commands._flags import check_port, view_access
    from controller.commands._validation import print_warnings
    from controller.model.hand import load_hand
    from controller.model.pose import Pose
    from controller.motion.load import load_motion
    from controller.motion.render import render
    from controller.physics.mjcf import Side, describe_hand, hand_channels, parse_objects
    from controller.physics.scene import HandScene
    from controller.physics.viewer import Frame, HandViewer

    bounded(args.speed, SPEED, "--speed")
    bounded(args.fps, FPS, "--fps")
    bounded(args.for_s, RUN_S, "--for", " s (a day)")
    check_port(args.port, "--port")
    access = view_access(args.allow_host)
    objects = parse_objects(args.object)
    hand = load_hand(args.hand)
    motion = load_motion(args.gesture, hand, ignore_missing=args.ignore_missing)
    print_warnings(motion.warnings)
    pose = Pose(hand, motion.given)
    rendered = render(motion, pose, rate=args.fps)
    channels = hand_channels(hand)
    side = Side(args.side) if args.side else Side(getattr(getattr(hand, "side", None), "value", "right"))
    scene = HandScene(describe_hand(hand, (), side), channels, objects)
    viewer = HandViewer(scene, args.port, title=f"handctl view: {motion.name}", access=access)
    gui = viewer.server.gui
    duration = float(rendered.t[-1])
    slider = gui.add_slider("time (s)", min=0.0, max=max(duration, 1e-3), step=1.0 / args.fps, initial_value=0.0)
    playing = gui.add_checkbox("play", initial_value=True)
    print(f"handctl: view of {motion.name} ({duration:g} s) at {viewer.where()} (Ctrl-C stops)", file=sys.stderr)
    period = 1.0 / args.fps
    start = time.monotonic()
    t = 0.0
    # A stop signal only sets ``stop``: the loop ends between two frames. A KeyboardInterrupt raised
    # inside ``viewer.show`` could leave the viser server's lock held, and its stop() would then hang.
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        while not stop.is_set() and (args.for_s is None or time.monotonic() - start < args.for_s):
            if playing.value:
                t = (t + period * args.speed) % (duration + period) if duration > 0 else 0.0
                slider.value = min(t, duration)
            else:
                t = float(slider.value)
            k = min(len(rendered.t) - 1, max(0, round(t * args.fps)))
            viewer.show(Frame(float(rendered.t[k]), rendered.theta[k].tolist(), rendered.u[k].tolist(),
                              pose.active_names(rendered.acted[k]), None, motion.name))
            stop.wait(period)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        viewer.close()
    return 0
