"""The servo pulse mapping (kinematics.model.ServoMap): the robot file's formula, trim, clamping;
and where the gripper boots (Gripper.home_deg)."""

from __future__ import annotations

import copy
import dataclasses

import pytest
from hypothesis import given
from hypothesis import strategies as st

import kinematics
from kinematics import ServoMap
from kinematics.model import parse_robot
from tests.support.robots import SHIPPED

servos = st.builds(
    ServoMap,
    pin=st.integers(0, 19),
    center_deg=st.floats(-90, 90),
    us_per_deg=st.floats(5, 20),
    sense=st.sampled_from((1, -1)),
    min_us=st.integers(400, 1400).map(float),
    max_us=st.integers(1600, 2600).map(float),
)
angles = st.floats(-200, 200)
trims = st.integers(-200, 200)


@given(servos, angles, trims)
def test_pulse_is_the_robot_files_formula_clamped(s: ServoMap, q: float, trim: int) -> None:
    # written out as the robot file's comment states it, not through the class
    raw = 1500 + s.sense * (q - s.center_deg) * s.us_per_deg + trim
    assert s.raw_pulse_us(q, trim) == pytest.approx(raw, abs=1e-9)
    assert s.pulse_us(q, trim) == pytest.approx(min(max(raw, s.min_us), s.max_us), abs=1e-9)
    assert s.min_us <= s.pulse_us(q, trim) <= s.max_us


@given(servos, angles)
def test_trim_defaults_to_zero_and_shifts_inside_the_range(s: ServoMap, q: float) -> None:
    assert s.pulse_us(q) == s.pulse_us(q, 0)
    base = s.raw_pulse_us(q)
    if s.min_us + 50 <= base <= s.max_us - 50:
        assert s.pulse_us(q, 25) == pytest.approx(base + 25)
        assert s.pulse_us(q, -25) == pytest.approx(base - 25)


def test_sense_mirrors_about_the_centre() -> None:
    s = ServoMap(pin=3, center_deg=10.0, us_per_deg=10.0, sense=1, min_us=500, max_us=2500)
    m = dataclasses.replace(s, sense=-1)
    assert s.pulse_us(10.0) == m.pulse_us(10.0) == 1500.0
    assert s.pulse_us(40.0) == 1800.0 and m.pulse_us(40.0) == 1200.0
    assert s.pulse_us(500.0) == 2500.0 and m.pulse_us(500.0) == 500.0  # clamped


def _gripper_with(center: float):
    data = copy.deepcopy(SHIPPED)
    data["gripper"].update(min_deg=10.0, max_deg=80.0, closed_deg=10.0, open_deg=80.0)
    data["gripper"]["servo"]["center_deg"] = center
    return parse_robot(data).gripper


def test_gripper_boots_at_its_servo_centre_clamped_into_its_limits() -> None:
    g = kinematics.default_robot().gripper
    assert g.home_deg == g.servo.center_deg == 45.0
    assert _gripper_with(30.0).home_deg == 30.0
    low = _gripper_with(5.0)  # the limits 10..80 still fit the servo, the centre does not
    assert low.home_deg == low.min_deg == 10.0
    high = _gripper_with(85.0)
    assert high.home_deg == high.max_deg == 80.0
