"""The one tool-pitch function and the batch yaw-pitch-roll (the positions list's TCP): each
agrees with its definition, gimbal lock included."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics
from kinematics.orientation import (
    approach_pitch,
    rotation_to_ypr,
    rotation_to_ypr_batch,
    ypr_to_rotation,
)

ROBOT = kinematics.default_robot()
LO = np.array([j.min_deg for j in ROBOT.joints])
HI = np.array([j.max_deg for j in ROBOT.joints])


@pytest.mark.parametrize(("az", "pitch"), [(1.0, 90.0), (-1.0, -90.0), (0.0, 0.0), (0.5, 30.0)])
def test_approach_pitch_is_the_elevation_of_the_tool_axis(az, pitch):
    assert approach_pitch(az) == pytest.approx(pitch)


def test_approach_pitch_clamps_rounding_past_one():
    assert approach_pitch(1.0 + 1e-12) == 90.0


def test_the_robots_tool_pitch_is_the_approach_pitch_of_its_fk():
    rng = np.random.default_rng(3)
    for q in rng.uniform(LO, HI, size=(50, 5)):
        T = np.asarray(ROBOT.fk(q), float)
        assert ROBOT.tool_pitch(q) == pytest.approx(approach_pitch(T[2, 2]), abs=1e-9)


angle = st.floats(-179.0, 179.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(angle, st.floats(-89.9, 89.9), angle), min_size=1, max_size=20))
def test_the_batch_pitch_is_the_row_by_row_pitch(ypr):
    R = np.array([ypr_to_rotation(*a) for a in ypr])
    expected = np.array([rotation_to_ypr(r) for r in R])
    np.testing.assert_allclose(rotation_to_ypr_batch(R), expected, atol=1e-9)


def test_the_batch_pitch_at_gimbal_lock_and_on_fk_poses():
    home = np.asarray(ROBOT.home, float)  # the shipped arm is in gimbal lock at home
    rng = np.random.default_rng(5)
    Q = np.vstack([home, rng.uniform(LO, HI, size=(200, 5))])
    R = np.array([np.asarray(ROBOT.fk(q), float)[:3, :3] for q in Q])
    T = np.vstack([R, [ypr_to_rotation(30, 90, 0), ypr_to_rotation(-40, -90, 0)]])
    expected = np.array([rotation_to_ypr(t) for t in T])
    np.testing.assert_allclose(rotation_to_ypr_batch(T), expected, atol=1e-9)
    assert math.isclose(abs(expected[0][1]), 90.0)  # home's pitch: the lock case was tested
