"""The exchange format (``armpendant/1``): export everything taught, import it back.

An export names positions instead of using the file's ids (a step's ``position_id`` becomes
``position``: the position's name), so it can be imported into another store. An import adds or
replaces, never deletes, and is checked whole before the one transaction that writes it.

The store (``repository.Store``) calls in here and hands over what an import needs (its
transaction, its program lookup and writer): this module never imports the store.
"""

from __future__ import annotations

import json
import math
import sqlite3
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

from .errors import Conflict, Invalid
from .model import N_JOINTS, Position, Program, clean_loops, clean_name, clean_position, clean_step

EXPORT_FORMAT = "armpendant/1"


def export_data(positions: list[Position], programs: list[Program]) -> dict[str, Any]:
    """Everything taught, with program steps naming their positions (ids are local)."""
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


FindProgram = Callable[[str], Program | None]
# (conn, name, steps, loops, program_id or None, the position ids that exist) -> Program
WriteProgram = Callable[..., Program]


def import_data(
    data: dict[str, Any],
    *,
    transaction: Callable[[], AbstractContextManager[sqlite3.Connection]],
    find_program: FindProgram,
    write_program: WriteProgram,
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
    ``transaction``, ``find_program`` and ``write_program``: the store's.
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
    with transaction() as conn:
        _import_positions(conn, rows, on_conflict, report["positions"])
        if programs:
            ids = {_nocase(n): i for i, n in conn.execute("SELECT id, name FROM positions")}
            known = set(ids.values())
            for i, item in enumerate(programs):
                where = f"programs[{i}]"
                entry = _program_entry(item, where, ids)
                _import_program(
                    entry,
                    where,
                    on_conflict,
                    known,
                    report["programs"],
                    find_program,
                    lambda *a: write_program(conn, *a),
                )
    return report


def _import_positions(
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


def _program_entry(item: Any, where: str, position_ids: dict[str, int]) -> tuple:
    """(name, loops, steps) of one program of an import, its steps' positions by id."""
    if not isinstance(item, dict):
        raise Invalid(f"{where} must be an object")
    name = clean_name(item.get("name"), where)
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
        steps.append(clean_step(raw, f"{where}.steps[{j}]"))
    return name, loops, steps


def _import_program(
    entry: tuple, where, on_conflict, known, counts, find_program: FindProgram, write
) -> None:
    name, loops, steps = entry
    existing = find_program(name)
    if existing is not None and on_conflict == "skip":
        counts["skipped"] += 1
        return
    if existing is not None and on_conflict == "error":
        raise Conflict(
            f"{where}: a program named {name!r} already exists",
            {"on_conflict": ["replace", "skip"]},
        )
    write(name, steps, loops, existing.id if existing else None, known)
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
    try:
        data = clean_position(item.get("name"), item.get("joints"), item.get("gripper"), where)
    except Invalid:
        # a number past the robot's own limits is reported as such (joint_limit, with the
        # range), as teaching it does, rather than as past the absolute bound of any angle
        joints, gripper = item.get("joints"), item.get("gripper")
        numbers = isinstance(joints, list) and len(joints) == N_JOINTS
        if check_joints and numbers and all(map(_finite, joints)):
            check_joints([float(v) for v in joints], where)
        if check_gripper and _finite(gripper):
            check_gripper(float(gripper), f"{where}.gripper")
        raise
    joints = [float(v) for v in data.joints]
    if check_joints:
        check_joints(joints, where)
    gripper = None if data.gripper is None else float(data.gripper)
    if gripper is not None and check_gripper:
        check_gripper(gripper, f"{where}.gripper")
    return where, data.name, joints, gripper


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _list_field(data: dict, key: str, where: str = "import") -> list:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise Invalid(f"{where}.{key} must be a list")
    return value
