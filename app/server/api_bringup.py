"""REST for the bring-up wizard (issue 13 item 2): trim each servo against the reference pose
(the 3D view's ghost), capture the travel limits and the gripper's open and closed angles.

Every change needs control, a confirmed pose and an arm at rest; values out of range get a
422 saying what is allowed. E-stop (``POST /estop``) stays open to anyone as always."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends
from pydantic import Field

from .api_common import Ctl, Empty, StrictBody, Who, client_seen, ok_with_state
from .errors import Refusal

router = APIRouter(prefix="/api/v1/bringup", tags=["bring-up"], dependencies=[Depends(client_seen)])

STEP_MAX_US = 50


class BeginIn(StrictBody):
    channel: int = Field(description="1..5 the joints, 6 the gripper")


class TrimIn(StrictBody):
    channel: int = Field(description="1..5 the joints, 6 the gripper")
    us: int | None = Field(None, description="the trim in microseconds, -200..200")
    step: int | None = Field(
        None, description=f"a nudge of the trim, -{STEP_MAX_US}..{STEP_MAX_US} us"
    )


class LimitIn(StrictBody):
    joint: int = Field(description="1..5")
    end: Literal["min", "max"]


class JointIn(StrictBody):
    joint: int = Field(description="1..5")


class GripperIn(StrictBody):
    which: Literal["open", "closed"]


def _bringup(ctl):
    if ctl.bringup is None:
        raise Refusal("unavailable", "this server has no bring-up wizard", status=501)
    return ctl.bringup


@router.get("")
async def get_bringup(ctl: Ctl) -> dict:
    """Trims, the limits the server enforces (captured ones narrow the robot file's), the
    gripper's open and closed angles, and the channel being trimmed."""
    return _bringup(ctl).state()


@router.post("/begin")
async def begin(ctl: Ctl, who: Who, body: BeginIn) -> dict:
    """Trim ``channel`` next: the arm moves to the reference pose, shown as a ghost."""
    b = _bringup(ctl)
    return ok_with_state(ctl, **await b.begin(body.channel, who.id), bringup=b.state())


@router.post("/finish")
async def finish(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    """Trimming done: the ghost goes."""
    ctl.check_control(who.id)
    b = _bringup(ctl)
    b.finish()
    return ok_with_state(ctl, bringup=b.state())


@router.post("/trim")
async def trim(ctl: Ctl, who: Who, body: TrimIn) -> dict:
    """Set (``us``) or nudge (``step``) a servo's trim: eased in by the arm, saved in its
    EEPROM and in the overlay beside the data."""
    if body.step is not None and not -STEP_MAX_US <= body.step <= STEP_MAX_US:
        raise Refusal(
            "validation",
            f"step {body.step} us: a nudge is -{STEP_MAX_US}..{STEP_MAX_US} us",
            {"step": [-STEP_MAX_US, STEP_MAX_US], "us": [-200, 200]},
            status=422,
        )
    b = _bringup(ctl)
    result = await b.set_trim(body.channel, us=body.us, step=body.step, client_id=who.id)
    return ok_with_state(ctl, **result, bringup=b.state())


@router.post("/limit")
async def capture_limit(ctl: Ctl, who: Who, body: LimitIn) -> dict:
    """The joint's angle now becomes its ``min`` or ``max`` (jog to the stop, step back a
    margin, capture); never past the robot file's limit."""
    b = _bringup(ctl)
    return ok_with_state(
        ctl, **await b.capture_limit(body.joint, body.end, who.id), bringup=b.state()
    )


@router.post("/limit/reset")
async def reset_limit(ctl: Ctl, who: Who, body: JointIn) -> dict:
    """Back to the robot file's limits for ``joint`` (to capture them again)."""
    b = _bringup(ctl)
    return ok_with_state(ctl, **await b.reset_limit(body.joint, who.id), bringup=b.state())


@router.post("/gripper")
async def capture_gripper(ctl: Ctl, who: Who, body: GripperIn) -> dict:
    """The gripper's angle now becomes its ``open`` or ``closed`` angle."""
    b = _bringup(ctl)
    return ok_with_state(ctl, **await b.capture_gripper(body.which, who.id), bringup=b.state())
