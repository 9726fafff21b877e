"""``handctl clinic serve``: the clinic's web app on uvicorn, with the checks a listening address needs.

Loopback (the default, 127.0.0.1:8600) may run without users: only this machine's browser reaches
it. Any other address needs users with passwords in the database, and TLS (``--tls-cert``,
``--tls-key``) or ``--behind-proxy`` (a reverse proxy on this machine terminates TLS and forwards to
a loopback address; docs/clinic.md). At start the clinic imports the logs of its files folder (a
session that was running when the clinic last stopped ends up in the history this way) and then
every ``IMPORT_PERIOD_S``; on SIGINT or SIGTERM it stops a running session (ramp to rest) before it
exits with the signal's exit code.
"""
from __future__ import annotations

import contextlib
import ipaddress
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from controller.clinic import forms, importer, records, schema, users
from controller.clinic.runs import Runs
from controller.errors import UserError
from controller.extras import missing_extra

DEFAULT_LISTEN = "127.0.0.1:8600"
IMPORT_PERIOD_S = 15.0


@dataclass
class ServeOptions:
    db: str
    listen: str = DEFAULT_LISTEN
    hand: str | None = None
    port: str | None = None
    protocol: str | None = None
    baud: int | None = None
    calibration: str | None = None
    files: str | None = None
    scripts: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    behind_proxy: bool = False
    names: list[str] = field(default_factory=list)     # host names the clinic is reached by (--name)
    sim_faults: str | None = None


def parse_listen(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:8600`` for IPv6) → (host, port); UserError otherwise."""
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise UserError(f"--listen {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8600")
    host = host.strip("[]")
    try:
        number = int(port)
    except ValueError:
        raise UserError(f"--listen {text!r}: the port must be a number") from None
    if not 0 < number < 65536:
        raise UserError(f"--listen {text!r}: the port must be 1-65535")
    return host, number


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def resolve_port(port: str | None, hand: Any, out: TextIO) -> tuple[str | None, int | None]:
    """``auto``: the port the hand's servos answer on (controller/bus/autodetect.py), found once at
    start and said, and the rate they answered at; a port as given otherwise (and no rate)."""
    from controller.bus import autodetect

    if port != autodetect.AUTO:
        return port, None
    config = hand.config
    models = config.wiring.models
    found, rate = autodetect.resolve(port, config.bus.protocol, config.bus.baud,
                                     {sid: models.get(sid) for sid in config.wiring.ids},
                                     say=lambda line: print(f"handctl clinic: {line}", file=out))
    return found, rate


def default_scripts() -> Path | None:
    """The shipped ``sessions/`` folder (next to the package in a clone, or in the current directory)."""
    for folder in (Path(__file__).resolve().parents[2] / "sessions", Path.cwd() / "sessions"):
        if folder.is_dir():
            return folder
    return None


def seed_scripts(db: schema.Database, folder: Path, hand: object, out: TextIO) -> int:
    """Add the folder's valid session scripts to the library (each once); the number added."""
    added = 0
    for path in sorted(folder.glob("*.yaml")):
        try:
            text = path.read_text(encoding="utf-8")
            script = forms.script_text(text, hand)      # type: ignore[arg-type]
            added += records.add_script(db, text, script, "clinic")[1]
        except (UserError, OSError, UnicodeDecodeError) as err:
            print(f"handctl clinic: note: {path.name} is not added to the scripts: {err}", file=out)
    return added


def check_exposure(opts: ServeOptions, host: str, db: schema.Database) -> None:
    if is_loopback(host):
        return
    if users.count_users(db) == 0:
        raise UserError(f"--listen {opts.listen} reaches other machines: add a user first "
                        f"(handctl clinic user add NAME --db {opts.db}); a clinic off loopback needs logins")
    if not (opts.tls_cert and opts.tls_key) and not opts.behind_proxy:
        raise UserError(f"--listen {opts.listen} reaches other machines: give --tls-cert and --tls-key, or serve on "
                        f"loopback behind a reverse proxy that terminates TLS (--behind-proxy; docs/clinic.md)")
    if bool(opts.tls_cert) != bool(opts.tls_key):
        raise UserError("give both --tls-cert and --tls-key")
    if host in ("0.0.0.0", "::") and not opts.names:
        raise UserError(f"--listen {opts.listen} answers on every address: give the name browsers use with --name HOST "
                        f"(requests for other names are refused)")


def serve(opts: ServeOptions, out: TextIO | None = None) -> int:
    out = out if out is not None else sys.stderr
    try:
        import uvicorn
    except ImportError:
        raise missing_extra("handctl clinic serve", "uvicorn", "clinic") from None
    from controller.clinic.pages import build_app
    from controller.clinic.web import ClinicConfig
    from controller.model.handfile import load_hand_arg

    host, number = parse_listen(opts.listen)
    db = schema.open_database(opts.db)
    check_exposure(opts, host, db)
    if bool(opts.tls_cert) != bool(opts.tls_key):
        raise UserError("give both --tls-cert and --tls-key")
    hand = load_hand_arg(opts.hand)
    port, rate = resolve_port(opts.port, hand, out)
    files = Path(opts.files) if opts.files else Path(f"{db.target.where}.files" if db.target.dialect.value == "sqlite"
                                                    else "clinic-files")
    (files / "logs").mkdir(parents=True, exist_ok=True)
    scripts = Path(opts.scripts) if opts.scripts else default_scripts()
    if scripts is not None and scripts.is_dir():
        seed_scripts(db, scripts, hand, out)
    db.execute("UPDATE sessions SET running = 0 WHERE running = 1")     # nothing runs before we start one
    done, problems = importer.import_folder(db, files / "logs")
    for line in problems:
        print(f"handctl clinic: note: not imported: {line}", file=out)
    runs = Runs(db, files, hand.source, port, opts.protocol, opts.baud or rate, opts.calibration, opts.sim_faults)
    hosts = sorted({"127.0.0.1", "localhost", "::1", host, *opts.names} - {"0.0.0.0", "::"})
    if host in ("0.0.0.0", "::"):
        hosts = sorted(set(hosts) | set(opts.names))
    cfg = ClinicConfig(db=db, runs=runs, hand=hand, hosts=hosts, loopback=is_loopback(host),
                       secure_cookies=bool(opts.tls_cert) or opts.behind_proxy)
    app = build_app(cfg)
    stop = threading.Event()
    periodic = threading.Thread(target=_import_forever, args=(db, files / "logs", runs, stop), name="clinic-import",
                                daemon=True)
    periodic.start()
    config = uvicorn.Config(app, host=host, port=number, ssl_certfile=opts.tls_cert, ssl_keyfile=opts.tls_key,
                            access_log=False, log_level="warning", timeout_graceful_shutdown=2,
                            proxy_headers=opts.behind_proxy, forwarded_allow_ips="127.0.0.1", server_header=False)
    server = uvicorn.Server(config)
    scheme = "https" if opts.tls_cert else "http"
    shown = f"[{host}]" if ":" in host else host
    print(f"handctl clinic: serving {scheme}://{shown}:{number}/ (database {db.target.describe()}, files {files}, "
          f"hand {hand.source} on {port or 'the built-in emulator'}; {len(done)} logs in the history"
          + ("" if users.count_users(db) else "; no users: open to this machine's browser") + ")", file=out, flush=True)
    got: list[int] = []

    def note(sig: int, _frame: object) -> None:
        got.append(sig)
        server.should_exit = True
    old = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        server.run()
    finally:
        stop.set()
        app.state.closing[0] = True
        if runs.current is not None and not runs.current.ended:
            print("handctl clinic: stopping the running session (ramp to rest)", file=out, flush=True)
        runs.shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
        db.close()
    return 128 + got[0] if got else 0


def _import_forever(db: schema.Database, folder: Path, runs: Runs, stop: threading.Event) -> None:
    """Import logs that appeared or grew (a terminal session, a session that ended after a restart)."""
    while not stop.wait(IMPORT_PERIOD_S):
        running = runs.current.log_file if runs.current is not None and not runs.current.ended else None
        for path in sorted(folder.glob("*.jsonl")):
            if str(path) == running:
                continue
            with contextlib.suppress(UserError):
                importer.import_log(db, path, "clinic")
