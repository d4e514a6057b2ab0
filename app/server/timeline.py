"""A program's planned motion against time, for the page's plot (issue 15 item 4).

Each step adds to the timeline what it does (``Step.timeline``, one home per step type):
moves are planned with the controller's own planners (``moves.joint_move`` and the 2 mm
straight-line planner, the same speed and acceleration caps), the gripper moves at its
speed, a wait holds, a speed step changes the override for the moves after it. Pure: the
robot, the program's positions and the start pose in, plain numbers out (a worker runs it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import motion, moves
from .errors import Refusal
from .motion import PlanError, Trajectory

SAMPLE_S = 0.04  # the plot's resolution: 25 samples a second of motion
MAX_SAMPLES = 2000  # a long program is thinned to this many samples


@dataclass
class Timeline:
    """The builder a step adds to, and the result (:meth:`as_dict`)."""

    robot: Any
    positions: dict[int, Any]
    q: np.ndarray
    gripper: float
    percent: float
    settings: Any  # the server's Settings: the straight-line speed caps
    t: list[float] = field(default_factory=list)
    qs: list[np.ndarray] = field(default_factory=list)
    grips: list[float] = field(default_factory=list)
    steps: list[dict] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    stopped: bool = False  # a step the arm would refuse: nothing after it is planned

    def __post_init__(self) -> None:
        self.q = np.asarray(self.q, float)
        self._sample()

    @property
    def now(self) -> float:
        return self.t[-1] if self.t else 0.0

    def _sample(self, dt: float = 0.0) -> None:
        self.t.append(self.now + dt)
        self.qs.append(self.q.copy())
        self.grips.append(float(self.gripper))

    def _run(self, traj: Trajectory) -> None:
        t0 = self.now
        n = max(1, int(np.ceil(traj.duration / SAMPLE_S)))
        for k in range(1, n + 1):
            t = traj.duration * k / n
            self.q = traj.at(t)
            if traj.gripper is not None:
                g0, g1 = traj.gripper
                self.gripper = g0 + (g1 - g0) * min(1.0, t / max(traj.duration, 1e-9))
            self.t.append(t0 + t)
            self.qs.append(self.q.copy())
            self.grips.append(float(self.gripper))

    def refuse(self, message: str) -> None:
        self.problems.append(message)
        self.stopped = True

    def joint_move(self, joints, percent: float | None) -> None:
        pct = self.percent if percent is None else float(percent)
        try:
            self._run(moves.joint_move(self.robot, self.q, joints, pct))
        except Refusal as exc:
            self.refuse(exc.message)

    def linear_move(self, position, pitch: float, percent: float | None) -> None:
        pct = self.percent if percent is None else float(percent)
        plan = moves.linear_move(self.robot, self.settings, position, pitch, pct)
        try:
            traj = motion.run_plan(plan(self.q))
        except PlanError as exc:
            self.refuse(exc.message)
            return
        self._run(traj)

    def path(self, times, joints, percent: float) -> None:
        """A recorded path at ``percent`` % of its own speed (the override does not scale it,
        as ``MotionController.move_path``)."""
        try:
            traj, _ = moves.timed_path(self.robot, self.q, times, joints, percent)
        except Refusal as exc:
            self.refuse(exc.message)
            return
        self._run(traj)

    def gripper_to(self, angle: float) -> None:
        speed = max(self.robot.gripper.max_speed_dps * self.percent / 100.0, 1.0)
        g0, duration = self.gripper, abs(angle - self.gripper) / speed
        n = max(1, int(np.ceil(duration / SAMPLE_S)))
        t0 = self.now
        for k in range(1, n + 1):
            self.gripper = g0 + (angle - g0) * k / n
            self.t.append(t0 + duration * k / n)
            self.qs.append(self.q.copy())
            self.grips.append(float(self.gripper))

    def hold(self, seconds: float) -> None:
        if seconds > 0:
            self._sample(float(seconds))

    def as_dict(self) -> dict[str, Any]:
        t = np.asarray(self.t)
        q = np.asarray(self.qs)
        tcp = np.asarray(self.robot.fk_batch(q))[:, :3, 3] if len(q) else np.zeros((0, 3))
        dt = np.diff(t)
        moving = dt > 1e-9
        speed = np.zeros(len(t))
        qdot = np.zeros((len(t), q.shape[1] if q.ndim == 2 else 0))
        if len(t) > 1:
            seg = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
            speed[1:][moving] = seg[moving] / dt[moving]
            qdot[1:][moving] = np.abs(np.diff(q, axis=0))[moving] / dt[moving][:, None]
        keep = np.arange(len(t))
        if len(t) > MAX_SAMPLES:  # thin evenly, keeping the last sample
            keep = np.unique(np.r_[np.linspace(0, len(t) - 1, MAX_SAMPLES).astype(int)])
        joints = [
            {
                "joint": i,
                "name": j.name,
                "min": j.min_deg,
                "max": j.max_deg,
                "max_speed": j.max_speed_dps,
                "peak_speed": round(float(qdot[:, i - 1].max()) if len(qdot) else 0.0, 2),
            }
            for i, j in enumerate(self.robot.joints, start=1)
        ]
        return {
            "duration": round(float(t[-1]) if len(t) else 0.0, 3),
            "t": [round(float(v), 3) for v in t[keep]],
            "joints_deg": [[round(float(v), 2) for v in row] for row in q[keep]],
            "gripper_deg": [round(self.grips[k], 1) for k in keep],
            "tcp_speed_mm_s": [round(float(v), 1) for v in speed[keep]],
            "tcp_limit_mm_s": self.settings.linear_max_mm_s,
            "joints": joints,
            "gripper": {"min": self.robot.gripper.min_deg, "max": self.robot.gripper.max_deg},
            "steps": self.steps,
            "problems": self.problems,
            "complete": not self.stopped,
        }


def program_timeline(
    robot,
    steps,
    positions: dict[int, Any],
    start_q,
    gripper: float,
    percent: float,
    settings: Any,
) -> dict[str, Any]:
    """One pass of ``steps`` from ``start_q`` at the override ``percent``."""
    tl = Timeline(robot, positions, start_q, gripper, percent, settings)
    for n, step in enumerate(steps, start=1):
        t0 = tl.now
        step.timeline(tl, n)
        tl.steps.append({"n": n, "type": step.type, "t0": round(t0, 3), "t1": round(tl.now, 3)})
        if tl.stopped:
            tl.problems[-1] = f"step {n}: {tl.problems[-1]}"
            break
    return tl.as_dict()
