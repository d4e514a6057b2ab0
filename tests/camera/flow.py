"""Photos for the server's measure flow: the poses the server planned, rendered with the
horns, the sheet and the cube off as scenes.py injects them (the server knows none of it)."""

from __future__ import annotations

import numpy as np

from app.camera import render
from tests.camera import scenes


def pose_photo(q, k: int) -> bytes:
    rng = np.random.default_rng(100 + k)
    T_cs, T_cc = render.arm_view(
        scenes.TARGETS, scenes.ROBOT, np.asarray(q, dtype=float), scenes.SHEET_TRUE,
        scenes.MOUNT_TRUE, rng, scenes.HORNS_DEG,
    )  # fmt: skip
    look = render.Look(blur_px=rng.uniform(0.6, 1.2), light_min=0.6, noise=3.0, jpeg_quality=85)
    return scenes.scene().arm_photo(T_cs, T_cc, look, rng)


def expected_trims() -> list[int]:
    from kinematics.camera import handeye

    return handeye.trims_us(scenes.ROBOT, scenes.HORNS_DEG)
