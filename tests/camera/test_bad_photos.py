"""Photos that cannot be used: each refusal names what is missing and what to do."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.camera import locate, render
from app.camera.intrinsics import Camera
from app.camera.photo import MAX_BYTES, PhotoError
from kinematics.camera import poses
from tests.camera import scenes

T = scenes.TARGETS


@pytest.fixture(scope="module")
def view():
    rng = np.random.default_rng(4)
    q = np.array([10.0, -10.0, 30.0, 40.0, 20.0])
    return render.arm_view(T, scenes.ROBOT, q, T.sheet.base(), T.cube.mount(), rng)


def refused(data: bytes, cam=scenes.TRUE_CAMERA) -> PhotoError:
    with pytest.raises(PhotoError) as exc:
        locate.locate(T, cam, data)
    return exc.value


def photo(view, look=None, *, sheet=True, cube=True) -> bytes:
    T_cs, T_cc = view
    rng = np.random.default_rng(0)
    return scenes.scene().arm_photo(
        T_cs, T_cc if cube else None, look or render.Look(), rng, sheet=sheet
    )


def test_the_good_photo_is_located(view):
    assert locate.locate(T, scenes.TRUE_CAMERA, photo(view)).quality["cube_faces"] >= 2


@pytest.mark.parametrize(
    ("kind", "code", "says"),
    [
        ("nothing", "no_markers", "photograph the base sheet and the gripper cube together"),
        ("sheet only", "no_cube", "the gripper cube is missing"),
        ("cube only", "no_sheet", "the base sheet is missing: 0 of its 8 markers"),
        ("blurred", "blurred", "the photo is blurred"),
    ],
)
def test_a_photo_missing_something_says_what(view, kind, code, says):
    data = {
        "nothing": lambda: photo(view, sheet=False, cube=False),
        "sheet only": lambda: photo(view, cube=False),
        "cube only": lambda: photo(view, sheet=False),
        "blurred": lambda: photo(view, render.Look(blur_px=7.0)),
    }[kind]()
    err = refused(data)
    assert (err.code, says in err.message) == (code, True), err.message


def test_not_an_image_too_small_too_large_and_uncalibrated(view):
    assert refused(b"%PDF-1.4 not a photo").code == "not_an_image"
    small = cv2.imencode(".jpg", np.full((240, 320, 3), 128, np.uint8))[1].tobytes()
    e = refused(small)
    assert e.code == "too_small" and "320x240" in e.message and "640x480" in e.message
    assert refused(b"\xff" * (MAX_BYTES + 1)).code == "too_large"
    e = refused(photo(view), cam=None)
    assert e.code == "uncalibrated" and "photograph the ChArUco board" in e.message
    other = Camera(scenes.CAM.K, scenes.CAM.dist, (1920, 1080))
    e = refused(photo(view), cam=other)
    assert e.code == "camera_mismatch" and "calibrated at 1920x1080" in e.message


def test_markers_too_small_in_the_photo_ask_to_come_closer(view):
    T_cs, T_cc = view
    back = poses.transform((0, 0, 0), (0, 0, 1000.0))  # the camera 1 m further back
    e = refused(scenes.scene().arm_photo(back @ T_cs, back @ T_cc, render.Look(),
                                         np.random.default_rng(0)))  # fmt: skip
    assert e.code == "too_far", e.message
    assert "px across; need 24): move the camera to 0.4-0.6 m" in e.message
