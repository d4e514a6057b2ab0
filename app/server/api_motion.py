"""REST endpoints for motion: state, robot, confirm, jog, move, stop, E-stop, speed, gripper,
control, FK/IK and verification. Tokens are checked by the app's middleware.

FK, IK and verification run in a worker thread: an IK that has to prove a target out of
reach, or a 10,000-row verification, must not hold the event loop (the state stream and an
E-stop from another client wait on it)."""

from __future__ import annotations

import contextlib
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Depends, Request
from pydantic import Field, model_validator
from starlette.concurrency import run_in_threadpool

from .api_common import Ctl, Empty, JogIn, StrictBody, Who, client_seen, ok_with_state
from .bodies import body_schema, parse_body
from .checks import check_joints
from .compute import ik_job
from .errors import Refusal
from .security import check_client_id
from .values import Angle, Joints, PathJoints, PathPercent, PathTimes, Percent, Vec3

router = APIRouter(prefix="/api/v1", tags=["motion"], dependencies=[Depends(client_seen)])


class MoveIn(StrictBody):
    joints: Joints | None = None
    position: Vec3 | None = None
    pitch: Angle | None = None
    gripper: Angle | None = Field(None, description="degrees, within the robot's gripper range")
    speed_percent: Percent | None = None
    kind: Literal["joint", "linear"] = "joint"

    @model_validator(mode="after")
    def _one_target(self) -> MoveIn:
        if (self.joints is None) == (self.position is None):
            raise ValueError("give exactly one of joints (5 angles) or position (x, y, z)")
        return self


class PathIn(StrictBody):
    t: PathTimes
    joints: PathJoints
    speed_percent: PathPercent | None = None

    @model_validator(mode="after")
    def _same_length(self) -> PathIn:
        if len(self.t) != len(self.joints):
            raise ValueError(f"t has {len(self.t)} times but joints {len(self.joints)} samples")
        return self


class SpeedIn(StrictBody):
    percent: Percent


class GripperIn(StrictBody):
    action: Literal["open", "close"] | None = None
    angle: Angle | None = Field(None, description="degrees, within the robot's gripper range")

    @model_validator(mode="after")
    def _one(self) -> GripperIn:
        if (self.action is None) == (self.angle is None):
            raise ValueError("give exactly one of action (open/close) or angle (deg)")
        return self


class ControlIn(StrictBody):
    action: Literal["acquire", "release", "takeover"]


class FkIn(StrictBody):
    joints: Joints


class IkIn(StrictBody):
    position: Vec3
    pitch: Angle | None = None
    approach: Vec3 | None = None


class VerifyRow(StrictBody):
    joints: Joints
    measured: Vec3


VERIFY_MAX_BYTES = 4 * 2**20  # 10,000 rows of 8 numbers fit in about 1.5 MiB


class VerifyIn(StrictBody):
    rows: Annotated[list[VerifyRow], Field(min_length=1, max_length=10000)]
    convention: Literal["exact", "paper"] = "exact"


# --- state and model --------------------------------------------------------------------


@router.get("/state")
async def get_state(ctl: Ctl) -> dict:
    """The state message (also streamed on the WebSocket at 50 Hz)."""
    return ctl.snapshot()


@router.get("/robot")
async def get_robot(ctl: Ctl) -> dict:
    robot = ctl.robot
    joints = []
    for i, j in enumerate(robot.joints, start=1):
        row = {
            "index": i,
            "name": j.name,
            "min_deg": j.min_deg,
            "max_deg": j.max_deg,
            "max_speed_dps": j.max_speed_dps,
            "max_accel_dps2": j.max_accel_dps2,
        }
        for key in ("a", "alpha", "d", "theta_offset", "sense"):
            if hasattr(j, key):
                row[key] = getattr(j, key)
        joints.append(row)
    g = robot.gripper
    return {
        "name": robot.name,
        "joints": joints,
        "home": [float(v) for v in robot.home],
        "gripper": {
            "min_deg": g.min_deg,
            "max_deg": g.max_deg,
            "open_deg": g.open_deg,
            "closed_deg": g.closed_deg,
            "max_speed_dps": g.max_speed_dps,
        },
        "jog": {
            "joint_fraction": ctl.caps.joint_fraction,
            "tcp_max_mm_s": ctl.caps.tcp_max,
            "deadman_ms": int(ctl.settings.deadman_s * 1000),
            "heartbeat_ms": 100,
        },
    }


# --- motion -----------------------------------------------------------------------------


@router.post("/confirm")
async def confirm(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    """Confirm the power-up pose: sends ``P <pose>``; needed once after every connect."""
    return ok_with_state(ctl, **await ctl.confirm(who.id))


@router.post("/jog")
async def jog(request: Request, ctl: Ctl, who: Who, body: JogIn) -> dict:
    """A fixed step (``step`` given) or the start of a continuous jog (heartbeats needed)."""
    ctl.check_control(who.id, who.name)
    if body.step is None:
        return ok_with_state(ctl, **await ctl.jog_start(body.spec(), client_id=who.id))
    return ok_with_state(ctl, **await ctl.jog_step(body.spec(), client_id=who.id))


@router.post("/jog/heartbeat")
async def jog_heartbeat(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    alive = await ctl.heartbeat(who.id)
    return {"ok": True, "jogging": alive}


@router.post("/jog/stop")
async def jog_stop(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    return ok_with_state(ctl, stopped=await ctl.jog_stop(who.id))


@router.post("/move")
async def move(request: Request, ctl: Ctl, who: Who, body: MoveIn) -> dict:
    """Joint-interpolated (kind joint) or straight-line (kind linear) move."""
    ctl.check_control(who.id, who.name)
    if body.kind == "joint":
        joints = body.joints
        if joints is None:
            joints = ctl.plan_position_joints(body.position, body.pitch).tolist()
        result = await ctl.move_joints(
            joints, gripper=body.gripper, speed_percent=body.speed_percent, client_id=who.id
        )
    else:
        position, pitch = body.position, body.pitch
        if position is None:
            check_joints(ctl.robot, body.joints)
            position = ctl.robot.position(body.joints).tolist()
            pitch = float(ctl.robot.tool_pitch(body.joints)) if pitch is None else pitch
        result = await ctl.move_linear(
            position, pitch=pitch, speed_percent=body.speed_percent, client_id=who.id
        )
    return ok_with_state(ctl, **result)


@router.post("/path")
async def move_path(ctl: Ctl, who: Who, body: PathIn) -> dict:
    """Replay a recorded joint path (times from 0 s, 5 angles per sample) with its timing,
    at ``speed_percent`` (25..200 %, default 100) of the recorded speed (the speed override
    does not scale it), slowed where a joint's cap needs it; the arm must be at the first
    sample."""
    ctl.check_control(who.id, who.name)
    result = await ctl.move_path(
        body.t, body.joints, speed_percent=body.speed_percent, client_id=who.id
    )
    return ok_with_state(ctl, **result)


@router.post("/stop")
async def stop(request: Request, ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    """Stop motion where it is (and a running program). Not latched; anyone may stop."""
    runner = request.app.state.runner
    if runner is not None and runner.active:
        await runner.stop(who.id)
    await ctl.stop(who.id)
    return ok_with_state(ctl)


def _estop_client(request: Request) -> str | None:
    """Who pressed it, for the message: the X-Client-Id when it is a valid one, else none.
    Nothing here can refuse the E-stop."""
    try:
        return check_client_id(request.headers.get("x-client-id"))
    except Refusal:
        return None


@router.post("/estop")
async def estop(request: Request, ctl: Ctl) -> dict:
    """E-stop: latched until reset. Accepted from anyone, always: any body (never read), any
    content type, any or no X-Client-Id, any Origin, with or without the token; 200 with the
    state."""
    client = _estop_client(request)
    if client is not None:  # the log line and the message name who pressed it
        with contextlib.suppress(Exception):
            ctl.remember_name(client, request.headers.get("x-client-name"))
    await ctl.estop(client)
    return ok_with_state(ctl)


@router.post("/reset")
async def reset(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    """Clear the E-stop latch; the arm stays where it is."""
    await ctl.reset(who.id)
    return ok_with_state(ctl)


@router.put("/speed")
async def set_speed(ctl: Ctl, who: Who, body: SpeedIn) -> dict:
    """Speed override 1..100 %: jogs and new moves at once; lowering it slows a running move."""
    return ok_with_state(ctl, percent=await ctl.set_speed(body.percent, who.id))


@router.post("/gripper")
async def gripper(request: Request, ctl: Ctl, who: Who, body: GripperIn) -> dict:
    g = ctl.robot.gripper  # its open / closed angles: the captured ones, else the file's
    angle = (
        body.angle
        if body.angle is not None
        else (g.open_deg if body.action == "open" else g.closed_deg)
    )
    return ok_with_state(ctl, **await ctl.set_gripper(angle, who.id))


@router.get("/control")
async def get_control(ctl: Ctl, who: Who) -> dict:
    """Who holds control (``owner``: a tag, ``owner_name``), whether it is you (``you``)
    and your own tag (``tag``): the state publishes tags, never client ids."""
    return ctl.lock.view(who.id)


@router.post("/control")
async def control(ctl: Ctl, who: Who, body: ControlIn) -> dict:
    """acquire (if free), release, or takeover (announced to every client)."""
    return ok_with_state(ctl, control=await ctl.control(body.action, who.id, who.name))


# --- kinematics -------------------------------------------------------------------------


def _fk(robot, joints: list[float]) -> dict:
    check_joints(robot, joints)
    m = np.asarray(robot.fk(joints), float)
    pos, ypr = robot.pose(joints)
    return {
        "position": [float(v) for v in pos],
        "ypr": [float(v) for v in ypr],
        "matrix": m.tolist(),
        "pitch": float(robot.tool_pitch(joints)),
    }


@router.post("/fk")
async def fk(ctl: Ctl, body: FkIn) -> dict:
    return await run_in_threadpool(_fk, ctl.robot, body.joints)


@router.post("/ik")
async def ik(request: Request, ctl: Ctl, body: IkIn) -> dict:
    kw = {"pitch": body.pitch, "q_near": ctl.joints}
    if body.approach is not None:
        kw["approach"] = np.asarray(body.approach, float)
    return await request.app.state.compute.run(ik_job, body.position, kw, ctl.guard.zones)


@router.get("/keepout")
async def get_keepout(ctl: Ctl) -> dict:
    """The keep-out zones in force (the robot file's ``[keepout]``, or the settings'): the
    table plane (``z_min``, mm; null when off) and the boxes (base frame, mm). Read-only."""
    return {**ctl.guard.to_dict(), "parts": [p.name for p in ctl.guard.check.parts]}


def _verify(robot, body: VerifyIn) -> dict:
    from kinematics import verify as kv

    joints = np.array([r.joints for r in body.rows], float)
    measured = np.array([r.measured for r in body.rows], float)
    try:
        report = kv.verify(robot, joints, measured, kv.CONVENTIONS[body.convention])
    except ValueError as exc:
        raise Refusal("validation", str(exc), status=422) from None
    to_dict = getattr(report, "to_dict", None) or getattr(report, "as_dict", None)
    out = _jsonable(to_dict() if to_dict else report.__dict__)
    # what the page's chart compares against: the paper's Fig. 8 shares per axis and bucket
    out["bucket_labels"] = list(kv.BUCKET_LABELS)
    out["paper_fig8"] = {axis: list(shares) for axis, shares in kv.PAPER_FIG8.items()}
    return out


@router.post("/verify", openapi_extra=body_schema(VerifyIn))
async def verify(request: Request, ctl: Ctl) -> dict:
    """Model versus measured TCP positions (the paper's Table 2 check); the body is
    parsed in a worker thread too (up to 10,000 rows)."""
    body = await parse_body(request, VerifyIn, VERIFY_MAX_BYTES, "verify")
    return await run_in_threadpool(_verify, ctl.robot, body)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if hasattr(value, "__dataclass_fields__"):
        return _jsonable(dict(value.__dict__))
    return value
