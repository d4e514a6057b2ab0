"""Geometric Jacobian against finite differences; manipulability and singularities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics

ROBOT = kinematics.default_robot()
MODIFIED = kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")

in_limits = st.tuples(
    *(st.floats(j.min_deg, j.max_deg, allow_nan=False) for j in ROBOT.joints)
).map(np.array)


def numeric_jacobian(robot, q, h=1e-6):
    """Central differences per radian: linear velocity and angular velocity (from dR R^T)."""
    J = np.zeros((6, 5))
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = math.degrees(h)
        Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ robot.fk(q)[:3, :3].T
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@settings(max_examples=100, deadline=None)
@given(q=in_limits)
@pytest.mark.parametrize("robot", [ROBOT, MODIFIED], ids=["standard", "modified"])
def test_jacobian_matches_finite_differences(robot, q):
    J = robot.jacobian(q)
    assert J.shape == (6, 5)
    np.testing.assert_allclose(J, numeric_jacobian(robot, q), atol=1e-5)


def stretched_q3(q1, q2, q5):
    """q3 at which the joint-2, joint-3 and joint-5 axes lie in one plane (q4 = 0):
    found from the link frames by bisection, independently of the IK code."""

    def side(q3):
        F = ROBOT.link_frames([q1, q2, q3, 0.0, q5])
        o1, o2, o4, z = F[1][:3, 3], F[2][:3, 3], F[4][:3, 3], F[1][:3, 2]
        return float(np.dot(np.cross(o2 - o1, o4 - o1), z))

    lo, hi = 0.0, 180.0  # the stretched arm lies just outside the joint limits
    grid = np.linspace(lo, hi, 361)
    vals = [side(x) for x in grid]
    for a, b, fa, fb in zip(grid, grid[1:], vals, vals[1:], strict=False):
        if fa == 0 or (fa > 0) != (fb > 0):
            lo, hi = a, b
            break
    else:
        raise AssertionError("no stretched elbow in range")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if (side(mid) > 0) == (side(lo) > 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_manipulability_vanishes_at_the_stretched_elbow():
    q3 = stretched_q3(10.0, 20.0, 30.0)
    singular = np.array([10.0, 20.0, q3, 0.0, 30.0])
    m_sing = ROBOT.manipulability(singular)
    m_ok = ROBOT.manipulability([10.0, 20.0, q3 - 30.0, 0.0, 30.0])
    assert m_sing < 1e-9 * m_ok
    assert ROBOT.singular_values(singular)[-1] < 1e-9
    assert ROBOT.manipulability([10.0, 20.0, q3 - 30.0, 0.0, 30.0], part="position") > 0


@settings(max_examples=50, deadline=None)
@given(q=in_limits, dq1=st.floats(-90, 90))
def test_manipulability_is_base_rotation_invariant_and_matches_svd(q, dq1):
    m = ROBOT.manipulability(q)
    J = ROBOT.jacobian(q)
    J[:3] /= kinematics.jacobian.characteristic_length(ROBOT.chain)
    assert m == pytest.approx(float(np.prod(np.linalg.svd(J, compute_uv=False))), rel=1e-9)
    q2 = q.copy()
    q2[0] = np.clip(q[0] + dq1, -90, 90)
    assert ROBOT.manipulability(q2) == pytest.approx(m, rel=1e-7, abs=1e-12)
    assert ROBOT.manipulability(q, part="position") == pytest.approx(
        ROBOT.manipulability(q2, part="position"), rel=1e-7, abs=1e-9
    )


def test_manipulability_bad_part():
    with pytest.raises(ValueError, match="full"):
        ROBOT.manipulability(ROBOT.home, part="nope")


@pytest.mark.parametrize("robot", [ROBOT, MODIFIED], ids=["standard", "modified"])
def test_generated_jacobian_equals_the_frame_loop(robot):
    """robot.jacobian is straight-line code generated from the DH rows (kinematics.codegen);
    kinematics.jacobian.jacobian is the plain loop over the frames it must equal."""
    from kinematics.jacobian import jacobian as loop_jacobian

    for q in np.random.default_rng(3).uniform(-180.0, 180.0, (300, 5)):
        J = robot.jacobian(q)
        assert J.flags.writeable and J.shape == (6, 5)
        np.testing.assert_allclose(J, loop_jacobian(robot.chain, q), atol=1e-9)
    with pytest.raises(ValueError, match="expected 5 joint angles"):
        robot.jacobian([0.0, 0.0])


@pytest.mark.parametrize("robot", [ROBOT, MODIFIED], ids=["standard", "modified"])
def test_least_squares_rows_equal_the_frame_loop(robot):
    """kinematics.ik.numeric.Task.rows (from the generated frame + Jacobian per degree)
    against the plain loops: residuals and rows for the position, approach and pitch tasks,
    with and without held joints."""
    from kinematics.fk import tcp_frame
    from kinematics.ik.numeric import ORIENT_MM, Task
    from kinematics.jacobian import jacobian as loop_jacobian

    P, a, up = (100.0, 50.0, 200.0), (0.6, 0.0, 0.8), 0.3
    for q in np.random.default_rng(4).uniform(-150.0, 150.0, (40, 5)).tolist():
        t = tcp_frame(robot.chain, q)
        fj = robot.compiled.frame_jacobian(*q)
        np.testing.assert_allclose(fj[:12], t, atol=1e-10)
        J = loop_jacobian(robot.chain, q) * (math.pi / 180.0)  # per degree
        ap = np.array(t[6:9])
        dap = np.cross(J[3:].T, ap).T  # d(approach)/dq = omega x approach
        for free in ([0, 1, 2, 3, 4], [0, 1, 2, 4]):
            for task in (Task(P), Task(P, approach=a), Task(P, sin_pitch=up)):
                res, rows = task.rows(fj, free)
                np.testing.assert_allclose(res[:3], np.array(t[9:12]) - P, atol=1e-10)
                np.testing.assert_allclose(rows[:3], J[:3][:, free], atol=1e-9)
                if task.approach is not None:
                    np.testing.assert_allclose(res[3:], ORIENT_MM * (ap - a), atol=1e-10)
                    np.testing.assert_allclose(rows[3:], ORIENT_MM * dap[:, free], atol=1e-9)
                elif task.sin_pitch is not None:
                    assert res[3] == pytest.approx(ORIENT_MM * (ap[2] - up), abs=1e-10)
                    np.testing.assert_allclose(rows[3], ORIENT_MM * dap[2][free], atol=1e-9)
                else:
                    assert len(res) == 3
