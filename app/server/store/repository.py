"""The store: positions, programs and settings in one SQLite file, each method one transaction.

One connection, guarded by a lock, serves every thread (FastAPI runs sync handlers in a
thread pool). Every change runs in ``BEGIN IMMEDIATE ... COMMIT``: a failed import or a bad
program leaves the file exactly as it was. Values are checked by ``model.py`` before they are
written; the exchange format (export, import) is ``exchange.py``.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from app.server.steps import Step

from . import exchange
from .errors import Conflict, Invalid, NotFound
from .model import (
    Position,
    Program,
    StoredSteps,
    clean_gripper,
    clean_joints,
    clean_loops,
    clean_name,
    clean_step,
    known_id,
)
from .schema import connect, migrate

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
        if known_id(position_id):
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
        gripper = clean_gripper(gripper)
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
                pos.gripper = clean_gripper(gripper)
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
            if known_id(program_id):
                rows = self._read("SELECT id, name, loops FROM programs WHERE id=?", (program_id,))
            if not rows:
                raise NotFound(
                    f"program {program_id} does not exist", {"ids": self._ids("programs")}
                )
            steps = self._read(
                "SELECT type, params FROM program_steps WHERE program_id=? ORDER BY idx",
                (program_id,),
            )
        pid, name, loops = rows[0]
        return Program(pid, name, loops, StoredSteps(steps))

    def step_count(self) -> int:
        """How many program steps the store holds, all programs together."""
        return self._read("SELECT count(*) FROM program_steps")[0][0]

    def program_names(self) -> list[tuple[int, str]]:
        """(id, name) of every program, in id order, without reading their steps."""
        return self._read("SELECT id, name FROM programs ORDER BY id")

    def revision(self) -> tuple:
        """Changes whenever a program or a position is added, changed or deleted: a cheap
        way to follow the store (one small query, however many steps are stored)."""
        programs = self._read("SELECT id, loops, updated FROM programs ORDER BY id")
        positions = self._read(
            "SELECT count(*), coalesce(max(updated), 0), coalesce(sum(id), 0) FROM positions"
        )
        return (tuple(programs), positions[0])

    def program_position_ids(self, program_id: int) -> set[int]:
        """The positions a stored program's steps use (without parsing its steps)."""
        rows = self._read(
            "SELECT DISTINCT position_id FROM program_steps "
            "WHERE program_id=? AND position_id IS NOT NULL",
            (program_id,),
        )
        return {pid for (pid,) in rows}

    def find_program(self, name: str) -> Program | None:
        rows = self._read("SELECT id FROM programs WHERE name=?", (name.strip(),))
        return self.get_program(rows[0][0]) if rows else None

    def save_program(
        self, name: str, steps: Sequence[Step | dict], loops: int = 1, program_id: int | None = None
    ) -> Program:
        """Create (``program_id`` None) or replace a program with its steps, atomically."""
        name, loops = clean_name(name), clean_loops(loops)
        steps = [clean_step(s, f"step {i + 1}") for i, s in enumerate(steps)]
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
            for pid in step.position_ids():
                if pid not in known:
                    raise Invalid(
                        f"step {i + 1}: position {pid} does not exist",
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
                (
                    program_id,
                    i,
                    s.type,
                    _first(s.position_ids()),
                    s.model_dump_json(exclude_none=True),
                )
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

    # export / import (the exchange format: exchange.py) ---------------------------------

    def export_data(self) -> dict[str, Any]:
        """Everything taught, with program steps naming their positions (ids are local)."""
        with self._lock:
            return exchange.export_data(self.list_positions(), self.list_programs())

    def import_data(
        self,
        data: dict[str, Any],
        *,
        on_conflict: str = "error",
        check_joints: Callable[[list[float], str], None] | None = None,
        check_gripper: Callable[[float, str], None] | None = None,
    ) -> dict[str, Any]:
        """Add positions and programs from an export; never deletes (see ``exchange``)."""
        return exchange.import_data(
            data,
            transaction=self._tx,
            find_program=self.find_program,
            write_program=self._write_program,
            on_conflict=on_conflict,
            check_joints=check_joints,
            check_gripper=check_gripper,
        )


def _first(ids: tuple[int, ...]) -> int | None:
    """The position a step row is indexed by (``programs_using``); one per step today."""
    return ids[0] if ids else None
