"""Schema migrations: numbered SQL files in ``controller/clinic/data/migrations/``, applied in order.

Each file is applied once, in one transaction, and recorded in ``schema_migrations``; opening a
database applies the ones it lacks. A database made by a newer handctl (a version this one does not
know) is refused rather than written with the wrong idea of its tables.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from importlib import resources

from controller.clinic.db import PRIMARY_KEY, Database
from controller.errors import UserError


@dataclass(frozen=True)
class Migration:
    version: int
    name: str
    sql: str

    def statements(self, pk: str) -> list[str]:
        """The file's statements (split at ``;`` ending a line; comments dropped), with ``{pk}`` filled in."""
        lines = [line for line in self.sql.splitlines() if not line.lstrip().startswith("--")]
        text = "\n".join(line.split(" --", 1)[0] for line in lines).replace("{pk}", pk)
        return [s.strip() for s in text.split(";\n") if s.strip().rstrip(";").strip()]


def migrations() -> list[Migration]:
    folder = resources.files("controller.clinic") / "data" / "migrations"
    out = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".sql"):
            number, _, name = entry.name.removesuffix(".sql").partition("_")
            out.append(Migration(int(number), name, entry.read_text(encoding="utf-8")))
    return out


def current_version(db: Database) -> int:
    if "schema_migrations" not in db.tables():
        return 0
    return int(db.value("SELECT COALESCE(MAX(version), 0) AS v FROM schema_migrations") or 0)


def migrate(db: Database) -> list[int]:
    """Apply the migrations the database lacks; the versions applied."""
    known = migrations()
    newest = known[-1].version if known else 0
    db.execute("CREATE TABLE IF NOT EXISTS schema_migrations (version INTEGER PRIMARY KEY, name TEXT NOT NULL, "
               "applied TEXT NOT NULL)")
    have = current_version(db)
    if have > newest:
        raise UserError(f"this clinic database has schema version {have}, newer than this handctl knows ({newest}); "
                        f"upgrade handctl", db.target.describe())
    applied = []
    for m in known:
        if m.version <= have:
            continue
        with db.transaction():
            if (db.value("SELECT COUNT(*) AS n FROM schema_migrations WHERE version = ?", (m.version,)) or 0) > 0:
                continue    # another process applied it meanwhile
            for statement in m.statements(PRIMARY_KEY[db.dialect]):
                db.execute(statement)
            db.execute("INSERT INTO schema_migrations (version, name, applied) VALUES (?, ?, ?)",
                       (m.version, m.name, _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")))
        applied.append(m.version)
    return applied


def open_database(target: str) -> Database:
    """The clinic database at ``target``, migrated to the newest schema."""
    db = Database(target)
    migrate(db)
    return db
