"""The SQLite file: its schema, the migrations that bring an older file up to date, and the
connection settings (durability: see ``app/server/store/__init__.py``).

Saved data is never rewritten by a version change: ``MIGRATIONS`` only ever gains entries, each
applied once, atomically, and recorded in ``schema_version``; a file from a newer armpendant
is refused rather than guessed at.
"""

from __future__ import annotations

import sqlite3
import time
from pathlib import Path

from .errors import SchemaTooNew

_V1 = """
CREATE TABLE positions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE COLLATE NOCASE,
    joints TEXT NOT NULL,
    gripper REAL,
    ord INTEGER NOT NULL,
    updated REAL NOT NULL
);
CREATE TABLE programs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    name TEXT NOT NULL UNIQUE COLLATE NOCASE,
    loops INTEGER NOT NULL DEFAULT 1,
    updated REAL NOT NULL
);
CREATE TABLE program_steps (
    program_id INTEGER NOT NULL REFERENCES programs(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    type TEXT NOT NULL,
    position_id INTEGER REFERENCES positions(id),
    params TEXT NOT NULL,
    PRIMARY KEY (program_id, idx)
);
CREATE TABLE settings (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""

# v2: "which programs use position N" is asked on every delete; index it.
_V2 = "CREATE INDEX program_steps_position ON program_steps(position_id);"

# MIGRATIONS[i] takes the schema from version i to version i + 1. Append, never edit.
# (A step's ``params`` is its JSON; rows of v1/v2 files carry every field of every step type,
# unused ones null: ``steps.step_from_row`` reads both shapes, so no migration was needed.)
MIGRATIONS: tuple[str, ...] = (_V1, _V2)
SCHEMA_VERSION = len(MIGRATIONS)


def schema_version(conn: sqlite3.Connection) -> int:
    row = conn.execute(
        "SELECT name FROM sqlite_master WHERE type='table' AND name='schema_version'"
    ).fetchone()
    if row is None:
        return 0
    return conn.execute("SELECT COALESCE(MAX(version), 0) FROM schema_version").fetchone()[0]


def migrate(conn: sqlite3.Connection, target: int = SCHEMA_VERSION) -> int:
    """Apply the missing migrations up to ``target``, each atomically; returns the version."""
    conn.execute("BEGIN IMMEDIATE")
    try:
        conn.execute(
            "CREATE TABLE IF NOT EXISTS schema_version "
            "(version INTEGER PRIMARY KEY, applied REAL NOT NULL)"
        )
        current = schema_version(conn)
        if current > SCHEMA_VERSION:
            raise SchemaTooNew(
                f"database schema v{current} is newer than this program's "
                f"v{SCHEMA_VERSION}; upgrade armpendant"
            )
        for version in range(current + 1, target + 1):
            for statement in MIGRATIONS[version - 1].split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.execute("INSERT INTO schema_version VALUES (?, ?)", (version, time.time()))
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    return schema_version(conn)


def connect(path: str | Path) -> sqlite3.Connection:
    """Open the file in WAL mode with ``synchronous=FULL`` and foreign keys on."""
    # a writer waits up to 60 s for another connection's transaction (an import runs in a
    # worker process: seconds for 50,000 positions on a busy machine)
    conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False, timeout=60.0)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn
