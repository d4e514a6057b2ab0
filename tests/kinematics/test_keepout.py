"""Keep-out zones against the arm's simple geometry: exact for the table, never optimistic for
boxes (checked against spheres sampled densely along every part)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinematics import keepout as k
from kinematics.fk import frames
from kinematics.model import read_robot_file
from kinematics.robot import DEFAULT_ROBOT_FILE, RobotModel

ROBOT = read_robot_file(DEFAULT_ROBOT_FILE, factory=RobotModel)
PARTS = k.arm_capsules(ROBOT.chain)
LIMITS = [(j.min_deg, j.max_deg) for j in ROBOT.joints]

joint_angles = st.tuples(*(st.floats(lo, hi) for lo, hi in LIMITS)).map(list)


def world(q, part):
    f = frames(ROBOT.chain, q)[part.frame]
    M = np.array(f[:9]).reshape(3, 3).T  # columns x, y, z
    return M @ np.array(part.a) + np.array(f[9:]), M @ np.array(part.b) + np.array(f[9:])


def test_the_parts_follow_the_chain_to_the_jaws():
    names = [p.name for p in PARTS]
    assert names[-3:] == ["gripper palm", "gripper finger", "gripper finger"]
    assert "joint 1 servo" not in names  # the base column stands on the plate: never checked


def test_home_is_clear_and_a_tcp_on_the_table_is_not():
    assert k.hits(ROBOT.chain, PARTS, k.Zones(), ROBOT.home) == []
    # reach down: shoulder and elbow forward until the TCP is below the plate's top
    low = next(
        q
        for s in range(0, -61, -2)
        for e in range(0, -61, -2)
        if ROBOT.position(q := [0, s, e, 0, 0])[2] < 0
    )
    found = k.hits(ROBOT.chain, PARTS, k.Zones(), low)
    assert any(h.zone == "table" and h.part.startswith("gripper") for h in found), found
    assert all(h.depth_mm > 0 for h in found)
    assert k.hits(ROBOT.chain, PARTS, k.Zones(table_z=None), low) == []


def test_a_box_around_the_jaws_is_hit_one_between_them_or_far_away_is_not():
    tcp = ROBOT.position(ROBOT.home)
    around = k.Box("fixture", tuple(tcp - 20), tuple(tcp + 20))
    far = k.Box("shelf", (-400, -400, 300), (-300, -300, 350))
    found = k.hits(ROBOT.chain, PARTS, k.Zones(boxes=(around, far)), ROBOT.home)
    assert {h.zone for h in found} == {"fixture"}
    assert "gripper finger" in {h.part for h in found}
    workpiece = k.Box("workpiece", tuple(tcp - 5), tuple(tcp + 5))  # held between the jaws
    assert k.hits(ROBOT.chain, PARTS, k.Zones(boxes=(workpiece,)), ROBOT.home) == []
    # the tool part ends at the palm
    tool = next(p for p in PARTS if p.name == "tool")
    _, end = world(ROBOT.home, tool)
    assert np.linalg.norm(end - tcp) == pytest.approx(k.PALM_BACK_MM)


def test_a_box_must_have_volume():
    with pytest.raises(ValueError, match="lo must be below"):
        k.Box("flat", (0, 0, 0), (10, 10, 0))


@settings(max_examples=300, deadline=None)
@given(q=joint_angles, z=st.floats(-50, 150))
def test_the_table_check_is_exact(q, z):
    found = {h.part for h in k.hits(ROBOT.chain, PARTS, k.Zones(table_z=z), q)}
    for part in PARTS:
        a, b = world(q, part)
        assert (part.name in found) >= (min(a[2], b[2]) - part.radius < z - 1e-9)
        if part.name not in found:
            assert min(a[2], b[2]) - part.radius >= z - 1e-9


box_corner = st.tuples(st.floats(-300, 300), st.floats(-300, 300), st.floats(0, 400))
box_size = st.tuples(*(st.floats(1, 150),) * 3)


@settings(max_examples=300, deadline=None)
@given(q=joint_angles, corner=box_corner, size=box_size)
def test_the_box_check_never_misses_a_part_inside(q, corner, size):
    lo = np.array(corner)
    hi = lo + np.array(size)
    box = k.Box("b", tuple(lo), tuple(hi))
    found = {h.part for h in k.hits(ROBOT.chain, PARTS, k.Zones(table_z=None, boxes=(box,)), q)}
    for part in PARTS:
        a, b = world(q, part)
        n = max(2, math.ceil(np.linalg.norm(b - a) / 0.5))
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        gap = np.linalg.norm(np.maximum(0, np.maximum(lo - pts, pts - hi)), axis=1)
        touches = bool((gap < part.radius - 1e-6).any())
        if touches:
            assert part.name in found, (part, q, lo, hi)


@settings(max_examples=300, deadline=None)
@given(q=joint_angles, corner=box_corner, size=box_size, z=st.floats(-50, 150))
def test_the_fast_check_answers_as_the_plain_one(q, corner, size, z):
    """KeepOut's per-frame reject never drops a hit the per-part test finds."""
    lo = np.array(corner)
    box = k.Box("b", tuple(lo), tuple(lo + np.array(size)))
    wall = k.Box("wall", (-300, 200, 0), (300, 220, 400))
    zones = k.Zones(table_z=z, boxes=(box, wall))
    plain = k.hits(ROBOT.chain, PARTS, zones, q)
    fast = k.KeepOut(ROBOT.chain, zones).hits(q)
    key = lambda h: (h.part, h.zone, round(h.depth_mm, 9))  # noqa: E731
    assert sorted(map(key, fast)) == sorted(map(key, plain))


def test_no_zones_is_never_a_hit():
    check = k.KeepOut(ROBOT.chain, k.Zones(table_z=None))
    assert not check.active and check.hits([0, -60, -60, 0, 0]) == []


def _with_keepout(section: str) -> dict:
    import tomllib

    return tomllib.loads(DEFAULT_ROBOT_FILE.read_text().split("[keepout]")[0] + section)


def test_the_robot_file_keepout_section_reads_and_writes_back():
    import tomllib

    from kinematics.model import parse_robot
    from kinematics.robot_toml import robot_toml

    assert ROBOT.keepout == k.Zones(table_z=0.0)  # the shipped file: the table only
    data = _with_keepout(
        "[keepout]\ntable_z = 12.5\n[[keepout.boxes]]\nname = 'fixture'\n"
        "min = [150, -50, 0]\nmax = [250, 50, 60]\n"
    )
    robot = parse_robot(data, factory=RobotModel)
    assert robot.keepout == k.Zones(12.5, (k.Box("fixture", (150, -50, 0), (250, 50, 60)),))
    assert parse_robot(tomllib.loads(robot_toml(robot)), factory=RobotModel) == robot
    off = parse_robot(_with_keepout("[keepout]\ntable = false\n"), factory=RobotModel)
    assert off.keepout.table_z is None
    assert parse_robot(tomllib.loads(robot_toml(off)), factory=RobotModel) == off
    assert parse_robot(_with_keepout(""), factory=RobotModel).keepout == k.Zones()


@pytest.mark.parametrize(
    ("section", "field", "says"),
    [
        ("table_z = 'low'", "keepout.table_z", "finite number"),
        ("table = 0", "keepout.table", "true or false"),
        ("height = 3", "keepout.height", "unknown field"),
        ("[[keepout.boxes]]\nname='b'\nmin=[0,0,0]\nmax=[1,1]", "keepout.boxes[0].max", "[x, y"),
        ("[[keepout.boxes]]\nname='b'\nmin=[0,0,5]\nmax=[1,1,5]", "keepout.boxes[0].max", "above"),
    ],
)
def test_a_bad_keepout_section_names_its_field(section, field, says):
    from kinematics.model import RobotFileError, parse_robot

    with pytest.raises(RobotFileError) as err:
        parse_robot(_with_keepout("[keepout]\n" + section + "\n"))
    assert err.value.field == field and says in str(err.value)
