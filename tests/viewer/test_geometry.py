"""Drawing helpers: quaternions, link solids that reproduce the kinematic chain, gripper gap."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.viewer.geometry import finger_gap_mm, link_solids, quat_wxyz, z_to
from app.viewer.targets import _rotation
from kinematics import default_robot

ROBOT = default_robot()
LO = np.array([j.min_deg for j in ROBOT.joints])
HI = np.array([j.max_deg for j in ROBOT.joints])
fractions = st.lists(st.floats(0, 1), min_size=5, max_size=5).map(np.array)


def _random_rotation(v: np.ndarray) -> np.ndarray:
    q = v / np.linalg.norm(v)
    return _rotation(q)


@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_quaternion_round_trip(v):
    R = _random_rotation(np.array(v))
    assert np.allclose(_rotation(quat_wxyz(R)), R, atol=1e-9)


@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_z_to_turns_z_onto_direction(v):
    d = np.array(v) / np.linalg.norm(v)
    assert np.allclose(_rotation(z_to(d)) @ [0, 0, 1], d, atol=1e-9)


def test_z_to_handles_straight_down():
    assert np.allclose(_rotation(z_to([0, 0, -1])) @ [0, 0, 1], [0, 0, -1])


SOLIDS, LOOSE = link_solids(ROBOT.link_frames, [np.asarray(ROBOT.home), (LO + HI) / 2, LO, HI])


def test_every_link_of_the_chain_is_carried_by_one_frame():
    assert LOOSE == []
    assert len(SOLIDS) == 6
    assert sum(s.length for s in SOLIDS) > 400  # the arm is ~0.5 m of links


@settings(max_examples=60)
@given(fractions)
def test_link_solids_follow_the_chain_at_any_pose(f):
    """Placing each solid by its carrier frame lands its ends on consecutive joint origins."""
    q = LO + (HI - LO) * f
    F = ROBOT.link_frames(q)
    origins = {tuple(np.round(T[:3, 3], 6)) for T in F}
    for s in SOLIDS:
        T = F[s.frame]
        for p in (s.start, s.end):
            world = T[:3, :3] @ p + T[:3, 3]
            assert min(np.linalg.norm(world - np.array(o)) for o in origins) < 1e-6


def test_finger_gap():
    assert finger_gap_mm(0, 0, 90, 40) == 0
    assert finger_gap_mm(90, 0, 90, 40) == 40
    assert finger_gap_mm(45, 0, 90, 40) == 20
    assert finger_gap_mm(200, 0, 90, 40) == 40
