"""`handctl clinic serve|import|history|backup|user`: the rehab trainer for a hand therapist (docs/clinic.md).

``serve`` is the web app (the ``[clinic]`` extra); the others are its contracts for scripts and
tests and need nothing beyond handctl itself: ``import`` reads session logs into the database
(idempotent), ``history --json`` prints a patient's sessions oldest first, ``backup`` copies the
database while it is in use, ``user`` adds users, changes passwords and disables them.
"""
from __future__ import annotations

import argparse
import getpass
import json
import sys
from typing import Any

from controller.errors import UserError

DEFAULT_DB = "clinic.db"

EPILOG = """\
examples:
  handctl clinic serve --db clinic.db                                # http://127.0.0.1:8600/ on the emulator
  handctl clinic serve --db clinic.db --port /dev/ttyUSB0 --hand configs/hand.yaml
  handctl clinic user add anna --db clinic.db                        # asks for the password twice
  handctl clinic serve --db clinic.db --listen 0.0.0.0:8600 --name clinic.example --tls-cert c.pem --tls-key k.pem
  handctl clinic import --db clinic.db logs/*.jsonl
  handctl clinic history --db clinic.db --patient post-surgery --json
  handctl clinic backup --db clinic.db --out backups/clinic-2026-01-01.db
exit codes: 0 ok, 1 bad input, 2 usage; serve: 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP (after the session is at rest)"""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("clinic", help="the web clinic: patients, programs, live sessions, history, reports",
                              description="A clinic for the rehab trainer: patients and profiles, programs, sessions "
                                          "on the hand with a live view, history and progress, reports.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="clinic_command", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])

    s = sub.add_parser("serve", help="serve the clinic's web app (needs the [clinic] extra)")
    _db(s)
    s.add_argument("--listen", default="127.0.0.1:8600", metavar="HOST:PORT",
                   help="address to serve on (default 127.0.0.1:8600; any other needs users and TLS or --behind-proxy)")
    s.add_argument("--hand", help="hand config (default: configs/hand.yaml)")
    s.add_argument("--port", metavar="P|auto", help="serial port of the hand's bus, or auto (the port the hand's "
                                                    "servos answer on); default: the built-in emulator")
    s.add_argument("--protocol", choices=("dynamixel", "feetech"), help="servo protocol (default: the hand's bus)")
    s.add_argument("--baud", type=int, help="baud rate (default: the hand's bus)")
    s.add_argument("--calibration", help="calibration file (default: the one the hand config names)")
    s.add_argument("--files", metavar="DIR", help="folder for session logs and the profiles and scripts they ran "
                                                  "(default: DB.files beside the database)")
    s.add_argument("--scripts", metavar="DIR", help="session scripts to offer (default: the shipped sessions/)")
    s.add_argument("--tls-cert", metavar="FILE", help="TLS certificate (PEM) for https")
    s.add_argument("--tls-key", metavar="FILE", help="TLS private key (PEM)")
    s.add_argument("--behind-proxy", action="store_true",
                   help="a reverse proxy on this machine terminates TLS and forwards here (cookies marked Secure)")
    s.add_argument("--name", action="append", default=[], metavar="HOST",
                   help="a host name browsers use for the clinic (repeatable; loopback names are always allowed)")
    s.add_argument("--sim-faults", metavar="SPEC", help="built-in emulator only: inject faults (as `session`)")
    s.set_defaults(func=run_serve)

    i = sub.add_parser("import", help="import session logs (idempotent: the same log twice is one session)")
    _db(i)
    i.add_argument("logs", metavar="LOG", nargs="+", help="session logs (JSONL) of `handctl session` or the clinic")
    i.set_defaults(func=run_import)

    h = sub.add_parser("history", help="a patient's sessions, oldest first")
    _db(h)
    h.add_argument("--patient", required=True, metavar="ID", help="the patient's code (the log's `patient`)")
    h.add_argument("--json", action="store_true", help="print the JSON contract (docs/clinic.md)")
    h.set_defaults(func=run_history)

    b = sub.add_parser("backup", help="a consistent copy of the SQLite database, also while the clinic runs")
    _db(b)
    b.add_argument("--out", required=True, metavar="FILE", help="the new backup file (never replaced)")
    b.set_defaults(func=run_backup)

    u = sub.add_parser("user", help="add a user, change a password, disable a user")
    u.add_argument("action", choices=("add", "passwd", "disable"))
    u.add_argument("name", metavar="NAME")
    _db(u)
    u.add_argument("--admin", action="store_true", help="add: the user may read the audit log")
    u.add_argument("--password-stdin", action="store_true", help="read the password from the first line of stdin")
    u.set_defaults(func=run_user)


def _db(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", default=DEFAULT_DB, metavar="FILE",
                   help=f"the clinic database: a SQLite file (default {DEFAULT_DB}) or postgresql://...")


def run_serve(args: argparse.Namespace) -> int:
    from controller.clinic.server import ServeOptions, serve

    if args.baud is not None and args.baud <= 0:
        raise UserError(f"--baud must be > 0, got {args.baud}")
    return serve(ServeOptions(db=args.db, listen=args.listen, hand=args.hand, port=args.port, protocol=args.protocol,
                              baud=args.baud, calibration=args.calibration, files=args.files, scripts=args.scripts,
                              tls_cert=args.tls_cert, tls_key=args.tls_key, behind_proxy=args.behind_proxy,
                              names=list(args.name), sim_faults=args.sim_faults))


def run_import(args: argparse.Namespace) -> int:
    from controller.clinic.importer import import_log
    from controller.clinic.schema import open_database

    db = open_database(args.db)
    failed = 0
    try:
        for path in args.logs:
            try:
                done = import_log(db, path, "import")
            except UserError as err:
                print(f"handctl: {err}" if err.file is None else str(err), file=sys.stderr)
                failed += 1
                continue
            what = ("new session" if done.created else "unchanged" if done.unchanged else "updated")
            print(f"handctl: {path}: {what} {done.session_id} for patient {done.patient}"
                  + (" (a new patient)" if done.patient_created else ""), file=sys.stderr)
    finally:
        db.close()
    return 1 if failed else 0


def run_history(args: argparse.Namespace) -> int:
    from controller.clinic.history import history_json
    from controller.clinic.schema import open_database

    db = open_database(args.db)
    try:
        data = history_json(db, args.patient)
    finally:
        db.close()
    if args.json:
        print(json.dumps(data, indent=1))
        return 0
    print(f"patient {data['patient']}: {len(data['sessions'])} sessions")
    for s in data["sessions"]:
        print(f"  {s['started']}  {s['script']:20s} {s['reps_done']:4d}/{s['planned_reps']:<4d} {s['ending']:10s} "
              f"reversals {s['reversals']}")
    return 0


def run_backup(args: argparse.Namespace) -> int:
    from controller.clinic.schema import open_database

    db = open_database(args.db)
    try:
        db.backup(args.out)
    finally:
        db.close()
    print(f"handctl: backed {args.db} up to {args.out}", file=sys.stderr)
    return 0


def _password(args: argparse.Namespace) -> str:
    if args.password_stdin:
        line = sys.stdin.readline()
        return line.rstrip("\r\n")
    first = getpass.getpass(f"password for {args.name}: ")
    if getpass.getpass("again: ") != first:
        raise UserError("the two passwords differ")
    return first


def run_user(args: argparse.Namespace) -> int:
    from controller.clinic import users
    from controller.clinic.schema import open_database

    db = open_database(args.db)
    try:
        if args.action == "add":
            users.add_user(db, args.name, _password(args), admin=args.admin)
        elif args.action == "passwd":
            users.set_password(db, args.name, _password(args))
        else:
            users.disable_user(db, args.name)
    finally:
        db.close()
    print(f"handctl: user {args.name}: {args.action} done", file=sys.stderr)
    return 0
