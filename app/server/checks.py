"""The joint and gripper range checks of a request, as refusals (``joint_limit``, 422).

One check (``motion.limit_violations``: the robot's, with its one tolerance), one refusal
shape for every door (``motion.limit_allowed``). ``where`` names the field in the message.
"""

from __future__ import annotations

from typing import Any

from .errors import Refusal
from .motion import limit_allowed, limit_violations


def check_joints(robot: Any, joints: list[float], where: str = "joints") -> None:
    if robot is None:
        return
    problems = limit_violations(robot, joints)
    if problems:
        raise Refusal(
            "joint_limit",
            f"{where}: " + "; ".join(problems),
            allowed=limit_allowed(robot),
            status=422,
        )


def check_gripper(robot: Any, gripper: float | None, where: str = "gripper") -> None:
    if robot is None or gripper is None:
        return
    if bad := robot.gripper_violation(gripper, where):
        g = robot.gripper
        raise Refusal(
            "joint_limit",
            bad,
            allowed={"gripper": [g.min_deg, g.max_deg]},
            status=422,
        )
