"""Rendered photos with known truth, shared by the camera tests (made on the fly, cached)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from app.camera import render
from app.camera.intrinsics import Camera
from kinematics.camera import plan, poses, targets
from kinematics.robot import default_robot

TARGETS = targets.load()
ROBOT = default_robot()
CAM = render.phone_camera()
TRUE_CAMERA = Camera(CAM.K, CAM.dist, CAM.size)
HORNS_DEG = np.array([2.0, -3.0, 1.5, 0.0, -2.5])  # the injected servo-horn offsets
# The sheet as placed (off the outline by some mm and tilted; its yaw within the outline's
# sigma) and the cube as clipped (off by mm and degrees; its roll about joint 5 small).
SHEET_TRUE = TARGETS.sheet.base() @ poses.transform(np.radians([0.4, -0.3, 0.2]), [6.0, -4.0, 0.5])
MOUNT_TRUE = poses.transform(np.radians([1.5, 0.15, -1.0]), [3.0, -2.0, 4.0]) @ TARGETS.cube.mount()


@cache
def scene() -> render.Scene:
    return render.Scene(TARGETS, CAM)


@dataclass(frozen=True)
class Shot:
    q: np.ndarray
    jpeg: bytes
    T_sheet_cube: np.ndarray  # truth
    tcp_true: np.ndarray  # the TCP where the arm really is, base frame


def arm_shots(n: int, *, dq=None, sheet=None, mount=None, seed: int = 1) -> list[Shot]:
    """``n`` photos of the arm at the measuring poses, each with its own blur, light, noise."""
    rng = np.random.default_rng(seed)
    T_sb = TARGETS.sheet.base() if sheet is None else sheet
    T_tc = TARGETS.cube.mount() if mount is None else mount
    dq = np.zeros(5) if dq is None else np.asarray(dq, dtype=float)
    qs = plan.measuring_poses(ROBOT, n, face_normals=TARGETS.cube.face_normals_tcp())
    out = []
    for q in qs:
        T_cs, T_cc = render.arm_view(TARGETS, ROBOT, q, T_sb, T_tc, rng, dq)
        look = render.Look(
            blur_px=rng.uniform(0.6, 1.3), light_min=rng.uniform(0.5, 0.8),
            noise=rng.uniform(2.0, 4.0), jpeg_quality=int(rng.integers(75, 92)),
        )  # fmt: skip
        jpeg = scene().arm_photo(T_cs, T_cc, look, rng)
        T_sc = poses.invert(T_cs) @ T_cc
        out.append(Shot(q, jpeg, T_sc, ROBOT.fk(q + dq)[:3, 3]))
    return out
