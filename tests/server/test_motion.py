"""Velocity profiles and jog increments against the shipped robot model (real FK)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.server import motion
from app.server.motion import JogCaps, JogSpec, PlanError, TrapezoidLaw

DT = 0.001


@pytest.fixture(scope="module")
def robot():
    import kinematics

    return kinematics.default_robot()


def sample(traj, dt=DT):
    t = np.arange(0.0, traj.duration + dt, dt)
    return t, np.array([traj.at(x) for x in t])


def rates(q, dt=DT):
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return v, a


@pytest.mark.parametrize("v,a", [(0.5, 2.0), (10.0, 1.0), (1.0, 1.0), (0.2, 50.0)])
def test_trapezoid_law_goes_0_to_1_within_its_rate_and_accel(v, a):
    law = TrapezoidLaw(v, a)
    t = np.arange(0.0, law.duration + DT, DT)
    s = np.array([law.at(x) for x in t])
    assert s[0] == 0.0 and s[-1] == 1.0
    assert np.all(np.diff(s) >= -1e-12)
    sv = np.diff(s) / DT
    assert sv.max() <= v * 1.001 + 1e-9
    sa = np.abs(np.diff(sv) / DT)
    assert sa.max() <= a * 1.01 + 1e-6
    assert law.stretched(2.0).duration == pytest.approx(2 * law.duration)


@pytest.mark.parametrize("percent", [100, 50, 10])
def test_joint_move_respects_every_joints_speed_and_accel(robot, percent):
    q0 = np.zeros(5)
    q1 = np.array([80.0, -50.0, 70.0, 110.0, -80.0])
    vmax, amax = motion.joint_caps(robot, percent)
    traj = motion.plan_joint_move(robot, q0, q1, vmax, amax)
    _, q = sample(traj)
    np.testing.assert_allclose(q[0], q0, atol=1e-9)
    np.testing.assert_allclose(q[-1], q1, atol=1e-9)
    v, a = rates(q)
    assert np.all(np.abs(v).max(axis=0) <= vmax * 1.001)
    assert np.all(np.abs(a).max(axis=0) <= amax * 1.01)
    # the limiting joint really runs at its cap (the profile is not needlessly slow)
    assert np.max(np.abs(v).max(axis=0) / vmax) > 0.98
    # all joints arrive together: each is still moving until the end of the profile
    moving = np.abs(v[-int(0.05 / DT) :]) > 0
    assert moving.any(axis=0).all()


def test_override_scales_the_peak_speed_and_the_duration(robot):
    q1 = [60, 30, -40, 20, 10]
    peak, dur = {}, {}
    for p in (100, 50, 25):
        traj = motion.plan_joint_move(robot, np.zeros(5), q1, *motion.joint_caps(robot, p))
        v, _ = rates(sample(traj)[1])
        peak[p], dur[p] = np.abs(v).max(), traj.duration
    assert dur[100] < dur[50] < dur[25]
    assert peak[50] == pytest.approx(peak[100] / 2, rel=0.01)
    assert peak[25] == pytest.approx(peak[100] / 4, rel=0.01)


def test_joint_move_outside_limits_is_refused_with_the_allowed_range(robot):
    with pytest.raises(PlanError) as err:
        motion.plan_joint_move(robot, np.zeros(5), [0, 0, 95, 0, 0], *motion.joint_caps(robot, 50))
    assert err.value.code == "joint_limit"
    assert "joint 3" in err.value.message and "-60..90 deg" in err.value.message
    assert err.value.allowed["joints"][2] == {
        "joint": 3,
        "name": "elbow",
        "min": -60.0,
        "max": 90.0,
    }


def test_tcp_cap_on_a_joint_move(robot):
    vmax, amax = motion.joint_caps(robot, 100)
    free = motion.plan_joint_move(robot, np.zeros(5), [80, 0, 0, 0, 0], vmax, amax)
    capped = motion.plan_joint_move(robot, np.zeros(5), [80, 0, 0, 0, 0], vmax, amax, tcp_max=100.0)
    _, q = sample(capped, 0.005)
    p = np.array([robot.position(x) for x in q])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.005
    assert speed.max() <= 100.0 * 1.01
    assert capped.duration > free.duration


def test_gripper_slower_than_the_joints_stretches_the_move(robot):
    vmax, amax = motion.joint_caps(robot, 100)
    traj = motion.plan_joint_move(
        robot, np.zeros(5), [1, 0, 0, 0, 0], vmax, amax, gripper=(0.0, 90.0), gripper_speed=18.0
    )
    assert traj.duration == pytest.approx(5.0, rel=0.01)


def jog(robot, q, spec, seconds, percent=100, caps=None, dt=0.02):
    caps = caps or JogCaps()
    qs = [np.asarray(q, float)]
    reason = None
    for _ in range(int(seconds / dt)):
        nxt, reason = motion.jog_increment(robot, qs[-1], spec, dt, percent, caps)
        qs.append(nxt)
        if reason:
            break
    return np.array(qs), reason


def test_joint_jog_runs_at_a_quarter_of_max_speed_scaled_by_override(robot):
    for percent in (100, 40):
        qs, reason = jog(robot, np.zeros(5), JogSpec("joint", 2, 1), 0.5, percent)
        assert reason is None
        v = np.diff(qs[:, 1]) / 0.02
        assert v.max() == pytest.approx(0.25 * 90 * percent / 100, rel=1e-6)
        assert np.all(qs[:, [0, 2, 3, 4]] == 0)


def test_a_scaled_jog_runs_at_its_share_of_the_jog_speed(robot):
    """A gamepad stick pushed 40 %: joint and cartesian jogs travel 40 % as far."""
    start = np.array([0.0, 10, 20, 0, 10])
    for spec in (JogSpec("joint", 1, 1), JogSpec("cartesian", "z", 1)):
        full, _ = jog(robot, start, spec, 0.5, 100)
        part, _ = jog(robot, start, replace(spec, scale=0.4), 0.5, 100)
        travel = [np.abs(q[-1] - q[0]).max() for q in (full, part)]
        assert travel[1] == pytest.approx(0.4 * travel[0], rel=0.02), (spec, travel)


def test_joint_jog_holds_at_the_limit_and_says_why(robot):
    qs, reason = jog(robot, [0, 59, 0, 0, 0], JogSpec("joint", 2, 1), 1.0)
    assert qs[-1][1] == 60.0
    assert "joint 2" in reason and "limit" in reason


def test_a_joint_outside_narrowed_limits_only_creeps_back_never_jumps(robot):
    """Limits captured in the bring-up narrow the robot; a joint left outside them (the arm
    was there before the capture) moves back at the jog's speed and never jumps onto the
    limit, and cannot go further out."""
    narrow = robot.with_limits([None, (-30, 40)])
    caps = JogCaps()
    step = narrow.joints[1].max_speed_dps * caps.joint_fraction * 0.02  # one 20 ms tick
    q0 = [0, 55, 0, 0, 0]
    out, why = motion.jog_increment(narrow, q0, JogSpec("joint", 2, 1), 0.02, 100, caps)
    assert out[1] == 55 and "limit" in why  # held where it is
    back, _ = motion.jog_increment(narrow, q0, JogSpec("joint", 2, -1), 0.02, 100, caps)
    assert 55 - step - 1e-9 <= back[1] < 55  # one tick's worth, not onto 40
    # and its IK offers only solutions inside the narrowed limits
    p = robot.position([0, 50, 0, 0, 0])
    wide, narrowed = robot.ik(p), narrow.ik(p)
    assert any(not narrow.within_limits(q) for q in wide)
    assert narrowed and all(narrow.within_limits(q) for q in narrowed)
    assert all(np.allclose(narrow.position(q), p, atol=1e-3) for q in narrowed)


def test_jog_tcp_never_exceeds_the_cap_even_with_fast_joints(robot):
    caps = JogCaps(joint_fraction=1.0, tcp_max=250.0)
    for axis in (1, 2, 3):
        qs, _ = jog(robot, [-80, -50, -50, 0, 0], JogSpec("joint", axis, 1), 1.0, caps=caps)
        p = np.array([robot.position(q) for q in qs])
        speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.02
        assert speed.max() <= 250.0 * 1.005
    # the cap binds for the base: 90 deg/s at ~350 mm radius is well over 250 mm/s
    assert speed.max() > 200.0


def test_limit_violations_names_each_bad_joint(robot):
    bad = motion.limit_violations(robot, [100, 0, 0, -70, 0])
    assert len(bad) == 2 and bad[0].startswith("joint 1 (base)") and "joint 4" in bad[1]
    assert motion.limit_violations(robot, robot.home) == []


Q0 = np.array([10.0, 20.0, 30.0, 0.0, 20.0])


@pytest.mark.parametrize("delta", [(0, 60, -40), (-50, 0, 0), (0, 0, -60)])
def test_linear_move_stays_on_the_line_within_the_joint_caps(robot, delta):
    vmax, amax = motion.joint_caps(robot, 100)
    p0 = robot.position(Q0)
    p1 = p0 + np.asarray(delta, float)
    traj = motion.plan_linear_move(robot, Q0, p1, None, vmax, amax, v_lin=120, a_lin=1000)
    _, q = sample(traj, 0.002)
    p = np.array([robot.position(x) for x in q])
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    off = (p - p0) - np.outer((p - p0) @ u, u)
    assert np.linalg.norm(off, axis=1).max() < 0.5
    np.testing.assert_allclose(p[-1], p1, atol=0.05)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.002
    assert speed.max() <= 120 * 1.01
    # joint rates of the setpoints as streamed (50 Hz)
    _, qs = sample(traj, 0.02)
    v, a = rates(qs, 0.02)
    assert np.all(np.abs(v).max(axis=0) <= vmax * 1.001)
    assert np.all(np.abs(a).max(axis=0) <= amax * 1.02)
    pitches = [robot.tool_pitch(x) for x in q[::25]]
    assert np.ptp(pitches) < 0.05


def test_unreachable_linear_target_is_refused_with_the_nearest_point(robot):
    vmax, amax = motion.joint_caps(robot, 100)
    with pytest.raises(PlanError) as err:
        motion.plan_linear_move(robot, Q0, [900, 0, 100], None, vmax, amax, v_lin=100, a_lin=500)
    assert err.value.code == "unreachable" and "reach" in err.value.message
    assert len(err.value.allowed["nearest_position"]) == 3


@pytest.mark.parametrize("frame", ["base", "tool"])
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_cartesian_jog_moves_the_tcp_along_the_frame_axis(robot, frame, axis):
    spec = JogSpec("cartesian", axis, 1, frame)
    qs, reason = jog(robot, Q0, spec, 0.4)
    assert reason is None
    p = np.array([robot.position(x) for x in qs])
    moved = p[-1] - p[0]
    unit = np.zeros(3)
    unit["xyz".index(axis)] = 1.0
    if frame == "tool":
        unit = robot.fk(Q0)[:3, :3] @ unit
    along = moved @ unit
    assert along > 5.0  # it moved forward...
    assert np.linalg.norm(moved - along * unit) < 0.05 * along + 0.5  # ...along that axis
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / 0.02
    assert speed.max() <= 100.0 * 1.01  # cartesian jog speed at 100 %, under the 250 cap
    assert abs(robot.tool_pitch(qs[-1]) - robot.tool_pitch(Q0)) < 0.1


def test_pitch_jog_stops_at_the_pitch_limit(robot):
    qs, reason = jog(robot, Q0, JogSpec("cartesian", "pitch", 1), 3.0)
    assert reason and "pitch" in reason
    assert robot.tool_pitch(qs[-1]) > 85
    np.testing.assert_allclose(robot.position(qs[-1]), robot.position(Q0), atol=0.5)


def _joint_vectors(robot):
    from hypothesis import strategies as st

    return st.tuples(*[st.floats(j.min_deg, j.max_deg, allow_nan=False) for j in robot.joints])


def test_any_joint_move_honours_every_cap(robot):
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @given(q0=_joint_vectors(robot), q1=_joint_vectors(robot), pct=st.integers(1, 100))
    @settings(max_examples=60, deadline=None, database=None)
    def check(q0, q1, pct):
        vmax, amax = motion.joint_caps(robot, pct)
        traj = motion.plan_joint_move(robot, q0, q1, vmax, amax)
        dt = max(traj.duration / 400, 1e-4)
        _, q = sample(traj, dt)
        np.testing.assert_allclose(q[-1], q1, atol=1e-6)
        if len(q) > 3:
            v, a = rates(q, dt)
            assert np.all(np.abs(v).max(axis=0) <= vmax * 1.01 + 1e-6)
            assert np.all(np.abs(a).max(axis=0) <= amax * 1.05 + 1e-6)

    check()
