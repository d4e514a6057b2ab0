"""The last pose the arm was known to hold, kept in the store across restarts.

Hobby servos have no position feedback: after a restart the only honest guess of where the
arm is comes from the last pose saved while it was powered. A stored value that is missing,
malformed or outside the joint limits falls back to the robot's home pose.
"""

from __future__ import annotations

import contextlib
import json
import logging
import time

import numpy as np

from . import motion

log = logging.getLogger("armpendant.controller")

LAST_POSE_KEY = "last_pose"
PERSIST_EVERY_S = 1.0


class PoseMemory:
    def __init__(self, store, robot) -> None:
        self.store, self.robot = store, robot
        self._last_save = 0.0
        self._saved: list[float] | None = None

    def _default_gripper(self) -> float:
        """Where the firmware and the simulated arm boot the gripper (one rule, in kinematics)."""
        return float(self.robot.gripper.home_deg)

    def load(self) -> tuple[np.ndarray, float]:
        """(joints, gripper) as last saved, or (home, gripper centre) when unusable."""
        home = np.array(self.robot.home, float)
        grip = self._default_gripper()
        try:
            value = self.store.get_setting(LAST_POSE_KEY) if self.store else None
        except Exception:
            log.exception("reading last_pose failed")
            value = None
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                value = json.loads(value)
        if isinstance(value, dict):
            value = [*value.get("joints", []), value.get("gripper", grip)]
        try:
            vals = [float(v) for v in value]
            q = np.array(vals[:5], float)
            if len(q) == 5 and not motion.limit_violations(self.robot, q):
                return q, float(vals[5]) if len(vals) > 5 else grip
        except (TypeError, ValueError):
            pass
        return home, grip

    def save(self, pose: list[float], *, force: bool = False) -> None:
        """Store ``[j1..j5, gripper]``; unchanged poses are not rewritten, and without
        ``force`` at most once per :data:`PERSIST_EVERY_S`."""
        if self.store is None:
            return
        now = time.monotonic()
        if not force and now - self._last_save < PERSIST_EVERY_S:
            return
        if pose == self._saved:
            return
        self._last_save = now
        try:
            self.store.set_setting(LAST_POSE_KEY, pose)
            self._saved = pose
        except Exception:
            log.exception("saving last_pose failed")
