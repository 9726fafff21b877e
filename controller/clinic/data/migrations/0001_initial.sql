-- The clinic's first schema. {pk} is the id column as the engine writes it (controller/clinic/db.py).
-- Times are ISO 8601 text in UTC, days ISO dates; flags are 0/1 integers (both engines take them).

CREATE TABLE users (
    id {pk},
    name TEXT NOT NULL UNIQUE,
    password TEXT NOT NULL,              -- scrypt$N$r$p$salt$hash (controller/clinic/security.py)
    admin INTEGER NOT NULL DEFAULT 0,
    disabled INTEGER NOT NULL DEFAULT 0,
    failures INTEGER NOT NULL DEFAULT 0, -- failed logins in a row
    locked_until REAL NOT NULL DEFAULT 0,
    created TEXT NOT NULL
);

-- A login: the cookie holds a random token, the database only its hash.
CREATE TABLE logins (
    token_hash TEXT PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    csrf TEXT NOT NULL,
    created REAL NOT NULL,
    seen REAL NOT NULL,
    expires REAL NOT NULL
);

CREATE TABLE patients (
    id {pk},
    code TEXT NOT NULL UNIQUE,           -- the profile's patient: identifier, the one thing logs carry
    name TEXT NOT NULL DEFAULT '',       -- personal data: kept here only
    notes TEXT NOT NULL DEFAULT '',
    archived INTEGER NOT NULL DEFAULT 0,
    created TEXT NOT NULL,
    updated TEXT NOT NULL
);

-- Every version of a patient's profile; the newest is the one in force.
CREATE TABLE profiles (
    id {pk},
    patient_id INTEGER NOT NULL REFERENCES patients(id),
    yaml TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    created TEXT NOT NULL,
    author TEXT NOT NULL
);
CREATE INDEX profiles_patient ON profiles(patient_id, id);

CREATE TABLE scripts (
    id {pk},
    name TEXT NOT NULL,
    description TEXT NOT NULL DEFAULT '',
    yaml TEXT NOT NULL,
    sha256 TEXT NOT NULL UNIQUE,
    archived INTEGER NOT NULL DEFAULT 0,
    created TEXT NOT NULL
);

CREATE TABLE programs (
    id {pk},
    patient_id INTEGER NOT NULL REFERENCES patients(id),
    title TEXT NOT NULL,
    start_day TEXT NOT NULL,
    weeks INTEGER NOT NULL,
    notes TEXT NOT NULL DEFAULT '',
    active INTEGER NOT NULL DEFAULT 1,
    created TEXT NOT NULL
);
CREATE INDEX programs_patient ON programs(patient_id);

-- One prescribed script: how often, in which weeks of the program (the progression).
CREATE TABLE program_items (
    id {pk},
    program_id INTEGER NOT NULL REFERENCES programs(id) ON DELETE CASCADE,
    script_id INTEGER NOT NULL REFERENCES scripts(id),
    per_week INTEGER NOT NULL,
    from_week INTEGER NOT NULL,
    to_week INTEGER NOT NULL,
    position INTEGER NOT NULL DEFAULT 0
);

-- One session log, summarized (the log stays the source of truth; log_key is its first line's sha256).
CREATE TABLE sessions (
    id {pk},
    log_key TEXT NOT NULL UNIQUE,
    log_path TEXT NOT NULL,
    log_bytes INTEGER NOT NULL,
    patient_id INTEGER NOT NULL REFERENCES patients(id),
    started TEXT NOT NULL,
    day TEXT NOT NULL,
    script TEXT NOT NULL,
    script_sha256 TEXT NOT NULL,
    profile_sha256 TEXT NOT NULL,
    planned_reps INTEGER NOT NULL,
    reps_done INTEGER NOT NULL,
    ending TEXT NOT NULL,
    reversals INTEGER NOT NULL,
    pauses INTEGER NOT NULL,
    session_s REAL NOT NULL,
    runs INTEGER NOT NULL,
    running INTEGER NOT NULL DEFAULT 0,
    pain INTEGER,
    comment TEXT NOT NULL DEFAULT '',
    imported TEXT NOT NULL
);
CREATE INDEX sessions_patient ON sessions(patient_id, started);

-- The ROM a session reached per joint (lowest and highest angle over its reps, from feedback).
CREATE TABLE session_rom (
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    joint TEXT NOT NULL,
    lo REAL NOT NULL,
    hi REAL NOT NULL,
    PRIMARY KEY (session_id, joint)
);

-- A pain score or comment the therapist tapped for one rep.
CREATE TABLE rep_notes (
    id {pk},
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    rep_index INTEGER NOT NULL,
    pain INTEGER,
    comment TEXT NOT NULL DEFAULT '',
    created TEXT NOT NULL,
    author TEXT NOT NULL
);
CREATE INDEX rep_notes_session ON rep_notes(session_id);

-- Who started, stopped and edited what.
CREATE TABLE audit (
    id {pk},
    at TEXT NOT NULL,
    who TEXT NOT NULL,
    action TEXT NOT NULL,
    what TEXT NOT NULL,
    detail TEXT NOT NULL DEFAULT ''
);
