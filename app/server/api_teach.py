"""REST for teach and replay: positions, programs, the running program, export and import.

The app factory puts the controller, store, runner and robot on ``app.state``. Store calls run
in the thread pool (each is one SQLite transaction with an fsync); store refusals become the
API's ``{"error": {...}}`` with the same code. Big bodies (an import, the position list with
its FK, an export) are parsed, computed and rendered in a worker thread too (``bodies.py``):
the event loop only moves bytes. Every change needs control
(``controller.check_control``), as the rest of the API does.
"""

from __future__ import annotations

import inspect
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import PlainTextResponse, Response
from pydantic import Field
from starlette.concurrency import run_in_threadpool

from app.server.api_common import StrictBody, client_seen
from app.server.bodies import body_schema, json_off_loop, read_capped
from app.server.checks import check_gripper, check_joints
from app.server.compute import STORE_READS, import_job, store_json_job, timeline_job
from app.server.errors import Refusal
from app.server.programs import ProgramRunner
from app.server.script_export import program_script, script_ident
from app.server.security import check_client_id
from app.server.steps import StepIn, StepInvalid, check_steps, linear_target
from app.server.store import ID_MAX, LOOPS_MAX, Position, Store, StoreError
from app.server.transfer import IMPORT_MAX_BYTES, ImportIn
from app.server.values import Angle, Joints
from app.server.values import Percent as Speed
from kinematics.orientation import rotation_to_ypr_batch

router = APIRouter(prefix="/api/v1", tags=["teach"], dependencies=[Depends(client_seen)])

Id = Annotated[int, Field(ge=0, le=ID_MAX)]


# --- request bodies ---------------------------------------------------------------------


class PositionIn(StrictBody):
    name: str = Field(description="1..64 characters, trimmed; unique (case-insensitive)")
    joints: Joints | None = Field(None, description="degrees; omitted: the arm's current pose")
    gripper: Angle | None = Field(None, description="degrees; omitted: the current gripper")


class PositionPatch(StrictBody):
    name: str | None = None
    joints: Joints | None = None
    gripper: Angle | None = Field(None, description="null clears it; omitted keeps it")


class GotoIn(StrictBody):
    speed_percent: Speed | None = None
    kind: Literal["joint", "linear"] = "joint"


class ReorderIn(StrictBody):
    ids: list[Id]


class ProgramIn(StrictBody):
    name: str
    loops: int = Field(1, ge=0, le=LOOPS_MAX, description="0: until stopped")
    steps: list[StepIn] = Field([])  # pydantic copies the default


class RunIn(StrictBody):
    loops: int | None = Field(None, ge=0, le=LOOPS_MAX, description="default: the program's")
    paused: bool = Field(False, description="start paused at step 1 (then /program/step)")


THREAD_MAX_STEPS = 5_000  # more, and a read that renders them runs in a pool process


# --- dependencies -----------------------------------------------------------------------
# All async: FastAPI runs a plain ``def`` dependency in its thread pool, one thread hop per
# dependency on every request, the E-stop's too (milliseconds on a busy machine), and the
# controller would be touched off the event loop.


async def _controller(request: Request) -> Any:
    return request.app.state.controller


async def _store(request: Request) -> Store:
    return request.app.state.store


async def _runner(request: Request) -> ProgramRunner:
    return request.app.state.runner


async def _robot(request: Request) -> Any:
    """The robot the server enforces: the robot file's, narrowed by the bring-up."""
    ctl = getattr(request.app.state, "controller", None)
    return ctl.robot if ctl is not None else getattr(request.app.state, "robot", None)


async def _client_id(x_client_id: Annotated[str | None, Header()] = None) -> str:
    return check_client_id(x_client_id)


async def _in_control(
    request: Request,
    client_id: str = Depends(_client_id),
    x_client_name: Annotated[str | None, Header(max_length=64)] = None,
) -> str:
    ctl = request.app.state.controller
    names = (x_client_name,) if x_client_name else ()
    result = ctl.check_control(client_id, *names)
    if inspect.isawaitable(result):
        await result
    return client_id


Ctl = Annotated[Any, Depends(_controller)]
Db = Annotated[Store, Depends(_store)]
Runner = Annotated[ProgramRunner, Depends(_runner)]
Robot = Annotated[Any, Depends(_robot)]
Writer = Annotated[str, Depends(_in_control)]


async def _db(fn, *args, **kwargs):
    """Run a store call off the event loop; its refusals keep their code and status."""
    try:
        return await run_in_threadpool(fn, *args, **kwargs)
    except StoreError as exc:
        raise Refusal(exc.code, exc.message, exc.allowed, status=exc.status) from None


async def _json_db(fn, *args, **kwargs):
    """Like ``_db``, and render the (big) answer as JSON in the worker too."""
    try:
        return await json_off_loop(fn, *args, **kwargs)
    except StoreError as exc:
        raise Refusal(exc.code, exc.message, exc.allowed, status=exc.status) from None


async def _store_json(request: Request, store: Store, read: str, *args: Any) -> Response:
    """A read that renders programs (``compute.STORE_READS``): in a worker thread while the
    store is small, in a pool process once it holds more than ``THREAD_MAX_STEPS`` steps."""
    if await _db(store.step_count) <= THREAD_MAX_STEPS:
        return await _json_db(STORE_READS[read], store, *args)
    raw = await request.app.state.compute.run(store_json_job, str(store.path), read, *args)
    return Response(raw, media_type="application/json")


def _check_steps(robot: Any, body: ProgramIn) -> None:
    """Each step's robot check (its type's ``check``); steps.N as in a validation error."""
    try:
        check_steps(body.steps, robot)
    except StepInvalid as exc:
        raise Refusal(exc.code, exc.message, exc.allowed, status=422) from None


def _not_used_by_running(runner: ProgramRunner, store: Store, position_id: int, what: str) -> None:
    """A position the running program moves to is not edited or deleted under it: the run
    uses the pose it read at start, the page would show another."""
    progress = runner.progress() if runner is not None else None
    if not progress:
        return
    program = getattr(getattr(runner, "_run", None), "program", None)  # the steps it runs
    if program is None:
        try:
            program = store.get_program(progress["id"])
        except StoreError:
            return
    steps = [i for i, s in enumerate(program.steps, start=1) if position_id in s.position_ids()]
    if steps:
        raise Refusal(
            "busy",
            f"position {position_id} is used by the running program {program.name!r} "
            f"(step {', '.join(map(str, steps))}); stop it before {what} (POST /program/stop)",
            allowed={"running": progress, "steps": steps, "actions": ["program/stop"]},
        )


def _position_out(robot: Any, pos: Position) -> dict[str, Any]:
    out = pos.to_dict()
    if robot is not None:
        xyz, ypr = robot.pose(pos.joints)
        out["tcp"] = {
            "position": [round(float(v), 3) for v in xyz],
            "ypr": [round(float(v), 3) for v in ypr],
        }
    return out


def _positions_out(robot: Any, positions: list[Position]) -> list[dict[str, Any]]:
    """``_position_out`` for many positions: one vectorised FK (milliseconds for 10,000)."""
    out = [  # not asdict(): it deep-copies, several times slower for 10,000 rows
        {"id": p.id, "name": p.name, "joints": p.joints, "gripper": p.gripper, "order": p.order}
        for p in positions
    ]
    if robot is None or not positions:
        return out
    T = np.asarray(robot.fk_batch(np.array([p.joints for p in positions], float)), float)
    xyz = np.round(T[:, :3, 3], 3).tolist()
    ypr = np.round(rotation_to_ypr_batch(T), 3).tolist()
    for row, p, a in zip(out, xyz, ypr, strict=True):
        row["tcp"] = {"position": p, "ypr": a}
    return out


def _not_while_running(runner: ProgramRunner, what: str, program_id: int | None = None) -> None:
    progress = runner.progress()
    if progress and (program_id is None or progress["id"] == program_id):
        raise Refusal(
            "busy",
            f"program {progress['name']!r} is running; stop it before {what} (POST /program/stop)",
            allowed={"running": progress},
        )


# --- positions --------------------------------------------------------------------------


@router.get("/positions")
async def list_positions(store: Db, robot: Robot) -> list[dict[str, Any]]:
    return await _json_db(lambda: _positions_out(robot, store.list_positions()))


@router.post("/positions", status_code=201)
async def teach_position(
    body: PositionIn, store: Db, ctl: Ctl, robot: Robot, client_id: Writer
) -> dict[str, Any]:
    """Teach a position; without ``joints`` it records where the arm is now."""
    joints, gripper = body.joints, body.gripper
    if joints is None:
        snap = ctl.snapshot()
        if snap.get("joints") is None:
            raise Refusal(
                "link_down",
                "the arm's pose is unknown (no link); send joints explicitly or connect the arm",
            )
        joints = list(snap["joints"])
        if gripper is None and "gripper" not in body.model_fields_set:
            gripper = snap.get("gripper")
    check_joints(robot, joints)
    check_gripper(robot, gripper)
    pos = await _db(store.add_position, body.name, joints, gripper)
    return _position_out(robot, pos)


@router.post("/positions/reorder")
async def reorder_positions(
    body: ReorderIn, store: Db, robot: Robot, client_id: Writer
) -> list[dict[str, Any]]:
    return await _json_db(lambda: _positions_out(robot, store.reorder_positions(body.ids)))


@router.get("/positions/{position_id}")
async def get_position(position_id: int, store: Db, robot: Robot) -> dict[str, Any]:
    return _position_out(robot, await _db(store.get_position, position_id))


@router.patch("/positions/{position_id}")
async def edit_position(
    position_id: int,
    body: PositionPatch,
    store: Db,
    runner: Runner,
    robot: Robot,
    client_id: Writer,
) -> dict[str, Any]:
    if body.joints is not None or "gripper" in body.model_fields_set:
        await run_in_threadpool(_not_used_by_running, runner, store, position_id, "editing it")
    if body.joints is not None:
        check_joints(robot, body.joints)
    changes: dict[str, Any] = {"name": body.name, "joints": body.joints}
    if "gripper" in body.model_fields_set:
        check_gripper(robot, body.gripper)
        changes["gripper"] = body.gripper
    return _position_out(robot, await _db(store.update_position, position_id, **changes))


@router.delete("/positions/{position_id}")
async def delete_position(
    position_id: int, store: Db, runner: Runner, client_id: Writer
) -> dict[str, Any]:
    await run_in_threadpool(_not_used_by_running, runner, store, position_id, "deleting it")
    await _db(store.delete_position, position_id)
    return {"deleted": position_id}


@router.post("/positions/{position_id}/goto")
async def goto_position(
    position_id: int,
    store: Db,
    ctl: Ctl,
    runner: Runner,
    robot: Robot,
    client_id: Writer,
    body: GotoIn | None = None,
) -> dict[str, Any]:
    """Move to a taught position (its gripper angle too, on a joint move)."""
    body = body or GotoIn()  # manual motion while a program runs: the controller refuses
    pos = await _db(store.get_position, position_id)
    if body.kind == "linear":
        xyz, pitch = linear_target(robot, pos.joints)
        await ctl.move_linear(
            xyz, pitch=pitch, speed_percent=body.speed_percent, client_id=client_id
        )
    else:
        await ctl.move_joints(
            list(pos.joints),
            gripper=pos.gripper,
            speed_percent=body.speed_percent,
            client_id=client_id,
        )
    return {"ok": True, "position": _position_out(robot, pos)}


# --- programs ---------------------------------------------------------------------------


def _steps(body: ProgramIn) -> list[Any]:
    return list(body.steps)  # step models, validated once (by FastAPI, with their schema)


@router.get("/programs")
async def list_programs(request: Request, store: Db) -> list[dict[str, Any]]:
    return await _store_json(request, store, "programs")


@router.post("/programs", status_code=201)
async def create_program(
    body: ProgramIn, store: Db, robot: Robot, client_id: Writer
) -> dict[str, Any]:
    _check_steps(robot, body)
    prog = await _db(store.save_program, body.name, _steps(body), body.loops)
    return prog.to_dict()


@router.get("/programs/{program_id}")
async def get_program(program_id: int, request: Request, store: Db) -> dict[str, Any]:
    return await _store_json(request, store, "program", program_id)


@router.put("/programs/{program_id}")
async def replace_program(
    program_id: int, body: ProgramIn, store: Db, robot: Robot, client_id: Writer
) -> dict[str, Any]:
    _check_steps(robot, body)
    prog = await _db(store.save_program, body.name, _steps(body), body.loops, program_id)
    return prog.to_dict()


@router.delete("/programs/{program_id}")
async def delete_program(
    program_id: int, store: Db, runner: Runner, client_id: Writer
) -> dict[str, Any]:
    _not_while_running(runner, "deleting it", program_id)
    await _db(store.delete_program, program_id)
    return {"deleted": program_id}


@router.get("/programs/{program_id}/timeline")
async def program_timeline(
    program_id: int,
    request: Request,
    store: Db,
    ctl: Ctl,
    speed_percent: Annotated[
        float | None, Query(ge=1, le=100, description="1..100 %; default: the speed override")
    ] = None,
) -> dict[str, Any]:
    """One pass of the program planned from where the arm is now, against time: joint angles,
    gripper and TCP speed sampled every 40 ms, with the joint ranges and speed limits, for
    the page's plot. Planned in a worker process with the controller's own planners; a step
    the arm would refuse ends the timeline there (``complete`` false, the reason in
    ``problems``)."""
    start = {
        "joints": [float(v) for v in ctl.joints],
        "gripper": float(ctl.gripper),
        "percent": float(speed_percent if speed_percent is not None else ctl.speed_percent),
    }
    return await request.app.state.compute.run(
        timeline_job, str(store.path), program_id, start, ctl.settings
    )


@router.get("/programs/{program_id}/script", response_class=PlainTextResponse)
async def program_as_script(
    program_id: int, request: Request, store: Db, robot: Robot
) -> PlainTextResponse:
    """A stand-alone Python script (standard library only) that replays the program through
    this API."""
    prog = await _db(store.get_program, program_id)
    positions = {p.id: p for p in await _db(store.list_positions)}
    base_url = str(request.base_url).rstrip("/")
    text = program_script(prog, positions, base_url=base_url, robot=robot)
    name = script_ident(prog.name)
    return PlainTextResponse(
        text,
        media_type="text/x-python",
        headers={"Content-Disposition": f'attachment; filename="{name}.py"'},
    )


@router.post("/programs/{program_id}/run")
async def run_program(
    program_id: int, runner: Runner, client_id: Writer, body: RunIn | None = None
) -> dict[str, Any]:
    body = body or RunIn()
    try:
        return await runner.run(
            program_id, loops=body.loops, paused=body.paused, client_id=client_id
        )
    except StoreError as exc:
        raise Refusal(exc.code, exc.message, exc.allowed, status=exc.status) from None


@router.get("/program")
async def program_status(runner: Runner) -> dict[str, Any]:
    """The running program (or null) and how the last run ended."""
    return runner.status()


_PROGRAM_COMMANDS = {
    "pause": "Pause the running program (the arm stops; the step reruns on resume)",
    "resume": "Resume a paused program",
    "step": "Run one step, then pause",
    "stop": "Stop the program (the arm stops)",
}


def _add_program_command(action: str, summary: str) -> None:
    async def command(runner: Runner, client_id: Writer) -> dict[str, Any]:
        await getattr(runner, action)(client_id)
        return runner.status()

    router.add_api_route(
        f"/program/{action}", command, methods=["POST"], summary=summary, name=f"{action}_program"
    )


for _action, _summary in _PROGRAM_COMMANDS.items():
    _add_program_command(_action, _summary)


# --- export / import --------------------------------------------------------------------


@router.get("/export")
async def export_all(request: Request, store: Db) -> dict[str, Any]:
    return await _store_json(request, store, "export")


@router.post("/import", openapi_extra=body_schema(ImportIn))
async def import_all(
    request: Request, store: Db, robot: Robot, client_id: Writer
) -> dict[str, Any]:
    """Add positions and programs; all or nothing, never deletes. At most
    ``IMPORT_MAX_BYTES`` of body (413) and the store's row limits (422)."""
    raw = await read_capped(request, IMPORT_MAX_BYTES, "import")
    report = await request.app.state.compute.run(import_job, str(store.path), raw)
    return {"imported": report}
