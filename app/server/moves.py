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
from .zones import Guard, joint_samples

__all__ = ["rounded"]


def refuse(exc: PlanError) -> Refusal:
    status = 422 if exc.code in ("joint_limit", "unreachable", "validation", "keepout") else 409
    return Refusal(exc.code, exc.message, exc.allowed, status=status)


def check_joint_path(guard: Guard, q0, q1, what: str = "the move") -> None:
    """Refuse a joint-interpolated path (sampled every 0.5 deg) that enters a keep-out zone:
    a Refusal naming the zone and the part. About 35 us a sample: run it in a worker."""
    if not guard.active:
        return
    samples = joint_samples(q0, q1)
    found = guard.first_entry(samples, q0)
    if found is None:
        return
    i, hit = found
    at = ", ".join(f"{v:.1f}" for v in samples[i])
    end = "at its target" if i == len(samples) - 1 else f"on the way, at joints [{at}]"
    raise refuse(
        PlanError(
            "keepout",
            f"{what} would enter a keep-out zone {end}: {guard.words(hit)}",
            guard.refusal(hit, "target" if i == len(samples) - 1 else "path"),
        )
    )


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
    if bad := robot.gripper_violation(angle):
        g = robot.gripper
        raise Refusal(
            "joint_limit",
            bad,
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
    robot, settings: Settings, position, pitch: float | None, pct: float, guard=None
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
            guard=guard,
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
    robot, settings: Settings, caps: JogCaps, spec: JogSpec, pct: float, guard=None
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
            guard=guard,
        )

    return plan


def position_joints(
    robot, position, pitch: float | None, q_near: np.ndarray, guard: Guard | None = None
) -> np.ndarray:
    """Joint angles reaching ``position`` (nearest to ``q_near``; with a ``guard``, the
    nearest that enters no keep-out zone); Refusal if unreachable or every solution would
    enter a zone."""
    sol = motion.ik_near(robot, position, pitch, q_near)
    if sol is None:
        raise refuse(motion.unreachable(robot, position, pitch))
    if guard is None or guard.entering(q_near, sol) is None:
        return sol
    try:
        sols = robot.ik(np.asarray(position, float), pitch=pitch, q_near=np.asarray(q_near, float))
    except ValueError:
        sols = []
    if not len(sols):
        raise refuse(motion.unreachable(robot, position, pitch))
    first = None
    for sol in sols:
        hit = guard.entering(q_near, sol)
        if hit is None:
            return np.asarray(sol, float)
        first = first or hit
    where = ", ".join(f"{v:.1f}" for v in position)
    raise refuse(
        PlanError(
            "keepout",
            f"position [{where}] mm would put the arm in a keep-out zone "
            f"(every IK solution does): {guard.words(first)}",
            guard.refusal(first, "target"),
        )
    )


PATH_START_TOL_DEG = 1.0


def timed_path(
    robot, q0: np.ndarray, times, joints, pct: float, guard: Guard | None = None
) -> tuple[Trajectory, float]:
    """A recorded path from where the arm is (it must be at the path's first sample) at
    ``pct`` % of the recorded speed, slowed where a joint cap needs it; refused if a sample
    would enter a keep-out zone (``guard``)."""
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
        planned = motion.plan_timed_path(robot, times, joints, pct, vmax, amax)
    except PlanError as exc:
        raise refuse(exc) from None
    found = guard.first_entry(planned[0].q, q0) if guard is not None and guard.active else None
    if found is not None:
        i, hit = found
        raise refuse(
            PlanError(
                "keepout",
                f"the path would enter a keep-out zone at sample {i}: {guard.words(hit)}",
                guard.refusal(hit, "path"),
            )
        )
    return planned
