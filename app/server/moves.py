"""Joint and straight-line moves, part of the :class:`MotionController`.

A move is planned whole (limits and reachability checked before anything is sent), then the
controller's loop streams it. Straight-line plans solve in a worker thread.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import numpy as np

from . import motion
from .errors import Refusal
from .motion import PlanError, PlanSteps


def rounded(values) -> list[float]:
    """Angles as the API and the serial lines carry them: 0.1 degree."""
    return [round(float(v), 1) for v in values]


class MoveMixin:
    """Move methods of the controller (they share its state; see controller.py)."""

    async def move_joints(
        self,
        joints,
        *,
        gripper: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
    ) -> dict:
        self._check_can_move(client_id)
        q1 = np.asarray(joints, float)
        if q1.shape != (5,):
            raise Refusal("validation", "joints needs exactly 5 values", status=422)
        pct = self._percent(speed_percent)
        grip = None
        g_speed = None
        if gripper is not None:
            self._check_gripper(gripper)
            grip = (self.gripper, float(gripper))
            g_speed = self.robot.gripper.max_speed_dps * pct / 100.0
        vmax, amax = motion.joint_caps(self.robot, pct)
        try:
            traj = motion.plan_joint_move(
                self.robot, self._q, q1, vmax, amax, gripper=grip, gripper_speed=g_speed
            )
        except PlanError as exc:
            raise self._refuse(exc) from None
        if grip is not None and abs(grip[1] - grip[0]) > 0.05:
            speed = max(1.0, abs(grip[1] - grip[0]) / max(traj.duration, 1e-3))
            self._target_g = grip[1]
            self._fire(
                self.link.gripper(
                    round(grip[1], 1), speed=round(min(speed, self.robot.gripper.max_speed_dps), 1)
                )
            )
        self._begin(traj, "moving")
        return {"duration": round(traj.duration, 3), "target": rounded(traj.target)}

    async def move_linear(
        self,
        position,
        *,
        pitch: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
    ) -> dict:
        self._check_can_move(client_id)
        pct = self._percent(speed_percent)
        vmax, amax = motion.joint_caps(self.robot, pct)

        def plan(q0: np.ndarray) -> PlanSteps:
            return motion.linear_plan_steps(
                self.robot,
                q0,
                position,
                pitch,
                vmax,
                amax,
                v_lin=self.settings.linear_max_mm_s * pct / 100.0,
                a_lin=self.settings.linear_max_mm_s2 * pct / 100.0,
            )

        traj = await self._plan_off_loop(client_id, plan)
        self._begin(traj, "moving")
        return {"duration": round(traj.duration, 3), "target": rounded(traj.target)}

    async def _plan_off_loop(self, client_id: str, plan: Callable[[np.ndarray], PlanSteps]):
        """Solve a straight-line plan (an IK per 2 mm: tens of ms) in a worker thread, so the
        state stream, heartbeats and an E-stop are served meanwhile (``armpendant serve``
        shortens the GIL switch interval so the loop gets it back quickly). A stop, E-stop or
        fault in between abandons the plan; a plan from a stale pose never runs."""
        q0, drops = self._q.copy(), self._drops

        def stopped() -> bool:  # a stop meanwhile: do not finish the plan
            return drops != self._drops

        self._planning = True
        try:
            traj = await asyncio.to_thread(motion.run_plan, plan(q0), stopped)
        except PlanError as exc:
            raise self._refuse(exc) from None
        finally:
            self._planning = False
        if traj is None or drops != self._drops:
            raise Refusal(
                "stopped",
                "the arm was stopped while this move was being planned; it was not started",
                allowed={"actions": ["move"]},
            )
        self._check_can_move(client_id)
        if not np.array_equal(q0, self._q):
            raise Refusal(
                "busy",
                "the arm moved while this move was being planned: send it again",
                allowed={"actions": ["move"]},
            )
        return traj

    def plan_position_joints(self, position, pitch: float | None = None) -> np.ndarray:
        """Joint angles reaching ``position`` (nearest to now); Refusal if unreachable."""
        sol = motion.ik_near(self.robot, position, pitch, self._q)
        if sol is None:
            raise self._refuse(motion.unreachable(self.robot, position, pitch))
        return sol

    async def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no move or jog is active; False on timeout."""
        try:
            await asyncio.wait_for(self._idle.wait(), timeout)
        except TimeoutError:
            return False
        return True
