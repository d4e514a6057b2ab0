"""CPU-heavy request work in separate processes, away from the event loop and its GIL.

A pure-Python IK that has to prove a target out of reach, or the parse and check of a
20,000-position import, would hold the GIL in a worker thread for long stretches (a JSON
parse is one uninterruptible call): the state stream and an E-stop from another client would
wait. Here they run in a small pool of spawned processes at a lower CPU priority, so on a
busy machine the server itself is scheduled first. An import writes the SQLite file from its
process (WAL lets the server keep reading; the server's own writes wait in their threads).

Jobs return plain tuples, never raise: ``("ok", value)``, ``("refused", code, message,
allowed, status)`` or ``("invalid", errors)`` (a request-body validation error).
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from functools import lru_cache
from pathlib import Path
from typing import Any

from fastapi.exceptions import RequestValidationError

from .errors import Refusal

WORKERS = 2  # an import and an IK side by side
NICE = 3


PARENT_POLL_S = 0.5


def _init(nice: int) -> None:
    with contextlib.suppress(OSError):  # not allowed here: run at the normal priority
        os.nice(nice)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _exit_with_parent(parent: int) -> None:
    """A server killed outright (SIGKILL, the OOM killer) cannot shut its pool down: each
    process leaves by itself once it is no longer the server's child."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(0)


@lru_cache(maxsize=8)
def _robot(spec: tuple) -> Any:
    """``spec``: (robot file or None for the shipped arm, the bring-up's narrowing as
    ``(limits, gripper_open, gripper_closed)`` or None): the robot the server enforces."""
    import kinematics

    from .bringup import narrow

    robot_file, narrowing = spec
    robot = kinematics.load_robot(robot_file) if robot_file else kinematics.default_robot()
    return robot if narrowing is None else narrow(robot, narrowing)


def _refused(exc: Any) -> tuple:
    return ("refused", exc.code, exc.message, exc.allowed, exc.status)


def ik_job(spec: tuple, position: list[float], kw: dict, zones=None) -> tuple:
    """``POST /ik``'s answer, computed in a pool process; each solution checked against the
    keep-out ``zones`` (the server's, which the settings may have set)."""
    from .ik_answer import ik_answer
    from .zones import Guard

    robot = _robot(spec)
    guard = Guard(robot, zones) if zones is not None else None
    try:
        return ("ok", ik_answer(robot.solve, position, kw, guard))
    except Refusal as exc:
        return _refused(exc)


def import_job(spec: tuple, db_path: str, raw: bytes) -> tuple:
    """``POST /import``: parse and check the body, then write it in one transaction."""
    from pydantic import ValidationError

    from .checks import check_gripper, check_joints
    from .store import Store, StoreError
    from .transfer import ImportIn

    try:
        body = ImportIn.model_validate_json(raw or b"{}")
    except ValidationError as exc:
        errors = exc.errors(include_url=False, include_context=False, include_input=False)
        return ("invalid", [{**e, "loc": ("body", *e["loc"])} for e in errors])
    robot = _robot(spec)
    data: dict[str, Any] = {"positions": body.positions, "programs": body.programs}
    if body.format is not None:
        data["format"] = body.format
    store = Store(db_path)
    try:
        report = store.import_data(
            data,
            on_conflict=body.on_conflict,
            check_joints=lambda q, where: check_joints(robot, q, where),
            check_gripper=lambda g, where: check_gripper(robot, g, where),
        )
        return ("ok", report)
    except (StoreError, Refusal) as exc:
        return _refused(exc)
    finally:
        store.close()


def _read_programs(store: Any) -> Any:
    return [p.to_dict() for p in store.list_programs()]


def _read_program(store: Any, program_id: int) -> Any:
    return store.get_program(program_id).to_dict()


def _read_export(store: Any) -> Any:
    return store.export_data()


STORE_READS = {"programs": _read_programs, "program": _read_program, "export": _read_export}


def store_json_job(spec: tuple, db_path: str, read: str, *args: Any) -> tuple:
    """A big read of the store (``STORE_READS``) rendered as JSON bytes in a pool process:
    the step objects of 100,000 steps, built in a thread of the server, set off garbage
    collections that held the GIL 300-400 ms."""
    from .bodies import dumps
    from .store import Store, StoreError

    store = Store(db_path)
    try:
        return ("ok", dumps(STORE_READS[read](store, *args)).encode())
    except StoreError as exc:
        return _refused(exc)
    finally:
        store.close()


def timeline_job(
    spec: tuple, db_path: str, program_id: int, start: dict[str, Any], settings: Any
) -> tuple:
    """``GET /programs/{id}/timeline``: one pass of the program planned from ``start``
    (joints, gripper, percent) with the server's ``settings`` (its speed caps)."""
    from .store import Store, StoreError
    from .timeline import program_timeline

    store = Store(db_path)
    try:
        program = store.get_program(program_id)
        used = store.program_position_ids(program_id)
        positions = {p.id: p for p in store.list_positions() if p.id in used}
    except StoreError as exc:
        return _refused(exc)
    finally:
        store.close()
    robot = _robot(spec)
    return (
        "ok",
        program_timeline(
            robot,
            program.steps,
            positions,
            start["joints"],
            start["gripper"],
            start["percent"],
            settings,
        ),
    )


class ComputePool:
    """The process pool; processes start on first use (about a second), then stay."""

    def __init__(self, robot_file: str | Path | None = None, workers: int = WORKERS) -> None:
        self.robot_file = str(robot_file) if robot_file else None
        # the bring-up's BringUp.narrowing, once it exists: the pool enforces it too
        self.narrowing: Callable[[], tuple] | None = None
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=multiprocessing.get_context("spawn"),  # no fork of a threaded server
                initializer=_init,
                initargs=(NICE,),
            )
        return self._pool

    async def run(self, job, *args: Any) -> Any:
        """Run ``job(spec, *args)`` in a pool process (``spec``: the robot, see ``_robot``);
        its refusal is raised here."""
        loop = asyncio.get_running_loop()
        spec = (self.robot_file, self.narrowing() if self.narrowing is not None else None)
        try:
            result = await loop.run_in_executor(self._executor(), job, spec, *args)
        except BrokenProcessPool:  # a worker died (killed, out of memory): start afresh
            pool, self._pool = self._pool, None
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
            raise Refusal(
                "worker_failed",
                "the worker process computing this request died; nothing was changed, "
                "send it again",
                status=503,
            ) from None
        if result[0] == "ok":
            return result[1]
        if result[0] == "invalid":
            raise RequestValidationError(result[1])
        _, code, message, allowed, status = result
        raise Refusal(code, message, allowed, status=status)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
