"""The last pose the arm was known to hold, and the E-stop latch, kept in the store across
restarts.

Hobby servos have no position feedback: after a restart the only honest guess of where the
arm is comes from the last pose saved while it was powered. A stored value that is missing,
malformed or outside the joint limits falls back to the robot's home pose.

Saving is called from the event loop (the controller's 50 Hz task), so it never touches the
store there: it hands the pose to one writer thread (latest pose wins) and returns. A store
busy with a long transaction (a big import) then delays the write, never the loop. ``load``
after the first one answers from memory for the same reason.

The E-stop latch goes through the same writer, at once (no rate limit): a server restarted
after an E-stop, with the arm power-cycled or not, comes back latched until a reset.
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
ESTOP_KEY = "estop_latch"
PERSIST_EVERY_S = 1.0


class PoseMemory:
    def __init__(self, store, robot) -> None:
        self.store, self.robot = store, robot
        self._last_save = 0.0
        self._saved: list[float] | None = None  # the last pose handed to the writer
        self._known: object = None  # the stored value as this process last knew it
        self._cond = threading.Condition()
        self._pending: dict[str, object] = {}  # store setting -> value, newest wins
        self._busy = False
        self._closed = False
        self._writer: threading.Thread | None = None

    def _default_gripper(self) -> float:
        """Where the firmware and the simulated arm boot the gripper (one rule, in kinematics)."""
        return float(self.robot.gripper.home_deg)

    def _stored(self) -> object:
        if self._known is not None:
            return self._known
        try:
            value = self.store.get_setting(LAST_POSE_KEY) if self.store else None
        except Exception:
            log.exception("reading last_pose failed")
            value = None
        self._known = value
        return value

    def load(self) -> tuple[np.ndarray, float]:
        """(joints, gripper) as last saved, or (home, gripper centre) when unusable."""
        home = np.array(self.robot.home, float)
        grip = self._default_gripper()
        value = self._stored()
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
        """Queue ``[j1..j5, gripper]`` for the writer; unchanged poses are not rewritten, and
        without ``force`` at most once per :data:`PERSIST_EVERY_S`. Never blocks."""
        if self.store is None:
            return
        now = time.monotonic()
        if not force and now - self._last_save < PERSIST_EVERY_S:
            return
        if pose == self._saved:
            return
        self._last_save = now
        self._saved = self._known = list(pose)
        self._queue(LAST_POSE_KEY, list(pose))

    def load_latch(self) -> str | None:
        """The message of the E-stop latch kept from before, or None when it was not latched
        (or cannot be read: then nothing was kept)."""
        try:
            value = self.store.get_setting(ESTOP_KEY) if self.store else None
        except Exception:
            log.exception("reading the kept E-stop latch failed")
            return None
        if isinstance(value, dict) and value.get("latched"):
            return str(value.get("message") or "")
        return None

    def save_latch(self, latched: bool, message: str = "") -> None:
        """Queue the latch (or its reset) for the writer. Never blocks."""
        if self.store is not None:
            self._queue(ESTOP_KEY, {"latched": bool(latched), "message": message})

    def _queue(self, key: str, value: object) -> None:
        with self._cond:
            if self._closed:
                return
            self._pending[key] = value
            if self._writer is None:
                self._writer = threading.Thread(target=self._write_loop, name="pose-writer")
                self._writer.daemon = True
                self._writer.start()
            self._cond.notify_all()

    def _write_loop(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._closed:
                    self._cond.wait()
                items, self._pending = self._pending, {}
                if not items:
                    return
                self._busy = True
            retry = False
            for key, value in items.items():
                try:
                    self.store.set_setting(key, value)
                except Exception as exc:  # e.g. another process's long import: try again
                    log.warning("saving %s failed (will retry): %r", key, exc)
                    if key == LAST_POSE_KEY:
                        self._saved = None  # the next save writes it
                    else:
                        retry = True
                        with self._cond:
                            self._pending.setdefault(key, value)  # unless a newer one came
            with self._cond:
                self._busy = False
                self._cond.notify_all()
                if retry and not self._closed:
                    self._cond.wait(0.2)

    def flush(self, timeout: float | None = None) -> bool:
        """Wait until every queued pose is in the store (for shutdown and tests)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._pending and not self._busy, timeout)

    def close(self, timeout: float = 10.0) -> None:
        """Write the last queued pose, then stop the writer."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
            writer = self._writer
        if writer is not None:
            writer.join(timeout)
