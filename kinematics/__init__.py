"""Kinematics of the 5-axis arm: robot file, FK, orientation, Jacobian, IK. Pure math, no I/O
except the robot-file loader."""

from kinematics.model import Gripper, Joint, RobotFileError, ServoMap, ToolRow
from kinematics.orientation import rotation_to_ypr, ypr_to_rotation
from kinematics.robot import DEFAULT_ROBOT_FILE, ROBOTS_DIR, RobotModel, default_robot, load_robot

__all__ = [
    "DEFAULT_ROBOT_FILE",
    "ROBOTS_DIR",
    "Gripper",
    "Joint",
    "RobotFileError",
    "RobotModel",
    "ServoMap",
    "ToolRow",
    "default_robot",
    "load_robot",
    "rotation_to_ypr",
    "ypr_to_rotation",
]
