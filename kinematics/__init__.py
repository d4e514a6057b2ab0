"""Kinematics of the 5-axis arm: robot file, FK, orientation, Jacobian, IK. Pure math, no I/O
except the robot-file loader."""

from kinematics.calibrate import CalibrationResult
from kinematics.ik import IKResult
from kinematics.model import Gripper, Joint, RobotFileError, ServoMap, ToolRow
from kinematics.orientation import rotation_to_ypr, ypr_to_rotation
from kinematics.robot import DEFAULT_ROBOT_FILE, ROBOTS_DIR, RobotModel, default_robot, load_robot
from kinematics.urdf import to_urdf
from kinematics.verify import VerificationReport, compare_positions

__all__ = [
    "DEFAULT_ROBOT_FILE",
    "ROBOTS_DIR",
    "CalibrationResult",
    "Gripper",
    "IKResult",
    "Joint",
    "RobotFileError",
    "RobotModel",
    "ServoMap",
    "ToolRow",
    "VerificationReport",
    "compare_positions",
    "default_robot",
    "load_robot",
    "rotation_to_ypr",
    "to_urdf",
    "ypr_to_rotation",
]
