"""REST for "Measure the twin" (``/api/v1/camera``): the targets, camera calibration and
photo uploads, the measuring poses (moves through the safety core at reduced speed), the fit,
and applying its corrections as the bring-up wizard's trims.

Uploads are multipart form data; the declared size is checked before the body is read (a
50 MB upload is refused unread), and every photo is decoded and located in a worker thread.
The app's middleware gives these POSTs the same Origin, Host and token rules as every other."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.datastructures import UploadFile

from app.camera import printables
from app.camera.measure import SPEED_PERCENT, Measure
from app.camera.photo import MAX_BYTES, PhotoError
from app.server.api_common import Ctl, Who, client_seen
from app.server.errors import Refusal
from kinematics.camera import targets

router = APIRouter(prefix="/api/v1/camera", tags=["camera"], dependencies=[Depends(client_seen)])

MAX_CALIBRATION_BYTES = 80 * 1024 * 1024  # about 20 photos of 4 MB
MAX_CALIBRATION_PHOTOS = 30
FORM_OVERHEAD = 64 * 1024  # the multipart framing and the text fields around the photos
_STATUS = {"too_large": 413, "uncalibrated": 409, "no_session": 409, "not_at_pose": 409}


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class StartIn(_In):
    n: int = Field(30, ge=4, le=100, description="how many poses (30 is good)")


class GoIn(_In):
    index: int = Field(ge=0, description="the pose, 0..n-1")


class ApplyIn(_In):
    confirm: bool = Field(description="true: write the fitted trims to the arm")


async def _measure(request: Request) -> Measure:
    m = getattr(request.app.state, "camera_measure", None)
    if m is None:
        ctl = request.app.state.controller
        m = request.app.state.camera_measure = Measure(targets.load(), ctl.bringup.data_dir)
    return m


Meas = Annotated[Any, Depends(_measure)]


def _refuse(exc: PhotoError) -> Refusal:
    allowed = {"max_bytes": MAX_BYTES} if exc.code == "too_large" else None
    return Refusal(exc.code, exc.message, allowed, status=_STATUS.get(exc.code, 422))


async def _upload(request: Request, field: str, limit: int, most: int):
    """(the files of form field ``field``, the form's text fields); refused unread when the
    declared size is over ``limit``."""
    size = request.headers.get("content-length")
    if size is None or not size.isdigit():
        raise Refusal("length_required", "send the photo with a Content-Length", status=411)
    if int(size) > limit + FORM_OVERHEAD:
        raise _refuse(PhotoError(
            "too_large",
            f"the upload is {int(size) / 1e6:.1f} MB; up to {limit // 2**20} MB is accepted: send "
            "the photo as the camera took it (JPEG, 1280x720 to 4000x3000)",
        ))  # fmt: skip
    try:
        form = await request.form(max_files=most, max_fields=5)
    except Exception as exc:
        raise Refusal(
            "validation", f"not a multipart form upload ({exc}): send the photo as form field "
            f"{field!r}", status=422,
        ) from None  # fmt: skip
    try:
        files = [f for f in form.getlist(field) if isinstance(f, UploadFile)]
        if not files:
            raise Refusal(
                "validation", f"no file in form field {field!r}: choose a photo", status=422
            )
        data = [await f.read() for f in files]
        fields = {k: v for k, v in form.multi_items() if isinstance(v, str)}
    finally:
        await form.close()
    return data, fields


@router.get("/targets")
async def get_targets() -> dict:
    """The printed targets' geometry (dictionary, ids, sizes in mm, layout)."""
    return targets.load().as_dict()


@router.get("/targets/{name}.svg")
async def get_target_svg(name: str) -> Response:
    """A target to print at 100 %: ``board``, ``sheet`` or ``cube``."""
    if name not in printables.NAMES:
        raise Refusal("not_found", f"no target {name!r}", {"names": list(printables.NAMES)}, 404)
    return Response(printables.svg(targets.load(), name), media_type="image/svg+xml")


@router.get("")
async def get_camera(ctl: Ctl, m: Meas) -> dict:
    """The calibrated camera (or null) and the measurement under way."""
    return m.state(ctl.robot)


@router.post("/calibrate")
async def calibrate(request: Request, ctl: Ctl, who: Who, m: Meas) -> dict:
    """Calibrate the camera from about 10 photos of the board (form field ``photos``)."""
    ctl.check_control(who.id)
    photos, _ = await _upload(request, "photos", MAX_CALIBRATION_BYTES, MAX_CALIBRATION_PHOTOS)
    try:
        return await m.calibrate(photos)
    except PhotoError as exc:
        raise _refuse(exc) from None


@router.post("/locate")
async def locate_photo(request: Request, m: Meas) -> dict:
    """The TCP in the base frame (nominal placements) from one photo (form field ``photo``)."""
    (data, *_), _ = await _upload(request, "photo", MAX_BYTES, 1)
    try:
        return (await m.locate(data)).as_dict()
    except PhotoError as exc:
        raise _refuse(exc) from None


@router.post("/measure/start")
async def start(ctl: Ctl, who: Who, m: Meas, body: StartIn) -> dict:
    """Plan ``n`` poses over the workspace (inside the limits and keep-out)."""
    ctl.check_control(who.id)
    try:
        return await asyncio.to_thread(m.start, ctl.robot, body.n)  # the keep-out check per pose
    except PhotoError as exc:
        raise _refuse(exc) from None


@router.post("/measure/go")
async def go(ctl: Ctl, who: Who, m: Meas, body: GoIn) -> dict:
    """Move to pose ``index`` at reduced speed, through the safety core."""
    try:
        q = m.pose(body.index)
    except PhotoError as exc:
        raise _refuse(exc) from None
    move = await ctl.move_joints(
        [float(v) for v in q], speed_percent=SPEED_PERCENT, client_id=who.id
    )
    return {"ok": True, "index": body.index, "move": move, "state": ctl.snapshot()}


@router.post("/measure/photo")
async def photo(request: Request, ctl: Ctl, who: Who, m: Meas) -> dict:
    """The photo of the pose the arm is at (form fields ``index`` and ``photo``): its row."""
    ctl.check_control(who.id)
    (data, *_), fields = await _upload(request, "photo", MAX_BYTES, 1)
    try:
        index = int(fields.get("index", ""))
    except ValueError:
        raise Refusal("validation", "form field index: the pose, 0..n-1", status=422) from None
    if ctl.mode != "idle":
        raise Refusal("busy", f"the arm is {ctl.mode}: wait until it stops, then take the photo")
    try:
        return await m.photo(ctl.robot, index, ctl.joints, data)
    except PhotoError as exc:
        raise _refuse(exc) from None


@router.post("/measure/fit")
async def fit(ctl: Ctl, who: Who, m: Meas) -> dict:
    """Estimate the horn offsets with the sheet's placement and the cube's mount."""
    ctl.check_control(who.id)
    trims = list(ctl.bringup.state()["trims_us"])
    try:
        return await m.fit(ctl.robot, trims)
    except PhotoError as exc:
        raise _refuse(exc) from None


@router.post("/measure/apply")
async def apply(ctl: Ctl, who: Who, m: Meas, body: ApplyIn) -> dict:
    """Write the fitted corrections as servo trims, through the bring-up wizard."""
    s = m.session
    if s is None or s.fit is None:
        raise Refusal("no_fit", "nothing to apply: photograph the poses and fit first", status=409)
    if not body.confirm:
        raise Refusal("validation", "confirm must be true to apply the corrections", status=422)
    ctl.check_control(who.id)
    bringup = ctl.bringup
    lo, hi = bringup.state()["trim_range_us"]
    wide = [(ch, us) for ch, us in enumerate(s.fit["trims_new_us"], start=1) if not lo <= us <= hi]
    if wide:
        raise Refusal(
            "validation",
            f"the fitted trims {wide} (channel, us) are outside {lo}..{hi} us: nothing applied; "
            "a horn that far off needs remounting one spline over, then measure again",
            {"us": [lo, hi]},
            status=422,
        )
    for channel, us in enumerate(s.fit["trims_new_us"], start=1):
        await bringup.set_trim(channel, us=us, step=None, client_id=who.id)
    s.applied = {"trims_us": list(s.fit["trims_new_us"])}
    return {"ok": True, "applied": s.applied, "bringup": bringup.state(), "state": ctl.snapshot()}
