"""The camera framing (app/viewer/camera.py): for every canvas aspect and view direction the
arm's whole reach projects inside the canvas, and no nearer camera would hold it."""

from __future__ import annotations

import numpy as np
import pytest

from app.viewer import camera
from kinematics import default_robot

ROBOT = default_robot()
POINTS = camera.reach_points(ROBOT)
FOV = np.radians(50.0)


def _extent(view: camera.View, aspect: float) -> float:
    """The largest share of the half-canvas any reach point needs (1.0: the canvas edge)."""
    eye, at = np.asarray(view.position), np.asarray(view.look_at)
    f = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(f, view.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    v = POINTS - eye
    z = v @ f
    assert np.all(z > 0)
    t = np.tan(FOV / 2)
    return float(max(np.max(np.abs(v @ right) / z) / (t * aspect), np.max(np.abs(v @ up) / z) / t))


def test_the_reach_comes_from_the_kinematics():
    low, high = camera.reach_box(ROBOT)
    tips = [ROBOT.position(q) / 1000 for q in ([0] * 5, [-90, -60, 90, -60, -90])]
    for p in tips:
        assert np.all(p >= low) and np.all(p <= high)
    assert high[2] > 0.4 and low[0] < -0.2 and high[1] > 0.3  # straight up, back, sideways


@pytest.mark.parametrize("aspect", [372 / 251, 293 / 228, 490 / 305, 509 / 668, 827 / 928, 3.0])
@pytest.mark.parametrize("preset", list(camera.PRESETS))
def test_every_reach_point_is_inside_and_the_camera_is_as_near_as_it_can_be(aspect, preset):
    view = camera.fit(POINTS, camera.PRESETS[preset], FOV, aspect)
    assert _extent(view, aspect) <= camera.MARGIN + 1e-6
    # 3 % nearer, some point would leave the margin
    eye, at = np.asarray(view.position), np.asarray(view.look_at)
    nearer = camera.View(tuple(at + (eye - at) * 0.97), view.look_at, view.up)
    assert _extent(nearer, aspect) > camera.MARGIN
