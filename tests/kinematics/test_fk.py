"""Forward kinematics against the paper's Table 2, both DH conventions, batch and orientation."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics
from kinematics import rotation_to_ypr, ypr_to_rotation
from tests.conftest import DATA

ROWS = list(csv.DictReader((DATA / "table2.csv").open()))
ROBOT = kinematics.default_robot()
MODIFIED = kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")


def in_limits(robot=ROBOT):
    return st.tuples(*(st.floats(j.min_deg, j.max_deg, allow_nan=False) for j in robot.joints)).map(
        np.array
    )


@pytest.mark.parametrize("row", ROWS, ids=[f"row{i + 1}" for i in range(len(ROWS))])
@pytest.mark.parametrize("robot", [ROBOT, MODIFIED], ids=["standard", "modified"])
def test_table2_model_column_within_1mm(robot, row):
    q = [float(row[f"q{i}_deg"]) for i in range(1, 6)]
    model = np.array([float(row[f"model_{c}_mm"]) for c in "xyz"])
    T = robot.fk(q)
    assert T.shape == (4, 4)
    err = np.abs(T[:3, 3] - model)
    assert err.max() <= 1.0, f"q={q}: fk={T[:3, 3]}, paper model={model}"


def test_table2_configurations_inside_limits():
    for row in ROWS:
        q = [float(row[f"q{i}_deg"]) for i in range(1, 6)]
        assert ROBOT.within_limits(q), ROBOT.limit_violations(q)


def test_fk_rejects_wrong_joint_count():
    with pytest.raises(ValueError, match="5 joint angles"):
        ROBOT.fk([0, 0, 0, 0])


def test_home_tcp_matches_paper():
    np.testing.assert_allclose(ROBOT.fk(np.zeros(5))[:3, 3], [256.019, 0.2, 226.076], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(q=in_limits())
def test_modified_table_gives_the_same_arm(q):
    np.testing.assert_allclose(MODIFIED.fk(q), ROBOT.fk(q), rtol=0, atol=1e-9)


def test_fk_batch_equals_single():
    rng = np.random.default_rng(7)
    lo = np.array([j.min_deg for j in ROBOT.joints])
    hi = np.array([j.max_deg for j in ROBOT.joints])
    Q = rng.uniform(lo, hi, size=(10_000, 5))  # several chunks
    B = ROBOT.fk_batch(Q)
    assert B.shape == (10_000, 4, 4)
    for i in range(0, 10_000, 97):
        np.testing.assert_allclose(B[i], ROBOT.fk(Q[i]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(MODIFIED.fk_batch(Q), B, rtol=0, atol=1e-9)
    assert ROBOT.fk_batch(np.zeros((0, 5))).shape == (0, 4, 4)
    with pytest.raises(ValueError, match="shape"):
        ROBOT.fk_batch(np.zeros((3, 4)))


@settings(max_examples=100, deadline=None)
@given(q=in_limits())
def test_fk_is_a_rigid_transform_and_frames_end_at_tcp(q):
    T = ROBOT.fk(q)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    F = ROBOT.link_frames(q)
    assert F.shape == (7, 4, 4)
    np.testing.assert_allclose(F[0], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(F[-1], T, atol=1e-12)
    np.testing.assert_allclose(ROBOT.position(q), T[:3, 3], atol=1e-12)


def test_link_frames_match_dh_products():
    """Frame i = product of the first i standard DH matrices (paper eq. 1)."""

    def dh(a, alpha, d, theta):
        ct, st_, ca, sa = (math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha))
        return np.array(
            [[ct, -st_ * ca, st_ * sa, a * ct], [st_, ct * ca, -ct * sa, a * st_],
             [0, sa, ca, d], [0, 0, 0, 1]]
        )  # fmt: skip

    q = [36, 23, -36, 19, 12]
    T = np.eye(4)
    F = ROBOT.link_frames(q)
    for i, j in enumerate(ROBOT.joints):
        theta = math.radians(j.sense * q[i] + j.theta_offset)
        T = T @ dh(j.a, math.radians(j.alpha), j.d, theta)
        np.testing.assert_allclose(F[i + 1], T, atol=1e-12)
    t = ROBOT.tool
    T = T @ dh(t.a, math.radians(t.alpha), t.d, math.radians(t.theta))
    np.testing.assert_allclose(F[6], T, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(yaw=st.floats(-179.9, 179.9), pitch=st.floats(-89.9, 89.9), roll=st.floats(-179.9, 179.9))
def test_ypr_round_trip(yaw, pitch, roll):
    R = ypr_to_rotation(yaw, pitch, roll)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotation_to_ypr(R), (yaw, pitch, roll), atol=1e-6)


def test_ypr_follows_the_paper_equations():
    R = ROBOT.fk([36, 23, -36, 19, 12])[:3, :3]
    yaw, pitch, roll = rotation_to_ypr(R)
    assert yaw == pytest.approx(math.degrees(math.atan2(R[1, 0], R[0, 0])))
    assert pitch == pytest.approx(-math.degrees(math.asin(R[2, 0])))
    assert roll == pytest.approx(math.degrees(math.atan2(R[2, 1], R[2, 2])))


@pytest.mark.parametrize("pitch", [90.0, -90.0])
@pytest.mark.parametrize("yaw", [-150.0, -30.0, 0.0, 45.0, 120.0])
def test_gimbal_lock_sets_roll_zero_and_solves_yaw(yaw, pitch):
    R = ypr_to_rotation(yaw, pitch, 0.0)
    assert rotation_to_ypr(R) == pytest.approx((yaw, pitch, 0.0), abs=1e-9)
    # with roll != 0 the same rotation is reported with roll folded into yaw (A = 0 rule)
    R2 = ypr_to_rotation(yaw, pitch, 20.0)
    y2, p2, r2 = rotation_to_ypr(R2)
    assert (p2, r2) == (pitch, 0.0)
    np.testing.assert_allclose(ypr_to_rotation(y2, p2, r2), R2, atol=1e-12)


def test_home_is_gimbal_locked_tool_horizontal():
    position, ypr = ROBOT.pose([0, 0, 0, 0, 0])
    np.testing.assert_allclose(position, [256.019, 0.2, 226.076], atol=1e-9)
    np.testing.assert_allclose(ypr, [0.0, 90.0, 0.0], atol=1e-9)


def odd_robot():
    """The shipped file with generic twists and offsets (exercises every folding path)."""
    import tomllib

    from kinematics.model import parse_robot

    data = tomllib.loads(kinematics.DEFAULT_ROBOT_FILE.read_text())
    for j, (alpha, off, sense) in zip(
        data["joints"], [(33.0, 17.0, -1), (-90.0, 180.0, 1), (0.0, -90.0, -1),
                         (270.0, 45.0, 1), (123.0, 0.0, -1)], strict=True
    ):  # fmt: skip
        j.update(alpha=alpha, theta_offset=off, sense=sense)
    data["tool"].update(alpha=12.0, a=3.0, theta=-33.0)
    return parse_robot(data, factory=kinematics.RobotModel)


def parallel_robot():
    """Twists 0 at joints 1, 2 and 3 (three parallel axes in a row after the base joint, the
    base joint's own rotation deferred), mixed senses and offsets: the generated code walks
    parallel pairs as one summed rotation (kinematics.codegen._pair_cs)."""
    import tomllib

    from kinematics.model import parse_robot

    data = tomllib.loads(kinematics.DEFAULT_ROBOT_FILE.read_text())
    for j, (alpha, off, sense) in zip(
        data["joints"], [(0.0, 30.0, -1), (0.0, 90.0, 1), (0.0, -20.0, -1),
                         (90.0, 45.0, 1), (0.0, 10.0, 1)], strict=True
    ):  # fmt: skip
        j.update(alpha=alpha, theta_offset=off, sense=sense)
    return parse_robot(data, factory=kinematics.RobotModel)


@pytest.mark.parametrize(
    "robot", [ROBOT, MODIFIED, odd_robot(), parallel_robot()], ids=["std", "mod", "odd", "par"]
)
def test_compiled_fk_equals_the_dh_loop(robot):
    from kinematics.fk import frame_to_matrix, tcp_frame
    from kinematics.jacobian import jacobian as loop_jacobian

    rng = np.random.default_rng(3)
    Q = rng.uniform(-200, 200, size=(50, 5))
    B = robot.fk_batch(Q)
    for i, q in enumerate(Q):
        ref = frame_to_matrix(tcp_frame(robot.chain, q))
        np.testing.assert_allclose(robot.fk(q), ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(B[i], ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.link_frames(q)[-1], ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(robot.jacobian(q), loop_jacobian(robot.chain, q), atol=1e-9)


def test_fk_batch_leaves_the_callers_array_alone():
    """A one-row batch once came back converted to radians in place."""
    robot = kinematics.default_robot()
    for rows in (1, 2, 5000):
        Q = np.tile([10.0, 20.0, 30.0, 40.0, 50.0], (rows, 1))
        before = Q.copy()
        robot.fk_batch(Q)
        assert np.array_equal(Q, before)
