"""Camera calibration from rendered ChArUco photos; the checks that refuse a poor one."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import intrinsics
from app.camera.photo import PhotoError
from app.camera.render import Look
from kinematics.camera import poses
from tests.camera import scenes

C = scenes.TARGETS.charuco
CENTRE = np.array([C.squares_x * C.square_mm / 2, C.squares_y * C.square_mm / 2, 0.0])


def board_photos(tilts_deg, seed: int = 2) -> list[bytes]:
    rng = np.random.default_rng(seed)
    out = []
    for k, (ax, ay) in enumerate(tilts_deg):
        z = rng.uniform(380, 520)
        # the board's centre toward a different part of the view each time
        px = np.array([[-0.22, -0.2], [0.22, -0.2], [0.22, 0.2], [-0.22, 0.2], [0, 0]])[k % 5]
        T = poses.transform((0, 0, 0), [px[0] * z, px[1] * z, z])
        T = (
            T
            @ poses.transform(np.radians([ax, ay, rng.uniform(-20, 20)]))
            @ poses.transform((0, 0, 0), -CENTRE)
        )
        look = Look(blur_px=rng.uniform(0.6, 1.2), noise=3.0, jpeg_quality=85)
        out.append(scenes.scene().board_photo(T, look, rng))
    return out


GOOD_TILTS = [(30, 0), (-30, 0), (0, 30), (0, -30), (25, 25), (-25, 25), (25, -25), (-25, -25),
              (35, 10), (-10, -35), (0, 0), (15, -15)]  # fmt: skip


def test_intrinsics_from_twelve_board_photos_within_one_percent():
    cal = intrinsics.calibrate(scenes.TARGETS, board_photos(GOOD_TILTS))
    K, K0 = cal.camera.K, scenes.CAM.K
    f = K0[0, 0]
    errs = np.abs(np.array([K[0, 0] - K0[0, 0], K[1, 1] - K0[1, 1], K[0, 2] - K0[0, 2],
                            K[1, 2] - K0[1, 2]])) / f  # fmt: skip
    off = np.round(100 * errs, 3).tolist()
    print(f"{cal.used} photos, reprojection {cal.camera.rms_px:.3f} px, coverage "
          f"{cal.coverage:.0%}; fx fy cx cy off by {off} % of f")  # fmt: skip
    assert cal.used == len(GOOD_TILTS)
    assert np.all(errs <= 0.01)
    assert cal.camera.rms_px < 0.5


def test_photos_all_from_one_side_are_refused_with_the_reason():
    with pytest.raises(PhotoError) as exc:
        one_side = [(30, 0), (35, 5), (28, -5), (32, 3), (30, 8), (33, -3), (29, 2)]
        intrinsics.calibrate(scenes.TARGETS, board_photos(one_side))
    assert exc.value.code == "one_side"
    assert "all photos from one side: tilt the board" in exc.value.message


def test_too_few_board_photos_say_how_many_are_needed():
    photos = [*board_photos(GOOD_TILTS[:3]), b"not a photo"]
    with pytest.raises(PhotoError) as exc:
        intrinsics.calibrate(scenes.TARGETS, photos)
    assert exc.value.code == "too_few_photos"
    assert "3 of 4 photos showed the board (need 6" in exc.value.message
    assert "photo 4: the upload (11 bytes) is not a JPEG or PNG image" in exc.value.message
