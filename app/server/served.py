"""The robot and keep-out zones ``armpendant serve`` moves with, for commands that must give
the same answers (``armpendant ik``): the robot file narrowed by the data directory's bring-up
overlay, and the zones of ``--keepout`` or else the robot file's ``[keepout]``."""

from __future__ import annotations

from pathlib import Path

from kinematics.keepout import KeepOut, Zones


def served_robot(robot_file: str | Path | None, data: str | Path | None):
    """The robot file (default the shipped arm) with the captured limits and gripper angles of
    the data directory (``--data``, ``ARMPENDANT_DATA`` or the default one) applied."""
    import kinematics
    from app.paths import data_dir

    from . import bringup

    robot = kinematics.load_robot(robot_file) if robot_file else kinematics.default_robot()
    overlay = bringup.load(data_dir(data, create=False), robot)
    limits = tuple(tuple(lim) if lim else None for lim in overlay.limits)
    return bringup.narrow(robot, (limits, overlay.gripper_open, overlay.gripper_closed))


def served_zones(robot, keepout_file: str | Path | None) -> Zones:
    """``--keepout FILE``'s zones, else the robot file's (zones.zones_of)."""
    from kinematics.model import read_keepout_file

    from .zones import zones_of

    return zones_of(robot, read_keepout_file(keepout_file) if keepout_file else None)


def served_keepout(robot, keepout_file: str | Path | None) -> KeepOut:
    """The zones as the check the IK takes (kinematics.ik: ``zones=``)."""
    return KeepOut(robot.chain, served_zones(robot, keepout_file))
