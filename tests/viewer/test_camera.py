"""The camera framing (app/viewer/camera.py): for every canvas aspect, view direction and pose
the arm as drawn projects inside the canvas, and no nearer camera would hold it."""

from __future__ import annotations

import numpy as np
import pytest

from app.viewer import camera
from kinematics import default_robot

ROBOT = default_robot()
POSES = {"home": ROBOT.home, "far": [-90.0, -60.0, 90.0, -60.0, -90.0], "up": [0.0] * 5}
FOV = np.radians(50.0)


def _extent(points: np.ndarray, view: camera.View, aspect: float) -> float:
    """The largest share of the half-canvas any point needs (1.0: the canvas edge)."""
    eye, at = np.asarray(view.position), np.asarray(view.look_at)
    f = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(f, view.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    v = points - eye
    z = v @ f
    assert np.all(z > 0)
    t = np.tan(FOV / 2)
    return float(max(np.max(np.abs(v @ right) / z) / (t * aspect), np.max(np.abs(v @ up) / z) / t))


def test_the_points_hold_the_drawn_arm():
    for q in POSES.values():
        P = camera.pose_points(ROBOT, q)
        low, high = P.min(axis=0), P.max(axis=0)
        F = ROBOT.link_frames(np.asarray(q, dtype=float))[:, :3, 3] / 1000
        assert np.all(low <= F) and np.all(high >= F)
        assert low[2] <= 0.0 and np.all(high - low > 0.089)  # the plinth rim at least


@pytest.mark.parametrize("aspect", [372 / 251, 293 / 228, 490 / 305, 509 / 668, 827 / 928, 3.0])
@pytest.mark.parametrize("preset", list(camera.PRESETS))
@pytest.mark.parametrize("pose", list(POSES))
def test_the_arm_is_inside_and_the_camera_is_as_near_as_it_can_be(aspect, preset, pose):
    points = camera.pose_points(ROBOT, POSES[pose])
    view = camera.fit(points, camera.PRESETS[preset], FOV, aspect)
    assert _extent(points, view, aspect) <= camera.MARGIN + 1e-6
    # 3 % nearer, some point would leave the margin
    eye, at = np.asarray(view.position), np.asarray(view.look_at)
    nearer = camera.View(tuple(at + (eye - at) * 0.97), view.look_at, view.up)
    assert _extent(points, nearer, aspect) > camera.MARGIN
