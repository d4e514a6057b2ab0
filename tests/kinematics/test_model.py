"""Robot files: the shipped ones load and agree; invalid files name the field and the choices."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import kinematics
from kinematics import RobotFileError
from kinematics.model import parse_robot
from tests.support.robots import SHIPPED


def test_default_robot_fields():
    r = kinematics.default_robot()
    assert r.name == "thangs5"
    assert len(r.joints) == 5
    assert [j.name for j in r.joints] == ["base", "shoulder", "elbow", "wrist_roll", "wrist_pitch"]
    assert r.home == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert r.gripper.min_deg <= r.gripper.closed_deg < r.gripper.open_deg <= r.gripper.max_deg
    j = r.joints[2]
    assert (j.min_deg, j.max_deg, j.max_speed_dps, j.max_accel_dps2) == (-60, 90, 90, 360)
    assert j.servo.pin == 6 and j.servo.center_deg == 15.0
    assert r.tool.d == 122.4 and r.tool.theta == 180.0
    with pytest.raises(AttributeError):
        r.name = "other"  # frozen


def test_limits_fit_the_servo_travel():
    for j in kinematics.default_robot().joints:
        assert j.max_deg - j.min_deg <= 180.0
        for q in (j.min_deg, j.max_deg):
            raw = 1500 + j.servo.sense * (q - j.servo.center_deg) * j.servo.us_per_deg
            assert j.servo.min_us - 1e-6 <= raw <= j.servo.max_us + 1e-6
            assert j.servo.pulse_us(q) == pytest.approx(raw)


def test_both_shipped_files_are_the_same_arm():
    std = kinematics.default_robot()
    mod = kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")
    assert mod.convention == "modified" and std.convention == "standard"
    assert [j.sense for j in mod.joints] == [1, -1, -1, 1, -1]
    # same limits, speeds, servos, gripper: only the DH description differs
    for a, b in zip(std.joints, mod.joints, strict=True):
        assert (a.name, a.min_deg, a.max_deg, a.servo) == (b.name, b.min_deg, b.max_deg, b.servo)
    assert std.gripper == mod.gripper
    Q = np.random.default_rng(11).uniform(-180, 180, size=(500, 5))
    np.testing.assert_allclose(mod.fk_batch(Q), std.fk_batch(Q), rtol=0, atol=1e-9)


def mutate(fn):
    data = copy.deepcopy(SHIPPED)
    fn(data)
    return data


CASES = [
    (lambda d: d.update(convention="craig"), "convention", "'standard', 'modified'"),
    (lambda d: d["joints"][1].update(sense=2), "joints[1].sense", "1, -1"),
    (lambda d: d["joints"][0].pop("a"), "joints[0].a", "missing"),
    (lambda d: d["joints"][2].update(alpha="90"), "joints[2].alpha", "finite number"),
    (lambda d: d["joints"][3].update(colour="red"), "joints[3].colour", "allowed: name, a,"),
    (lambda d: d["joints"][1].update(min_deg=70.0), "joints[1].max_deg", "must be > min_deg"),
    (lambda d: d["joints"][0].update(min_deg=-100.0), "joints[0].max_deg", "180 degrees"),
    (lambda d: d["joints"][2].update(max_deg=110.0), "joints[2].max_deg", "servo.min_us..max_us"),
    (lambda d: d["joints"][4].update(max_speed_dps=0), "joints[4].max_speed_dps", "> 0"),
    (lambda d: d["joints"][4]["servo"].update(pin=25), "joints[4].servo.pin", "0..19"),
    (lambda d: d["joints"][4]["servo"].update(sense=0), "joints[4].servo.sense", "1, -1"),
    (lambda d: d["joints"][4]["servo"].update(min_us=3000), "joints[4].servo.max_us", "> min_us"),
    (lambda d: d["joints"].pop(), "joints", "exactly 5"),
    (lambda d: d.update(home=[0, 0, 0, 0]), "home", "5 numbers"),
    (lambda d: d.update(home=[0, 0, 0, 0, 100]), "home[4]", "outside joint wrist_pitch"),
    (lambda d: d["tool"].update(d=None), "tool.d", "finite number"),
    (lambda d: d["gripper"].update(open_deg=120.0), "gripper.open_deg", "within min_deg..max_deg"),
    (lambda d: d.pop("name"), "name", "missing"),
    (lambda d: d.update(extra=1), "extra", "allowed: name, description, convention"),
]


@pytest.mark.parametrize(("change", "field", "says"), CASES, ids=[c[1] for c in CASES])
def test_invalid_robot_data_names_field_and_allowed_values(change, field, says):
    with pytest.raises(RobotFileError) as exc:
        parse_robot(mutate(change))
    assert exc.value.field == field
    assert str(exc.value).startswith(f"{field}: ")
    assert says in str(exc.value)


def test_invalid_robot_file_on_disk(tmp_path):
    text = kinematics.DEFAULT_ROBOT_FILE.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('convention = "standard"', 'convention = "dh"'))
    with pytest.raises(RobotFileError, match=r"convention: must be one of 'standard', 'modified'"):
        kinematics.load_robot(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text(text + "\n[[joints\n")
    with pytest.raises(RobotFileError, match="not valid TOML"):
        kinematics.load_robot(broken)
    good = tmp_path / "good.toml"
    good.write_text(text.replace("max_speed_dps = 120.0", "max_speed_dps = 100.0"))
    assert kinematics.load_robot(good).joints[3].max_speed_dps == 100.0
    with pytest.raises(FileNotFoundError):
        kinematics.load_robot(tmp_path / "missing.toml")
