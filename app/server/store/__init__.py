"""Taught positions, programs and settings in one SQLite file.

- ``model``: what is stored (Position, Program; steps are ``app/server/steps.py``) and the one
  check of every value, by pydantic models;
- ``schema``: the file's schema, its migrations, the connection settings;
- ``repository``: ``Store``, the transactions that read and write it;
- ``exchange``: the export / import format.

Durability: the database runs in WAL mode with ``synchronous=FULL``. A process killed at any
moment (kill -9) loses nothing committed even with NORMAL, because the WAL is written before
``commit`` returns and the OS keeps it; FULL additionally fsyncs the WAL on every commit, so a
power cut (the usual way a hobby bench loses power) cannot drop the last few taught positions.
Teach writes happen at human speed, so the extra fsync per commit costs nothing noticeable.
"""

from app.server.steps import STEP_TYPES, WAIT_MAX_S, Step

from .errors import Conflict, Invalid, NotFound, SchemaTooNew, StoreError
from .exchange import (
    EXPORT_FORMAT,
    IMPORT_MAX_POSITIONS,
    IMPORT_MAX_PROGRAMS,
    IMPORT_MAX_STEPS,
)
from .model import (
    ID_MAX,
    LOOPS_MAX,
    N_JOINTS,
    NAME_MAX,
    Position,
    Program,
    clean_joints,
    clean_loops,
    clean_name,
)
from .repository import Store
from .schema import MIGRATIONS, SCHEMA_VERSION, connect, migrate, schema_version

__all__ = [
    "EXPORT_FORMAT",
    "ID_MAX",
    "IMPORT_MAX_POSITIONS",
    "IMPORT_MAX_PROGRAMS",
    "IMPORT_MAX_STEPS",
    "LOOPS_MAX",
    "MIGRATIONS",
    "NAME_MAX",
    "N_JOINTS",
    "SCHEMA_VERSION",
    "STEP_TYPES",
    "WAIT_MAX_S",
    "Conflict",
    "Invalid",
    "NotFound",
    "Position",
    "Program",
    "SchemaTooNew",
    "Step",
    "Store",
    "StoreError",
    "clean_joints",
    "clean_loops",
    "clean_name",
    "connect",
    "migrate",
    "schema_version",
]
