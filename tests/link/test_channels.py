"""The link's channels come from the kinematics model: same limits, speeds, homes and servo
pulses for every joint and angle; a bad robot file fails with the kinematics loader's error; the
firmware header generator reads the same model."""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import math
import re
import tomllib

import pytest
from hypothesis import given
from hypothesis import strategies as st

import kinematics
from app.link.channels import Servo, channels_from_model, load_channels
from app.link.sim import SimArm
from kinematics import RobotFileError
from kinematics.model import parse_robot
from tests.conftest import REPO

ROBOT_FILES = sorted(kinematics.ROBOTS_DIR.glob("*.toml"))
SHIPPED = tomllib.loads(kinematics.DEFAULT_ROBOT_FILE.read_text())
TRIM_MAX_US = 200  # firmware/src/settings.h


def _parts(model: kinematics.RobotModel) -> list:
    return [*model.joints, model.gripper]


def test_channels_are_the_models_joints_and_gripper() -> None:
    for path in ROBOT_FILES:
        model, chans = kinematics.load_robot(path), load_channels(path)
        assert [c.index for c in chans] == [1, 2, 3, 4, 5, 6]
        for c, part in zip(chans, _parts(model), strict=True):
            assert (c.name, c.min_deg, c.max_deg, c.max_speed_dps) == (
                part.name, part.min_deg, part.max_deg, part.max_speed_dps,
            )  # fmt: skip
            assert isinstance(c.servo, Servo)
            assert dataclasses.asdict(c.servo) == dataclasses.asdict(part.servo)
        assert [c.home for c in chans] == [*model.home, model.gripper.home_deg]
    assert load_channels() == load_channels(kinematics.DEFAULT_ROBOT_FILE)


@st.composite
def channel_angle_trim(draw, path):
    chans = load_channels(path)
    i = draw(st.integers(0, len(chans) - 1))
    c = chans[i]
    q = draw(st.floats(c.min_deg, c.max_deg))
    return i, q, draw(st.integers(-TRIM_MAX_US, TRIM_MAX_US))


@pytest.mark.parametrize("path", ROBOT_FILES, ids=lambda p: p.name)
def test_link_pulse_equals_kinematics_pulse_for_every_channel_and_angle(path) -> None:
    model, chans = kinematics.load_robot(path), load_channels(path)
    parts = _parts(model)

    @given(channel_angle_trim(path))
    def check(case) -> None:
        i, q, trim = case
        expected = parts[i].servo.pulse_us(q, trim)
        got = chans[i].servo.pulse_us(q, trim)
        assert isinstance(got, int)
        assert got == round(expected)
        assert abs(got - expected) <= 0.5

    check()


@st.composite
def other_mappings(draw) -> dict:
    """Mappings the shipped files never use: reversed servos, offset centres, and a pulse range
    only just wider than the limits' ends, so that trims run into the clamp."""
    s = {
        "sense": draw(st.sampled_from((1, -1))),
        "center_deg": float(draw(st.integers(-20, 20))),
        "us_per_deg": draw(st.sampled_from((8.0, 10.0, 11.111, 12.5))),
    }
    ends = [1500 + s["sense"] * (q - s["center_deg"]) * s["us_per_deg"] for q in (-40, 40)]
    s["min_us"] = math.floor(min(ends)) - draw(st.integers(0, 30))
    s["max_us"] = math.ceil(max(ends)) + draw(st.integers(0, 30))
    return s


@given(st.integers(0, 4), other_mappings(), st.floats(0, 1), st.integers(-TRIM_MAX_US, TRIM_MAX_US))
def test_pulses_agree_for_other_servo_mappings(j: int, servo: dict, f: float, trim: int) -> None:
    data = copy.deepcopy(SHIPPED)
    data["joints"][j].update(min_deg=-40.0, max_deg=40.0)
    data["joints"][j]["servo"].update(servo)
    model = parse_robot(data, factory=kinematics.RobotModel)
    q = -40.0 + 80.0 * f
    link = channels_from_model(model)[j].servo.pulse_us(q, trim)
    assert link == round(model.joints[j].servo.pulse_us(q, trim))
    assert servo["min_us"] <= link <= servo["max_us"]


def _bad_file(tmp_path, old: str, new: str):
    text = kinematics.DEFAULT_ROBOT_FILE.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


BAD = [
    # (text in the shipped file, replacement, the field the kinematics loader names)
    ("sense = 1\nmin_us = 500", "sense = 0\nmin_us = 500", "joints[0].servo.sense"),
    ("max_speed_dps = 90.0\n", "", "joints[0].max_speed_dps"),
    ('name = "elbow"', 'name = "elbow"\nhome_deg = 5.0', "joints[2].home_deg"),
    ("center_deg = 45.0", "center_deg = 45.0\ntrim_us = 3", "gripper.servo.trim_us"),
    ("home = [0.0, 0.0, 0.0, 0.0, 0.0]", "home = [0.0, 0.0, 0.0, 0.0, 95.0]", "home[4]"),
]


@pytest.mark.parametrize("old,new,field", BAD, ids=[b[2] for b in BAD])
def test_bad_robot_file_fails_with_the_kinematics_loaders_error(tmp_path, old, new, field) -> None:
    path = _bad_file(tmp_path, old, new)
    with pytest.raises(RobotFileError) as from_kinematics:
        kinematics.load_robot(path)
    with pytest.raises(RobotFileError) as from_link:
        load_channels(path)
    assert from_link.value.field == from_kinematics.value.field == field
    assert str(from_link.value) == str(from_kinematics.value)
    with pytest.raises(RobotFileError, match=re.escape(f"{field}: ")):
        SimArm(path)


def _gen_config():
    spec = importlib.util.spec_from_file_location("gen_config", REPO / "firmware" / "gen_config.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_firmware_header_is_generated_from_the_same_channels() -> None:
    gen = _gen_config()
    for path in ROBOT_FILES:
        fw = gen.channels(kinematics.load_robot(path))
        for c, row in zip(load_channels(path), fw, strict=True):
            assert row["name"] == c.name and row["pin"] == c.servo.pin
            assert (row["min_dd"], row["max_dd"], row["home_dd"], row["vmax_dd"]) == (
                round(c.min_deg * 10), round(c.max_deg * 10),
                round(c.home * 10), round(c.max_speed_dps * 10),
            )  # fmt: skip
            assert (row["sense"], row["min_us"], row["max_us"]) == (
                c.servo.sense, c.servo.min_us, c.servo.max_us,
            )  # fmt: skip


def test_firmware_generator_refuses_a_bad_file_naming_the_field(tmp_path, capsys) -> None:
    path = _bad_file(tmp_path, "sense = 1\nmin_us = 500", "sense = 0\nmin_us = 500")
    assert _gen_config().main(["--robot", str(path), "--out", str(tmp_path / "x.h")]) == 2
    assert "joints[0].servo.sense: must be one of 1, -1" in capsys.readouterr().err
    assert not (tmp_path / "x.h").exists()
