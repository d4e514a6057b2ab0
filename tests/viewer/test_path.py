"""Program path preview: joint and linear moves sampled, unreachable parts flagged."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app.server.steps import Step
from app.viewer.path import Move, plan_path
from app.viewer.program_view import program_moves
from kinematics import default_robot

ROBOT = default_robot()
HOME = np.zeros(5)
B = (30.0, 20.0, 10.0, 0.0, 10.0)


def test_joint_moves_inside_limits_are_all_ok_and_end_on_target():
    pv = plan_path(ROBOT, HOME, [Move("joint", B), Move("joint", tuple(HOME))], samples_per_move=10)
    assert pv.all_ok and pv.problems == []
    assert len(pv.q) == 21
    assert np.allclose(pv.q[10], B) and np.allclose(pv.q[-1], HOME)
    assert np.allclose(pv.points[10], ROBOT.position(B))
    assert list(pv.move_index[:2]) == [-1, 0]


def test_a_target_past_a_joint_limit_is_flagged():
    pv = plan_path(ROBOT, HOME, [Move("joint", (100.0, 0, 0, 0, 0), "far")], samples_per_move=10)
    assert not pv.all_ok
    assert any("far" in p and "joint 1" in p for p in pv.problems)
    _, ok = pv.segments()
    assert ok[0] and not ok[-1]  # fine at first, red once it passes 90 deg


def test_linear_move_is_a_straight_tcp_line():
    pv = plan_path(ROBOT, B, [Move("linear", tuple(HOME))], samples_per_move=12)
    assert pv.all_ok, pv.problems
    p0, p1 = ROBOT.position(B), ROBOT.position(HOME)
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    for p in pv.points:
        off = (p - p0) - np.dot(p - p0, d) * d
        assert np.linalg.norm(off) < 0.5
    assert np.allclose(pv.points[-1], p1, atol=0.5)


def test_linear_move_through_the_base_is_unreachable():
    """Low on one side to low on the other: the straight line runs through the base column,
    outside the workspace: the preview must say so."""
    left, right = (90.0, -50.0, -50.0, 0.0, 0.0), (-90.0, -50.0, -50.0, 0.0, 0.0)
    pv = plan_path(ROBOT, left, [Move("linear", right, "across")], samples_per_move=16)
    assert not pv.all_ok
    assert any("across" in p for p in pv.problems)


def test_program_moves_skips_non_moves_and_reports_missing_positions():
    program = SimpleNamespace(
        steps=[
            Step.from_dict({"type": "move", "position_id": 1, "kind": "joint"}),
            Step.from_dict({"type": "gripper", "action": "open"}),
            Step.from_dict({"type": "wait", "seconds": 1}),
            Step.from_dict({"type": "set_speed", "percent": 20}),
            Step.from_dict({"type": "move", "position_id": 9, "kind": "linear"}),
        ]
    )
    positions = {1: SimpleNamespace(name="a", joints=list(B))}
    moves, problems = program_moves(program, positions)
    assert [m.joints for m in moves] == [B]
    assert problems == ["step 5: position #9 no longer exists"]


def test_the_preview_shows_a_line_the_controller_refuses_as_not_ok():
    """One sampler (``motion.line_samples``): a straight line through a singular pose, which
    the controller refuses (an IK branch jump between 2 mm samples), is not drawn as fine
    (the preview's own 24 samples without the jump check showed it all ok)."""
    import pytest

    from app.server import motion

    q0, q1 = (1.7, 43.2, -30.7, 88.6, -27.1), (-11.0, 31.5, 1.1, 31.1, -68.0)
    vmax, amax = motion.joint_caps(ROBOT, 50)
    with pytest.raises(motion.PlanError, match="singular"):
        motion.plan_linear_move(
            ROBOT, q0, ROBOT.position(q1), ROBOT.tool_pitch(q1), vmax, amax, v_lin=100, a_lin=1e3
        )
    pv = plan_path(ROBOT, q0, [Move("linear", q1, "through")])
    assert not pv.all_ok and any("through" in p for p in pv.problems)
    # and a line the controller runs is drawn all ok, on the controller's own samples
    a, b = (10.0, 20.0, 30.0, 0.0, 20.0), (20.0, 25.0, 25.0, 0.0, 20.0)
    traj = motion.plan_linear_move(
        ROBOT, a, ROBOT.position(b), ROBOT.tool_pitch(b), vmax, amax, v_lin=100, a_lin=1e3
    )
    pv = plan_path(ROBOT, a, [Move("linear", b)])
    assert pv.all_ok and len(pv.q) == len(traj.q)
    assert np.allclose(pv.q[-1], traj.q[-1])


def test_the_preview_marks_the_samples_that_would_enter_a_keep_out_zone():
    """As the controller checks them: a joint move into the table is red from where it
    enters (every 0.5 deg checked, 10 drawn), a straight line through a fixture is red
    where it passes the fixture and fine again below it; the problems name the zones."""
    from app.server.zones import Guard
    from kinematics import keepout as k

    fixture = k.Box("fixture", (190.0, 100.0, 140.0), (250.0, 160.0, 170.0))
    guard = Guard(ROBOT, k.Zones(table_z=40.0, boxes=(fixture,)))
    deep = (0.0, -50.0, -30.0, 0.0, 0.0)
    pv = plan_path(ROBOT, HOME, [Move("joint", deep, "down")], samples_per_move=10, guard=guard)
    assert pv.ok[:2].all() and not pv.ok[-1]
    inside = [bool(guard.hits(q)) for q in pv.q]
    assert all(not ok for ok, ins in zip(pv.ok, inside, strict=True) if ins)
    assert any(
        "down: the move would enter a keep-out zone" in p and "below the table" in p
        for p in pv.problems
    ), pv.problems
    assert plan_path(ROBOT, HOME, [Move("joint", deep)], samples_per_move=10).all_ok  # no guard

    side = np.array([30.0, 0.0, 0.0, 0.0, 0.0])
    p = ROBOT.position(side)
    (below,) = ROBOT.ik(np.array([p[0], p[1], 90.0]), pitch=0.0, q_near=side)[:1]
    pv = plan_path(ROBOT, side, [Move("linear", tuple(below), "across")], guard=guard)
    bad = np.flatnonzero(~pv.ok)
    assert len(bad) and pv.ok[-1] and bad[-1] < len(pv.ok) - 1  # red in the middle only
    assert any(
        "across: the straight line enters a keep-out zone" in p and "'fixture'" in p
        for p in pv.problems
    ), pv.problems
