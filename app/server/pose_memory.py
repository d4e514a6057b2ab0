"""The last pose the arm was known to hold, kept in the store across restarts.

Hobby servos have no position feedback: after a restart the only honest guess of where the
arm is comes from the last pose saved while it was powered. A stored value that is missing,
malformed or outside the joint limits falls back to the robot's home pose.

Saving is a store write with an fsync (up to tens of ms): it runs on a writer thread of its
own, the newest pose winning, so the event loop (the motion loop, the deadman) never waits
on the disk; ``flush`` waits for the last one (at shutdown).
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time

import numpy as np

from . import motion

log = logging.getLogger("armpendant.controller")

LAST_POSE_KEY = "last_pose"
PERSIST_EVERY_S = 1.0


class _Writer:
    """One daemon thread writing the newest pose handed to it (older unwritten ones go)."""

    def __init__(self, store) -> None:
        self.store = store
        self._cond = threading.Condition()
        self._pending: list[float] | None = None
        self._busy = False
        self._thread: threading.Thread | None = None

    def put(self, pose: list[float]) -> None:
        with self._cond:
            self._pending = pose
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="pose-writer", daemon=True)
                self._thread.start()
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None:
                    self._cond.wait()
                pose, self._pending, self._busy = self._pending, None, True
            try:
                self.store.set_setting(LAST_POSE_KEY, pose)
            except Exception:
                log.exception("saving last_pose failed")
            with self._cond:
                self._busy = False
                self._cond.notify_all()

    def flush(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._cond.wait_for(lambda: self._pending is None and not self._busy, timeout)


class PoseMemory:
    def __init__(self, store, robot) -> None:
        self.store, self.robot = store, robot
        self._last_save = 0.0
        self._saved: list[float] | None = None
        self._writer = _Writer(store) if store is not None else None

    def _default_gripper(self) -> float:
        """Where the firmware and the simulated arm boot the gripper (one rule, in kinematics)."""
        return float(self.robot.gripper.home_deg)

    def load(self) -> tuple[np.ndarray, float]:
        """(joints, gripper) as last saved, or (home, gripper centre) when unusable."""
        home = np.array(self.robot.home, float)
        grip = self._default_gripper()
        try:
            if self._saved is not None:  # saved by this process: no read (the writer may be busy)
                value = self._saved
            else:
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
        self._saved = pose
        self._writer.put(pose)

    def flush(self, timeout: float = 5.0) -> None:
        """Wait until the last pose handed to :meth:`save` is in the store."""
        if self._writer is not None:
            self._writer.flush(timeout)
