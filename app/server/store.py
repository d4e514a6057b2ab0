"""Taught positions, programs and settings in one SQLite file.

Durability: the database runs in WAL mode with ``synchronous=FULL``. A process killed at any
moment (kill -9) loses nothing committed even with NORMAL, because the WAL is written before
``commit`` returns and the OS keeps it; FULL additionally fsyncs the WAL on every commit, so a
power cut (the usual way a hobby bench loses power) cannot drop the last few taught positions.
Teach writes happen at human speed, so the extra fsync per commit costs nothing noticeable.

One connection, guarded by a lock, serves every thread (FastAPI runs sync handlers in a
thread pool). Every change runs in ``BEGIN IMMEDIATE ... COMMIT``: a failed import or a bad
program leaves the file exactly as it was.
"""

from __future__ import annotations

import json
import math
import sqlite3
import threading
import time
import unicodedata
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

NAME_MAX = 64
N_JOINTS = 5
STEP_TYPES = ("move", "gripper", "wait")
MOVE_KINDS = ("joint", "linear")
GRIPPER_ACTIONS = ("open", "close")
LOOPS_MAX = 100_000
WAIT_MAX_S = 3600.0
EXPORT_FORMAT = "armpendant/1"


class StoreError(Exception):
    """A refused store operation; ``code``/``allowed`` follow the API error shape."""

    code = "validation"
    status = 422

    def __init__(self, message: str, allowed: Any = None) -> None:
        super().__init__(message)
        self.message = message
        self.allowed = allowed


class NotFound(StoreError):
    code = "not_found"
    status = 404


class Conflict(StoreError):
    code = "conflict"
    status = 409


class Invalid(StoreError):
    code = "validation"
    status = 422


class SchemaTooNew(RuntimeError):
    """The file was written by a newer armpendant; we refuse to guess how to read it."""


@dataclass
class Position:
    id: int
    name: str
    joints: list[float]
    gripper: float | None
    order: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Step:
    """One program step: ``move`` to a position, set the ``gripper``, or ``wait``."""

    type: str
    position_id: int | None = None
    kind: str = "joint"
    speed_percent: float | None = None
    action: str | None = None
    angle: float | None = None
    seconds: float | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.type == "move":
            out: dict[str, Any] = {
                "type": "move",
                "position_id": self.position_id,
                "kind": self.kind,
            }
            if self.speed_percent is not None:
                out["speed_percent"] = self.speed_percent
            return out
        if self.type == "gripper":
            if self.action is not None:
                return {"type": "gripper", "action": self.action}
            return {"type": "gripper", "angle": self.angle}
        return {"type": "wait", "seconds": self.seconds}

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "step") -> Step:
        """Check one step dict (API or import shape) and build it; raises Invalid."""
        kind = data.get("type")
        if kind not in STEP_TYPES:
            raise Invalid(
                f"{where}: type {kind!r} is not one of {', '.join(STEP_TYPES)}",
                {"type": list(STEP_TYPES)},
            )
        if kind == "move":
            return cls._move(data, where)
        if kind == "gripper":
            action, angle = data.get("action"), data.get("angle")
            if (action is None) == (angle is None):
                raise Invalid(
                    f"{where}: a gripper step needs exactly one of action or angle",
                    {"action": list(GRIPPER_ACTIONS), "angle": "degrees"},
                )
            if action is not None and action not in GRIPPER_ACTIONS:
                raise Invalid(
                    f"{where}: gripper action {action!r} is not open or close",
                    {"action": list(GRIPPER_ACTIONS)},
                )
            return cls(
                "gripper",
                action=action,
                angle=None if angle is None else _number(angle, f"{where}: angle"),
            )
        seconds = _number(data.get("seconds"), f"{where}: seconds")
        if not 0 <= seconds <= WAIT_MAX_S:
            raise Invalid(
                f"{where}: wait {seconds} s is outside 0..{WAIT_MAX_S:g}",
                {"seconds": [0, WAIT_MAX_S]},
            )
        return cls("wait", seconds=seconds)

    @classmethod
    def _move(cls, data: dict[str, Any], where: str) -> Step:
        pid = data.get("position_id")
        if not isinstance(pid, int) or isinstance(pid, bool):
            raise Invalid(f"{where}: a move step needs an integer position_id")
        move_kind = data.get("kind") or "joint"
        if move_kind not in MOVE_KINDS:
            raise Invalid(
                f"{where}: move kind {move_kind!r} is not joint or linear",
                {"kind": list(MOVE_KINDS)},
            )
        speed = data.get("speed_percent")
        if speed is not None:
            speed = _number(speed, f"{where}: speed_percent")
            if not 1 <= speed <= 100:
                raise Invalid(
                    f"{where}: speed_percent {speed:g} is outside 1..100",
                    {"speed_percent": [1, 100]},
                )
        return cls("move", position_id=pid, kind=move_kind, speed_percent=speed)


@dataclass
class Program:
    id: int
    name: str
    loops: int
    steps: list[Step] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "loops": self.loops,
            "steps": [s.to_dict() for s in self.steps],
        }


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise Invalid(f"{what} must be a finite number, got {value!r}")
    return float(value)


def clean_name(name: Any, what: str = "name") -> str:
    """Trim and check a name: 1..64 characters after trimming."""
    if not isinstance(name, str):
        raise Invalid(f"{what} must be a string", {"length": [1, NAME_MAX]})
    trimmed = name.strip()
    if not 1 <= len(trimmed) <= NAME_MAX:
        raise Invalid(
            f"{what} must be 1..{NAME_MAX} characters after trimming, got {len(trimmed)}",
            {"length": [1, NAME_MAX]},
        )
    bad = [c for c in trimmed if unicodedata.category(c) in ("Cc", "Cs")]
    if bad:
        raise Invalid(
            f"{what} must not contain control characters or lone surrogates, found {bad[0]!r}",
            {"length": [1, NAME_MAX], "characters": "printable text"},
        )
    return trimmed


ID_MAX = 2**53  # ids are JSON numbers: keep them exact in JavaScript too


def _known_id(value: Any) -> bool:
    """An id SQLite can look up (a bigger int would overflow: it cannot exist anyway)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= ID_MAX


def clean_joints(joints: Any, what: str = "joints") -> list[float]:
    if not isinstance(joints, list | tuple) or len(joints) != N_JOINTS:
        raise Invalid(
            f"{what} must be a list of {N_JOINTS} numbers (degrees)",
            {"joints": f"{N_JOINTS} numbers"},
        )
    prefix = "" if what == "joints" else f"{what}: "
    return [_number(v, f"{prefix}joint {i + 1}") for i, v in enumerate(joints)]


def clean_loops(loops: Any) -> int:
    if isinstance(loops, bool) or not isinstance(loops, int) or not 0 <= loops <= LOOPS_MAX:
        raise Invalid(
            f"loops must be an integer 0..{LOOPS_MAX} (0 = until stopped), got {loops!r}",
            {"loops": [0, LOOPS_MAX]},
        )
    return loops


# --- schema -----------------------------------------------------------------------------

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
    """Open the file with the durability settings described at the top of this module."""
    # a writer waits up to 60 s for another connection's transaction (an import runs in a
    # worker process: seconds for 50,000 positions on a busy machine)
    conn = sqlite3.connect(str(path), isolation_level=None, check_same_thread=False, timeout=60.0)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


# --- the store --------------------------------------------------------------------------

_UNSET: Any = object()


class Store:
    """Positions, programs and settings; every method is one transaction."""

    FILENAME = "armpendant.sqlite3"

    def __init__(self, path: str | Path) -> None:
        path = Path(path)
        if path.is_dir():
            path = path / self.FILENAME
        self.path = path
        self._lock = threading.RLock()
        self._depth = 0
        self._conn = connect(path)
        self.version = migrate(self._conn)

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        """One transaction; nested use joins the outer one (so helpers compose)."""
        with self._lock:
            if self._depth:
                self._depth += 1
                try:
                    yield self._conn
                finally:
                    self._depth -= 1
                return
            self._conn.execute("BEGIN IMMEDIATE")
            self._depth = 1
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            else:
                self._conn.execute("COMMIT")
            finally:
                self._depth = 0

    def _read(self, sql: str, args: Sequence[Any] = ()) -> list[tuple]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    def integrity_check(self) -> str:
        return self._read("PRAGMA integrity_check")[0][0]

    # positions ----------------------------------------------------------------------------

    @staticmethod
    def _position(row: tuple) -> Position:
        pid, name, joints, gripper, order = row
        return Position(pid, name, json.loads(joints), gripper, order)

    _POS_COLS = "id, name, joints, gripper, ord"

    def list_positions(self) -> list[Position]:
        rows = self._read(f"SELECT {self._POS_COLS} FROM positions ORDER BY ord, id")
        return [self._position(r) for r in rows]

    def get_position(self, position_id: int) -> Position:
        rows = []
        if _known_id(position_id):
            rows = self._read(f"SELECT {self._POS_COLS} FROM positions WHERE id=?", (position_id,))
        if not rows:
            raise NotFound(
                f"position {position_id} does not exist", {"ids": self._ids("positions")}
            )
        return self._position(rows[0])

    def find_position(self, name: str) -> Position | None:
        rows = self._read(f"SELECT {self._POS_COLS} FROM positions WHERE name=?", (name.strip(),))
        return self._position(rows[0]) if rows else None

    def _ids(self, table: str) -> list[int]:
        return [r[0] for r in self._read(f"SELECT id FROM {table} ORDER BY id")]

    def _check_name_free(
        self, conn: sqlite3.Connection, table: str, name: str, own_id: int | None = None
    ) -> None:
        row = conn.execute(f"SELECT id, name FROM {table} WHERE name=?", (name,)).fetchone()
        if row is not None and row[0] != own_id:
            kind = table[:-1]
            taken = [r[0] for r in conn.execute(f"SELECT name FROM {table} ORDER BY name")]
            raise Conflict(
                f"a {kind} named {row[1]!r} already exists (id {row[0]}; names ignore case); "
                "pick another name",
                {"taken_names": taken},
            )

    def add_position(
        self, name: str, joints: Sequence[float], gripper: float | None = None
    ) -> Position:
        name, joints = clean_name(name), clean_joints(joints)
        gripper = None if gripper is None else _number(gripper, "gripper")
        with self._tx() as conn:
            return self._insert_position(conn, name, joints, gripper)

    def _insert_position(
        self, conn: sqlite3.Connection, name: str, joints: list[float], gripper: float | None
    ) -> Position:
        self._check_name_free(conn, "positions", name)
        order = conn.execute("SELECT COALESCE(MAX(ord), 0) + 1 FROM positions").fetchone()[0]
        cur = conn.execute(
            "INSERT INTO positions (name, joints, gripper, ord, updated) VALUES (?,?,?,?,?)",
            (name, json.dumps(joints), gripper, order, time.time()),
        )
        return Position(cur.lastrowid, name, joints, gripper, order)

    def update_position(
        self,
        position_id: int,
        *,
        name: str | None = None,
        joints: Sequence[float] | None = None,
        gripper: float | None = _UNSET,
    ) -> Position:
        """Rename and/or edit; ``gripper=None`` clears it, leaving it out keeps it."""
        with self._tx():
            pos = self.get_position(position_id)
            if name is not None:
                pos.name = clean_name(name)
                self._check_name_free(self._conn, "positions", pos.name, position_id)
            if joints is not None:
                pos.joints = clean_joints(joints)
            if gripper is not _UNSET:
                pos.gripper = None if gripper is None else _number(gripper, "gripper")
            self._conn.execute(
                "UPDATE positions SET name=?, joints=?, gripper=?, updated=? WHERE id=?",
                (pos.name, json.dumps(pos.joints), pos.gripper, time.time(), position_id),
            )
            return pos

    def programs_using(self, position_id: int) -> list[str]:
        rows = self._read(
            "SELECT DISTINCT p.name FROM program_steps s JOIN programs p ON p.id = s.program_id "
            "WHERE s.position_id=? ORDER BY p.name",
            (position_id,),
        )
        return [r[0] for r in rows]

    def delete_position(self, position_id: int) -> None:
        with self._tx() as conn:
            pos = self.get_position(position_id)
            users = self.programs_using(position_id)
            if users:
                raise Conflict(
                    f"position {pos.name!r} is used by program(s) "
                    f"{', '.join(users)}; remove it from them first",
                    {"programs": users},
                )
            conn.execute("DELETE FROM positions WHERE id=?", (position_id,))

    def reorder_positions(self, ids: Sequence[int]) -> list[Position]:
        """Put ``ids`` first in that order; positions not listed keep their order after them."""
        with self._tx() as conn:
            existing = [p.id for p in self.list_positions()]
            unknown = [i for i in ids if i not in existing]
            if unknown or len(set(ids)) != len(ids):
                raise Invalid(
                    "reorder needs distinct ids of existing positions"
                    + (f"; unknown: {unknown}" if unknown else "; ids repeat"),
                    {"ids": existing},
                )
            new_order = list(ids) + [i for i in existing if i not in ids]
            conn.executemany(
                "UPDATE positions SET ord=? WHERE id=?",
                [(n + 1, pid) for n, pid in enumerate(new_order)],
            )
        return self.list_positions()

    # programs -----------------------------------------------------------------------------

    def list_programs(self) -> list[Program]:
        ids = self._ids("programs")
        return [self.get_program(i) for i in ids]

    def get_program(self, program_id: int) -> Program:
        with self._lock:
            rows = []
            if _known_id(program_id):
                rows = self._read("SELECT id, name, loops FROM programs WHERE id=?", (program_id,))
            if not rows:
                raise NotFound(
                    f"program {program_id} does not exist", {"ids": self._ids("programs")}
                )
            steps = self._read(
                "SELECT params FROM program_steps WHERE program_id=? ORDER BY idx", (program_id,)
            )
        pid, name, loops = rows[0]
        return Program(pid, name, loops, [Step(**json.loads(s[0])) for s in steps])

    def find_program(self, name: str) -> Program | None:
        rows = self._read("SELECT id FROM programs WHERE name=?", (name.strip(),))
        return self.get_program(rows[0][0]) if rows else None

    def save_program(
        self, name: str, steps: Sequence[Step | dict], loops: int = 1, program_id: int | None = None
    ) -> Program:
        """Create (``program_id`` None) or replace a program with its steps, atomically."""
        name, loops = clean_name(name), clean_loops(loops)
        steps = [
            s if isinstance(s, Step) else Step.from_dict(s, f"step {i + 1}")
            for i, s in enumerate(steps)
        ]
        with self._tx() as conn:
            return self._write_program(conn, name, steps, loops, program_id)

    def _write_program(
        self,
        conn: sqlite3.Connection,
        name: str,
        steps: list[Step],
        loops: int,
        program_id: int | None,
        known: set[int] | None = None,
    ) -> Program:
        if program_id is not None:
            self.get_program(program_id)
        self._check_name_free(conn, "programs", name, program_id)
        if known is None:
            known = set(self._ids("positions"))
        for i, step in enumerate(steps):
            if step.type == "move" and step.position_id not in known:
                raise Invalid(
                    f"step {i + 1}: position {step.position_id} does not exist",
                    {"position_ids": sorted(known)},
                )
        now = time.time()
        if program_id is None:
            program_id = conn.execute(
                "INSERT INTO programs (name, loops, updated) VALUES (?,?,?)", (name, loops, now)
            ).lastrowid
        else:
            conn.execute(
                "UPDATE programs SET name=?, loops=?, updated=? WHERE id=?",
                (name, loops, now, program_id),
            )
            conn.execute("DELETE FROM program_steps WHERE program_id=?", (program_id,))
        conn.executemany(
            "INSERT INTO program_steps (program_id, idx, type, position_id, params) "
            "VALUES (?,?,?,?,?)",
            [
                (program_id, i, s.type, s.position_id, json.dumps(asdict(s)))
                for i, s in enumerate(steps)
            ],
        )
        return Program(program_id, name, loops, steps)

    def delete_program(self, program_id: int) -> None:
        with self._tx() as conn:
            self.get_program(program_id)
            conn.execute("DELETE FROM programs WHERE id=?", (program_id,))

    # settings -----------------------------------------------------------------------------

    def get_setting(self, key: str, default: Any = None) -> Any:
        rows = self._read("SELECT value FROM settings WHERE key=?", (key,))
        return json.loads(rows[0][0]) if rows else default

    def set_setting(self, key: str, value: Any) -> None:
        with self._tx() as conn:
            conn.execute(
                "INSERT INTO settings (key, value) VALUES (?, ?) "
                "ON CONFLICT(key) DO UPDATE SET value=excluded.value",
                (key, json.dumps(value)),
            )

    # export / import ----------------------------------------------------------------------

    def export_data(self) -> dict[str, Any]:
        """Everything taught, with program steps naming their positions (ids are local)."""
        with self._lock:
            positions = self.list_positions()
            programs = self.list_programs()
        names = {p.id: p.name for p in positions}
        out_programs = []
        for prog in programs:
            steps = []
            for s in prog.steps:
                d = s.to_dict()
                if s.type == "move":
                    del d["position_id"]
                    d["position"] = names[s.position_id]
                steps.append(d)
            out_programs.append({"name": prog.name, "loops": prog.loops, "steps": steps})
        return {
            "format": EXPORT_FORMAT,
            "positions": [
                {"name": p.name, "joints": p.joints, "gripper": p.gripper} for p in positions
            ],
            "programs": out_programs,
        }

    def import_data(
        self,
        data: dict[str, Any],
        *,
        on_conflict: str = "error",
        check_joints: Callable[[list[float], str], None] | None = None,
        check_gripper: Callable[[float, str], None] | None = None,
    ) -> dict[str, Any]:
        """Add positions and programs from an export; never deletes anything.

        ``on_conflict`` decides what happens to a name that already exists: ``error`` refuses
        the whole import, ``replace`` overwrites that entry, ``skip`` keeps the existing one.
        Everything is checked before the one transaction that writes it: any error leaves the
        store untouched. ``check_joints(joints, where)`` / ``check_gripper(angle, where)`` may
        raise to refuse positions (e.g. the robot's limits). Linear in the size of the import:
        one query for the existing names, one ``executemany`` per kind of write.
        """
        if on_conflict not in ("error", "replace", "skip"):
            raise Invalid(
                f"on_conflict {on_conflict!r} is not error, replace or skip",
                {"on_conflict": ["error", "replace", "skip"]},
            )
        if not isinstance(data, dict):
            raise Invalid("import needs an object with positions and programs lists")
        fmt = data.get("format", EXPORT_FORMAT)
        if fmt != EXPORT_FORMAT:
            raise Invalid(
                f"format {fmt!r} is not supported; this server reads {EXPORT_FORMAT!r} "
                "(or no format field)",
                {"format": [EXPORT_FORMAT]},
            )
        positions = _list_field(data, "positions")
        programs = _list_field(data, "programs")
        _check_import_size(positions, programs)
        rows = [
            _import_position(item, f"positions[{i}]", check_joints, check_gripper)
            for i, item in enumerate(positions)
        ]
        report = {
            "positions": {"added": 0, "replaced": 0, "skipped": 0},
            "programs": {"added": 0, "replaced": 0, "skipped": 0},
        }
        with self._tx() as conn:
            self._import_positions(conn, rows, on_conflict, report["positions"])
            if programs:
                ids = {_nocase(n): i for i, n in conn.execute("SELECT id, name FROM positions")}
                known = set(ids.values())
                for i, item in enumerate(programs):
                    where = f"programs[{i}]"
                    self._import_program(
                        conn, item, where, on_conflict, ids, known, report["programs"]
                    )
        return report

    def _import_positions(
        self,
        conn: sqlite3.Connection,
        rows: list[tuple[str, str, list[float], float | None]],
        on_conflict: str,
        counts: dict[str, int],
    ) -> None:
        existing = {_nocase(n): i for i, n in conn.execute("SELECT id, name FROM positions")}
        new: dict[str, tuple[str, list[float], float | None]] = {}
        updates: dict[int, tuple[list[float], float | None]] = {}
        for where, name, joints, gripper in rows:
            key = _nocase(name)
            taken = key in existing or key in new
            if taken and on_conflict == "error":
                raise Conflict(
                    f"{where}: a position named {name!r} already exists",
                    {"on_conflict": ["replace", "skip"]},
                )
            if taken and on_conflict == "skip":
                counts["skipped"] += 1
            elif key in existing:
                updates[existing[key]] = (joints, gripper)
                counts["replaced"] += 1
            elif key in new:  # a name repeated inside the import: the later entry wins
                new[key] = (new[key][0], joints, gripper)
                counts["replaced"] += 1
            else:
                new[key] = (name, joints, gripper)
                counts["added"] += 1
        now = time.time()
        if updates:
            conn.executemany(
                "UPDATE positions SET joints=?, gripper=?, updated=? WHERE id=?",
                [(json.dumps(q), g, now, pid) for pid, (q, g) in updates.items()],
            )
        if new:
            first = conn.execute("SELECT COALESCE(MAX(ord), 0) + 1 FROM positions").fetchone()[0]
            conn.executemany(
                "INSERT INTO positions (name, joints, gripper, ord, updated) VALUES (?,?,?,?,?)",
                [
                    (name, json.dumps(q), g, first + k, now)
                    for k, (name, q, g) in enumerate(new.values())
                ],
            )

    def _import_program(self, conn, item, where, on_conflict, position_ids, known, counts) -> None:
        if not isinstance(item, dict):
            raise Invalid(f"{where} must be an object")
        name = clean_name(item.get("name"), f"{where}.name")
        loops = clean_loops(item.get("loops", 1))
        steps = []
        for j, raw in enumerate(_list_field(item, "steps", where)):
            if not isinstance(raw, dict):
                raise Invalid(f"{where}.steps[{j}] must be an object")
            raw = dict(raw)
            if raw.get("type") == "move" and "position" in raw:
                ref = clean_name(raw.pop("position"), f"{where}.steps[{j}].position")
                pid = position_ids.get(_nocase(ref))
                if pid is None:
                    raise Invalid(f"{where}.steps[{j}]: no position named {ref!r}")
                raw["position_id"] = pid
            steps.append(Step.from_dict(raw, f"{where}.steps[{j}]"))
        existing = self.find_program(name)
        if existing is not None and on_conflict == "skip":
            counts["skipped"] += 1
            return
        if existing is not None and on_conflict == "error":
            raise Conflict(
                f"{where}: a program named {name!r} already exists",
                {"on_conflict": ["replace", "skip"]},
            )
        self._write_program(conn, name, steps, loops, existing.id if existing else None, known)
        counts["replaced" if existing else "added"] += 1


# Limits of one import: far above any real bench (a few hundred positions), low enough that
# an import is checked and written in about a second.
IMPORT_MAX_POSITIONS = 50_000
IMPORT_MAX_PROGRAMS = 1_000
IMPORT_MAX_STEPS = 200_000  # all programs together


def _check_import_size(positions: list, programs: list) -> None:
    steps = sum(
        len(p["steps"])
        for p in programs
        if isinstance(p, dict) and isinstance(p.get("steps"), list)
    )
    for what, n, limit in (
        ("positions", len(positions), IMPORT_MAX_POSITIONS),
        ("programs", len(programs), IMPORT_MAX_PROGRAMS),
        ("program steps", steps, IMPORT_MAX_STEPS),
    ):
        if n > limit:
            raise Invalid(
                f"the import has {n} {what}; at most {limit} are accepted in one import "
                "(split it into several)",
                {
                    "max_positions": IMPORT_MAX_POSITIONS,
                    "max_programs": IMPORT_MAX_PROGRAMS,
                    "max_steps": IMPORT_MAX_STEPS,
                },
            )


def _nocase(name: str) -> str:
    """The key SQLite's NOCASE compares by: ASCII letters folded, nothing else."""
    return name.translate(_ASCII_LOWER)


_ASCII_LOWER = str.maketrans("ABCDEFGHIJKLMNOPQRSTUVWXYZ", "abcdefghijklmnopqrstuvwxyz")


def _import_position(
    item: Any,
    where: str,
    check_joints: Callable[[list[float], str], None] | None,
    check_gripper: Callable[[float, str], None] | None,
) -> tuple[str, str, list[float], float | None]:
    """Check one imported position: (where, name, joints, gripper); raises Invalid."""
    if not isinstance(item, dict):
        raise Invalid(f"{where} must be an object")
    name = clean_name(item.get("name"), f"{where}.name")
    joints = clean_joints(item.get("joints"), f"{where}.joints")
    if check_joints:
        check_joints(joints, where)
    gripper = item.get("gripper")
    if gripper is not None:
        gripper = _number(gripper, f"{where}.gripper")
        if check_gripper:
            check_gripper(gripper, f"{where}.gripper")
    return where, name, joints, gripper


def _list_field(data: dict, key: str, where: str = "import") -> list:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise Invalid(f"{where}.{key} must be a list")
    return value
