"""URDF export: loads in yourdfpy and its TCP equals this package's FK."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yourdfpy

import kinematics
from kinematics.calibrate import random_joints
from kinematics.urdf import joint_names, to_urdf


def _flip_senses(robot):
    joints = tuple(
        dataclasses.replace(j, sense=-j.sense) if i in (1, 2, 4) else j
        for i, j in enumerate(robot.joints)
    )
    return dataclasses.replace(robot, joints=joints)


ROBOTS = {
    "thangs5": kinematics.default_robot,
    "thangs5_modified": lambda: kinematics.load_robot(
        kinematics.ROBOTS_DIR / "thangs5_modified.toml"
    ),
    "flipped_senses": lambda: _flip_senses(kinematics.default_robot()),
}


def _load(text: str, tmp_path) -> yourdfpy.URDF:
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return yourdfpy.URDF.load(str(path))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_tcp_equals_fk_on_random_configurations(name, tmp_path):
    robot = ROBOTS[name]()
    urdf = _load(to_urdf(robot), tmp_path)
    assert urdf.validate()
    assert tuple(urdf.actuated_joint_names) == joint_names()
    rng = np.random.default_rng(7)
    q_all = random_joints(robot, 200, rng)
    poses = robot.fk_batch(q_all)
    worst_mm, worst_rot = 0.0, 0.0
    for q, pose in zip(q_all, poses, strict=True):
        urdf.update_cfg(np.radians(q))
        t = urdf.get_transform("tcp", "base_link")
        worst_mm = max(worst_mm, float(np.abs(t[:3, 3] * 1000.0 - pose[:3, 3]).max()))
        worst_rot = max(worst_rot, float(np.abs(t[:3, :3] - pose[:3, :3]).max()))
    assert worst_mm < 1e-6
    assert worst_rot < 1e-9


def test_limits_geometry_and_names(tmp_path):
    robot = kinematics.default_robot()
    text = to_urdf(robot)
    root = ET.fromstring(text)
    assert root.get("name") == robot.name
    joints = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in joints] == list(joint_names())
    for j, spec in zip(joints, robot.joints, strict=True):
        lim = j.find("limit")
        assert float(lim.get("lower")) == pytest.approx(math.radians(spec.min_deg))
        assert float(lim.get("upper")) == pytest.approx(math.radians(spec.max_deg))
        assert float(lim.get("velocity")) == pytest.approx(math.radians(spec.max_speed_dps))
    assert len(list(root.iter("box"))) >= 5 + 3  # servo housings + gripper palm and fingers
    assert len(list(root.iter("cylinder"))) >= 6  # base plate + link pieces
    urdf = _load(text, tmp_path)
    assert set(urdf.link_map) >= {"base_link", "tcp", "link1", "link5"}
    # home pose: the TCP at about (256, 0, 226) mm
    urdf.update_cfg(np.zeros(5))
    np.testing.assert_allclose(urdf.get_transform("tcp")[:3, 3] * 1000, robot.position([0] * 5))
