"""Inverse kinematics: round trips for the three tasks, limits, ordering, unreachable targets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

import kinematics

ROBOT = kinematics.default_robot()
MODIFIED = kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")
LO = np.array([j.min_deg for j in ROBOT.joints])
HI = np.array([j.max_deg for j in ROBOT.joints])

in_limits = st.tuples(
    *(st.floats(j.min_deg, j.max_deg, allow_nan=False) for j in ROBOT.joints)
).map(np.array)


def check_solutions(sols, q_near, target, approach=None, pitch=None, robot=ROBOT):
    assert sols, "no solution for a reachable target"
    dists = [float(np.linalg.norm(s - q_near)) for s in sols]
    assert dists == sorted(dists), "not nearest first"
    for s in sols:
        assert s.shape == (5,)
        assert robot.within_limits(s), robot.limit_violations(s)
        T = robot.fk(s)
        assert np.abs(T[:3, 3] - target).max() <= 1e-6
        if approach is not None:
            np.testing.assert_allclose(T[:3, 2], approach, atol=1e-8)
        if pitch is not None:
            assert math.sin(math.radians(robot.tool_pitch(s))) == pytest.approx(
                math.sin(math.radians(pitch)), abs=1e-9
            )
    for i, a in enumerate(sols):  # distinct
        for b in sols[i + 1 :]:
            assert np.abs(a - b).max() > 1e-7


@settings(max_examples=150, deadline=None)
@given(q=in_limits)
def test_position_only_round_trip(q):
    note(f"q = {q.tolist()}")
    target = ROBOT.fk(q)[:3, 3]
    sols = ROBOT.ik(target)  # q_near defaults to home
    check_solutions(sols, np.array(ROBOT.home), target)
    near = ROBOT.ik(target, q_near=q)
    check_solutions(near, q, target)
    np.testing.assert_allclose(near[0], q, atol=1e-6)  # the generating joints come first


@settings(max_examples=80, deadline=None)
@given(q=in_limits)
def test_position_and_approach_round_trip(q):
    note(f"q = {q.tolist()}")
    """FK(solve(FK(q))) == FK(q) with q_near = q (from home: test_ik_complete's rate)."""
    T = ROBOT.fk(q)
    near = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=q)
    check_solutions(near, q, T[:3, 3], approach=T[:3, 2])
    assume(abs(q[4]) > 1.0)  # at the wrist singularity joint 4 is not unique
    np.testing.assert_allclose(near[0], q, atol=1e-5)


@settings(max_examples=100, deadline=None)
@given(q=in_limits)
def test_position_and_pitch_round_trip(q):
    """FK(solve(FK(q))) == FK(q) with q_near = q: the roll is held at q's, q comes first."""
    note(f"q = {q.tolist()}")
    T = ROBOT.fk(q)
    pitch = ROBOT.tool_pitch(q)
    assert pitch == pytest.approx(math.degrees(math.asin(T[2, 2])))
    near = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=q)
    check_solutions(near, q, T[:3, 3], pitch=pitch)
    assert near[0][3] == pytest.approx(q[3])  # roll kept from q_near
    np.testing.assert_allclose(near[0], q, atol=1e-5)


# found by hypothesis against the earlier solver: roots in windows of the wrist pitch between
# two samples, at its limits, where the approach lies along joint 2's axis (roll 90, pitch 0:
# the curves' singular point), tangent roots at the top of the reach (the workspace boundary:
# arm straight up, tool up), folds with joint 3 or 5 on a limit
PITCH_EDGES = [
    [0.0, 0.0, -52.0, 3.0, -87.0],
    [0.0, -2.0, -52.0, 1.0, -86.0],
    [0.0, 0.0, 0.0, 90.0, 90.0],
    [0.0, 0.0, 0.0, 90.0, 89.9],
    [0.0, 0.0, 90.0, 1.0, -0.03125],
    [0.0, 0.0, 90.0, 0.0, 1e-05],
    [0.0, 0.0, 90.0, 0.0, -0.001953125],
    [68.1874051626441, 0.0, 90.0, 1.0, -1e-05],
    [-40.77892011590873, 0.0, 90.0, 2.0, -1e-05],
    [0.0, 0.0, 90.0, 2.0, -0.125],
    [0.0, 0.0, 90.0, 18.0, 0.03125],
    [0.0, 0.0, 90.0, 18.0, 0.125],
    [0.0, 0.0, 90.0, 17.0, 0.00390625],
    [0.0, 0.0, 90.0, 88.0, 88.0],
    [0.0, 0.0, 0.0, 0.0625, -90.0],
]


@pytest.mark.parametrize("q", PITCH_EDGES)
def test_pitch_edge_cases_keep_the_roll(q):
    q = np.array(q)
    T = ROBOT.fk(q)
    pitch = ROBOT.tool_pitch(q)
    near = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=q)
    check_solutions(near, q, T[:3, 3], pitch=pitch)
    assert near[0][3] == pytest.approx(q[3])


def _in_plane_angle(q) -> float:
    """At roll 0 the tool's approach lies in the arm's plane: its angle there, degrees."""
    T = ROBOT.fk(q)
    c, s_ = math.cos(math.radians(q[0])), math.sin(math.radians(q[0]))
    return math.degrees(math.atan2(T[2, 2], T[0, 2] * c + T[1, 2] * s_))


@settings(max_examples=60, deadline=None)
@given(q=in_limits, pitch=st.sampled_from([0.0, 90.0, -90.0]), back=st.booleans())
def test_pitch_exactly_0_and_90(q, pitch, back):
    """Roll 0 (the planar closed form) with the tool exactly horizontal or vertical: q's
    wrist pitch turned so (the in-plane angle moves one for one with it)."""
    q = q.copy()
    q[3] = 0.0
    want = (180.0 - pitch) if back else pitch
    k = _in_plane_angle([*q[:4], q[4] + 1.0]) - _in_plane_angle(q)
    k = math.copysign(1.0, math.remainder(k, 360.0))
    q[4] += k * math.remainder(want - _in_plane_angle(q), 360.0)
    assume(LO[4] <= q[4] <= HI[4])
    T = ROBOT.fk(q)
    assert T[2, 2] == pytest.approx(math.sin(math.radians(pitch)), abs=1e-12)
    P = T[:3, 3]
    sols = ROBOT.ik(P, pitch=pitch, q_near=q)
    check_solutions(sols, q, P, pitch=pitch)
    np.testing.assert_allclose(sols[0], q, atol=1e-5)
    check_solutions(ROBOT.ik(P, pitch=pitch), np.array(ROBOT.home), P, pitch=pitch)


@pytest.mark.parametrize("q2", [-60.0, -30.0, 0.0, 30.0])
def test_workspace_boundary_arm_stretched(q2):
    """The elbow at the angle that stretches the arm (the law of cosines at +-1): the
    target on the boundary of the reach is still solved, one elbow."""
    best = None
    for q3 in np.linspace(LO[2], HI[2], 1501):  # the farthest the wrist centre gets
        q = np.array([10.0, q2, q3, 0.0, 0.0])
        r = np.linalg.norm(ROBOT.compiled.frame(*q)[9:12] - ROBOT.link_frames(q)[1][:3, 3])
        if best is None or r > best[0]:
            best = (r, q)
    q = best[1]
    P = ROBOT.position(q)
    sols = ROBOT.ik(P, q_near=q)
    check_solutions(sols, q, P)
    np.testing.assert_allclose(sols[0], q, atol=1e-3)


def test_target_on_the_yaw_axis():
    """A target on joint 1's axis (any yaw reaches it): solved, the yaw taken from q_near."""
    from kinematics.ik.numeric import Task, dls

    base = ROBOT.link_frames(ROBOT.home)[0][:3, 3]
    task = Task((float(base[0]), float(base[1]), 420.0))
    q, f = dls(
        ROBOT.compiled.frame_jacobian,
        task,
        [0.0, 5.0, 80.0, 0.0, 20.0],
        list(LO),
        list(HI),
        max_iter=200,
    )
    assert task.met(f, 1e-9), "the yaw axis at 420 mm is reachable (made by least squares)"
    P = np.array(task.position)
    for q1 in (0.0, 40.0):
        qn = np.array([q1, *q[1:]])
        sols = ROBOT.ik(P, q_near=qn)
        check_solutions(sols, qn, P)
        assert any(abs(s[0] - q1) < 1e-6 for s in sols)  # the yaw of q_near is kept


def test_several_solutions_elbow_up_and_down():
    q = np.array([25.0, 42.0, 29.0, -13.0, 61.0])
    T = ROBOT.fk(q)
    sols = ROBOT.ik(T[:3, 3], q_near=q)
    assert len(sols) == 2
    elbows = {round(float(s[2]), 3) for s in sols}
    assert len(elbows) >= 2  # elbow up and elbow down
    np.testing.assert_allclose(sols[0], q, atol=1e-6)


def test_modified_table_solves_the_same():
    q = np.array([-30.0, 20.0, 40.0, 15.0, -25.0])
    T = ROBOT.fk(q)
    for kw in ({}, {"approach": T[:3, 2]}, {"pitch": ROBOT.tool_pitch(q)}):
        a = ROBOT.ik(T[:3, 3], q_near=q, **kw)
        b = MODIFIED.ik(T[:3, 3], q_near=q, **kw)
        np.testing.assert_allclose(a[0], b[0], atol=1e-6)
        np.testing.assert_allclose(a[0], q, atol=1e-6)


def test_unreachable_target_reports_nearest_position():
    target = [600.0, 100.0, 50.0]
    assert ROBOT.ik(target) == []
    res = ROBOT.solve(target)
    assert not res.reachable and res.solutions == []
    assert "out of reach" in res.message
    near = res.nearest_position
    assert near.shape == (3,)
    # the nearest position is reachable and much closer to the target than home is
    assert ROBOT.ik(near, q_near=ROBOT.home) or ROBOT.solve(near).reachable
    assert np.linalg.norm(near - target) < np.linalg.norm(ROBOT.position(ROBOT.home) - target)
    reach = max(
        np.linalg.norm(
            ROBOT.fk_batch(np.random.default_rng(0).uniform(LO, HI, (20000, 5)))[:, :3, 3], axis=1
        )
    )
    assert np.linalg.norm(near) <= reach + 1.0


def test_reachable_position_with_impossible_approach():
    # straight down onto the base column itself: position reachable, that approach is not
    target = ROBOT.position([0, 0, 0, 0, 0])
    res = ROBOT.solve(target, approach=[-1.0, 0.0, 0.0])
    assert not res.reachable
    assert "reachable, but not with the requested approach" in res.message
    np.testing.assert_allclose(res.nearest_position, target, atol=1e-3)


def test_solve_reachable_result():
    q = np.array([10.0, 5.0, 20.0, 0.0, -10.0])
    res = ROBOT.solve(ROBOT.position(q))
    assert res.reachable and res.solutions
    np.testing.assert_allclose(res.nearest_position, ROBOT.position(q))
    assert "solution" in res.message


def test_bad_requests_are_errors():
    p = ROBOT.position(ROBOT.home)
    with pytest.raises(ValueError, match="either pitch or approach"):
        ROBOT.ik(p, pitch=0.0, approach=[1, 0, 0])
    with pytest.raises(ValueError, match="approach"):
        ROBOT.ik(p, approach=[0, 0, 0])
    with pytest.raises(ValueError, match="pitch"):
        ROBOT.ik(p, pitch=120.0)
    with pytest.raises(ValueError, match="position"):
        ROBOT.ik([np.nan, 0, 0])
    with pytest.raises(ValueError, match="q_near"):
        ROBOT.ik(p, q_near=[0, 0, 0])


def test_limits_helpers():
    assert ROBOT.within_limits(ROBOT.home)
    bad = [0.0, 75.0, 0.0, 0.0, -95.0]
    assert not ROBOT.within_limits(bad)
    msgs = ROBOT.limit_violations(bad)
    assert len(msgs) == 2
    assert "joint 2 (shoulder)" in msgs[0] and "-60..60" in msgs[0]
    assert "joint 5 (wrist_pitch)" in msgs[1]
    assert ROBOT.limit_violations(ROBOT.home) == []
    assert "expected 5" in ROBOT.limit_violations([0, 0])[0]


@pytest.mark.parametrize("xyz", [[200.0, 0.0, 60.0], [150.0, 100.0, 40.0]])
def test_pitch_minus_90_points_straight_down(xyz):
    sols = ROBOT.ik(xyz, pitch=-90.0)
    check_solutions(sols, np.array(ROBOT.home), np.array(xyz), approach=[0.0, 0.0, -1.0])


def _variant(**changes):
    """The shipped robot with joint rows changed: {joint index: {field: value}}."""
    import dataclasses

    joints = list(ROBOT.joints)
    for i, fields in changes.items():
        joints[int(i)] = dataclasses.replace(joints[int(i)], **fields)
    return dataclasses.replace(ROBOT, joints=tuple(joints))


@pytest.mark.parametrize("seed", range(3))
def test_calibrated_robot_not_ideal_is_polished_to_the_real_chain(seed):
    """Non-ideal DH values (twists off by tenths of a degree, other lengths and offsets, as
    a calibration may leave them): the closed form on the ideal shape, then Newton on the real
    chain; every solution meets the real FK to 1e-6 mm, q among them."""
    robot = _variant(
        **{"0": {"alpha": 90.3, "a": 14.2}, "1": {"alpha": 0.2, "theta_offset": 90.4},
           "2": {"alpha": 89.8, "d": -12.2}, "4": {"a": 9.4}}
    )  # fmt: skip
    assert not robot.solver.exact and robot.solver.arm is not None
    rng = np.random.default_rng(seed)
    for _ in range(20):
        q = rng.uniform(LO + 5, HI - 5)
        T = robot.fk(q)
        for kw in ({}, {"pitch": robot.tool_pitch(q)}, {"approach": T[:3, 2]}):
            sols = robot.ik(T[:3, 3], q_near=q, **kw)
            check_solutions(sols, q, T[:3, 3], robot=robot, **kw)
            assert min(np.abs(s - q).max() for s in sols) < 1e-5


def test_chain_of_another_shape_uses_least_squares():
    """Joint 2's twist far from 0: not the closed form's shape; damped least squares from
    q_near still solves (one method, no tiers)."""
    robot = _variant(**{"1": {"alpha": 30.0}})
    assert robot.solver.arm is None
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(LO + 5, HI - 5)
        T = robot.fk(q)
        near = np.clip(q + rng.uniform(-5, 5, 5), LO, HI)
        for kw in ({}, {"pitch": robot.tool_pitch(q)}, {"approach": T[:3, 2]}):
            check_solutions(
                robot.ik(T[:3, 3], q_near=near, **kw), near, T[:3, 3], robot=robot, **kw
            )
