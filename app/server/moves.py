"""Planning the controller's moves: request checks and plans, pure functions of the robot.

A move is planned whole (limits and reachability checked before anything is sent); the
controller then hands the trajectory to the safety core, which streams it. Straight-line
plans are stepwise (``motion.PlanSteps``) so the controller can solve them in a worker thread.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import motion
from .errors import Refusal
from .motion import JogCaps, JogSpec, PlanError, PlanSteps, Trajectory
from .safety_core import rounded
from .settings import Settings

__all__ = ["rounded"]


def refuse(exc: PlanError) -> Refusal:
    status = 422 if exc.code in ("joint_limit", "unreachable", "validation") else 409
    return Refusal(exc.code, exc.message, exc.allowed, status=status)


def check_spec(robot, spec: JogSpec) -> None:
    if spec.mode == "joint":
        ok = isinstance(spec.axis, int) and 1 <= spec.axis <= len(robot.joints)
    else:
        ok = spec.axis in ("x", "y", "z", "pitch") and spec.frame in ("base", "tool")
    if not ok or spec.direction not in (1, -1):
        raise Refusal(
            "validation",
            f"bad jog {spec}: joint axis 1..5 or cartesian "
            "x/y/z/pitch in frame base/tool, direction 1 or -1",
            status=422,
        )


def check_step(spec: JogSpec) -> None:
    if spec.step is None or not 0 < abs(spec.step) <= 100:
        raise Refusal(
            "validation",
            "step must be between 0 and 100 (deg or mm)",
            allowed={"min": 0, "max": 100},
            status=422,
        )


def check_gripper(robot, angle: float) -> None:
    g = robot.gripper
    if not g.min_deg <= angle <= g.max_deg:
        raise Refusal(
            "joint_limit",
            f"gripper {angle:.1f} is outside {g.min_deg:.1f}..{g.max_deg:.1f}",
            allowed={"min": g.min_deg, "max": g.max_deg},
            status=422,
        )


def joint_move(
    robot, q0: np.ndarray, q1, pct: float, grip: tuple[float, float] | None = None
) -> Trajectory:
    """A joint-interpolated move at ``pct`` %, driving the gripper ``grip`` = (from, to)."""
    q1 = np.asarray(q1, float)
    if q1.shape != (5,):
        raise Refusal("validation", "joints needs exactly 5 values", status=422)
    g_speed = robot.gripper.max_speed_dps * pct / 100.0 if grip is not None else None
    vmax, amax = motion.joint_caps(robot, pct)
    try:
        return motion.plan_joint_move(
            robot, q0, q1, vmax, amax, gripper=grip, gripper_speed=g_speed
        )
    except PlanError as exc:
        raise refuse(exc) from None


def linear_move(
    robot, settings: Settings, position, pitch: float | None, pct: float
) -> Callable[[np.ndarray], PlanSteps]:
    """The straight-line plan from a start pose (run it with ``motion.run_plan``)."""
    vmax, amax = motion.joint_caps(robot, pct)

    def plan(q0: np.ndarray) -> PlanSteps:
        return motion.linear_plan_steps(
            robot,
            q0,
            position,
            pitch,
            vmax,
            amax,
            v_lin=settings.linear_max_mm_s * pct / 100.0,
            a_lin=settings.linear_max_mm_s2 * pct / 100.0,
        )

    return plan


def step_joint(robot, caps: JogCaps, q0: np.ndarray, spec: JogSpec, pct: float) -> Trajectory:
    """A fixed joint (or pitch) step at jog speed, the TCP under the jog cap."""
    vmax, amax = motion.joint_caps(robot, pct, caps.joint_fraction)
    try:
        q1 = motion.jog_target(robot, q0, spec, abs(spec.step))
        return motion.plan_joint_move(robot, q0, q1, vmax, amax, tcp_max=caps.tcp_max)
    except PlanError as exc:
        raise refuse(exc) from None


def step_linear(
    robot, settings: Settings, caps: JogCaps, spec: JogSpec, pct: float
) -> Callable[[np.ndarray], PlanSteps]:
    """A fixed cartesian step: a straight line at jog speed (solved in a worker)."""
    vmax, amax = motion.joint_caps(robot, pct, caps.joint_fraction)
    v_lin = min(caps.linear_mm_s * pct / 100.0, caps.tcp_max)

    def plan(q0: np.ndarray) -> PlanSteps:
        unit = motion.cart_direction(robot, q0, spec)
        return motion.linear_plan_steps(
            robot,
            q0,
            np.asarray(robot.position(q0)) + abs(spec.step) * unit,
            float(robot.tool_pitch(q0)),
            vmax,
            amax,
            v_lin=v_lin,
            a_lin=settings.linear_max_mm_s2 * pct / 100.0,
        )

    return plan


def position_joints(robot, position, pitch: float | None, q_near: np.ndarray) -> np.ndarray:
    """Joint angles reaching ``position`` (nearest to ``q_near``); Refusal if unreachable."""
    sol = motion.ik_near(robot, position, pitch, q_near)
    if sol is None:
        raise refuse(motion.unreachable(robot, position, pitch))
    return sol


PATH_START_TOL_DEG = 1.0


def timed_path(robot, q0: np.ndarray, times, joints, pct: float) -> tuple[Trajectory, float]:
    """A recorded path from where the arm is (it must be at the path's first sample) at
    ``pct`` % of the recorded speed, slowed where a joint cap needs it."""
    first = np.asarray(joints[0], float) if len(joints) else None
    if first is not None and first.shape == q0.shape:
        off = float(np.abs(first - q0).max())
        if off > PATH_START_TOL_DEG:
            raise Refusal(
                "not_at_start",
                f"the path starts at {rounded(first)} deg, {off:.1f} deg from where the arm is; "
                "move there first (a path step in a program does)",
                {"start": rounded(first)},
                status=409,
            )
    vmax, amax = motion.joint_caps(robot, 100.0)
    try:
        return motion.plan_timed_path(robot, times, joints, pct, vmax, amax)
    except PlanError as exc:
        raise refuse(exc) from None
