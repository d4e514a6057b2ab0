"""Inverse kinematics: round trips for the three tasks, limits, ordering, unreachable targets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, note, settings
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


@settings(max_examples=150, deadline=None)
@given(q=in_limits)
def test_position_and_approach_round_trip(q):
    note(f"q = {q.tolist()}")
    T = ROBOT.fk(q)
    sols = ROBOT.ik(T[:3, 3], approach=T[:3, 2])
    check_solutions(sols, np.array(ROBOT.home), T[:3, 3], approach=T[:3, 2])
    assume(abs(q[4]) > 1.0)  # at the wrist singularity joint 4 is not unique
    near = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=q)
    np.testing.assert_allclose(near[0], q, atol=1e-5)


@settings(max_examples=100, deadline=None)
@given(q=in_limits)
# reachable only for joint 5 within about -88..-86.5 degrees, between two of its samples
# (the second: with another window at joint 5's other end)
@example(q=np.array([0.0, 0.0, -52.0, 3.0, -87.0]))
@example(q=np.array([0.0, -2.0, -52.0, 1.0, -86.0]))
# roll 90, pitch 0: joint 5's axis is vertical, the approach (horizontal) lies along joint 2's
# axis at joint 5 = 90 where the pitch holds for any arm (the curves' singular point), and at
# 89.9 the root is tangent with |f| ~ 3.5e-12 mm from the pitch's rounding (found by hypothesis)
@example(q=np.array([0.0, 0.0, 0.0, 90.0, 90.0]))
@example(q=np.array([0.0, 0.0, 0.0, 90.0, 89.9]))
# the top of the reach: from home's roll the roots lie at rolls 1..8 only (between the roll
# grid's points); within 1e-5 degrees of straight up the curves keep q_near's roll
@example(q=np.array([0.0, 0.0, 90.0, 1.0, -0.03125]))
@example(q=np.array([0.0, 0.0, 90.0, 0.0, 1e-05]))
# ... and the root with joint 3 on its limit came out 3e-9 degrees past it
@example(q=np.array([0.0, 0.0, 90.0, 0.0, -0.001953125]))
@example(q=np.array([68.1874051626441, 0.0, 90.0, 1.0, -1e-05]))
@example(q=np.array([-40.77892011590873, 0.0, 90.0, 2.0, -1e-05]))  # rolls 2..3.5 only
# a window of the valid region around one sample, the root in a dip of f beside it
@example(q=np.array([0.0, 0.0, 90.0, 2.0, -0.125]))
@example(q=np.array([0.0, 0.0, 90.0, 18.0, 0.03125]))  # home's roll: rolls 16.5..23.5 only
@example(q=np.array([0.0, 0.0, 90.0, 18.0, 0.125]))
@example(q=np.array([0.0, 0.0, 90.0, 17.0, 0.00390625]))  # rolls 17..19 only
# f touches zero between samples (joint 3 on its limit, the pitch at its extreme for the roll;
# joint 5 on its limit, the tool nearly vertical): the root search misses them, Newton not
@example(q=np.array([0.0, 0.0, 90.0, 88.0, 88.0]))
@example(q=np.array([0.0, 0.0, 0.0, 0.0625, -90.0]))
def test_position_and_pitch_round_trip(q):
    note(f"q = {q.tolist()}")
    T = ROBOT.fk(q)
    pitch = ROBOT.tool_pitch(q)
    assert pitch == pytest.approx(math.degrees(math.asin(T[2, 2])))
    sols = ROBOT.ik(T[:3, 3], pitch=pitch)
    check_solutions(sols, np.array(ROBOT.home), T[:3, 3], pitch=pitch)
    near = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=q)
    check_solutions(near, q, T[:3, 3], pitch=pitch)
    assert near[0][3] == pytest.approx(q[3])  # roll kept from q_near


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
    res = ROBOT.solve_ik(target)
    assert not res.reachable and res.solutions == []
    assert "out of reach" in res.message
    near = res.nearest_position
    assert near.shape == (3,)
    # the nearest position is reachable and much closer to the target than home is
    assert ROBOT.ik(near, q_near=ROBOT.home) or ROBOT.solve_ik(near).reachable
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
    res = ROBOT.solve_ik(target, approach=[-1.0, 0.0, 0.0])
    assert not res.reachable
    assert "reachable, but not with the requested approach" in res.message
    np.testing.assert_allclose(res.nearest_position, target, atol=1e-3)


def test_solve_ik_reachable_result():
    q = np.array([10.0, 5.0, 20.0, 0.0, -10.0])
    res = ROBOT.solve_ik(ROBOT.position(q))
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


# home's wrist and the wrist grid put no arm solution inside the limits for these targets (the
# shoulder or elbow near a limit): the closed-form wrist search must find one, in closed form
NARROW_WRIST = [
    [80.2, -45.7, -52.5, 76.1, -13.1],
    [57.2, 57.3, 86.6, 89.3, -83.0],
    [-60.5, -57.1, -50.2, 113.6, 26.2],
    [80.0, 55.9, 88.9, -52.3, 58.8],
    [-5.7, 59.2, 45.1, -49.7, 73.7],
]


@pytest.mark.parametrize("q", NARROW_WRIST)
def test_position_only_narrow_wrist_region_found_without_numerics(q, monkeypatch):
    solver = kinematics.default_robot()._ik  # a fresh solver: the patch stays local

    def no_numeric(*_a, **_k):
        raise AssertionError("fell back to the numerical solver")

    monkeypatch.setattr(solver, "_numeric", no_numeric)
    target = ROBOT.fk(q)[:3, 3]
    home = np.array(ROBOT.home)
    wrists = solver._wrist_grid(tuple(ROBOT.home))
    X, Y, Z = solver.geo.to_base(*target)
    assert not any(solver._position_wrist(list(target), X, Y, Z, *w) for w in wrists)
    check_solutions([np.array(s) for s in solver.solutions(target)], home, target)


# q_near = home: roll 0 gives no root of the pitch error for these targets
PITCH_OFF_HOME_ROLL = [
    [39.1, -26.8, -39.9, -51.7, -58.5],
    [-42.4, -25.4, -45.3, 73.4, 27.1],
    [-75.2, 51.2, 33.3, -39.0, -69.6],
]


@pytest.mark.parametrize("q", PITCH_OFF_HOME_ROLL)
def test_pitch_without_root_at_q_near_roll_is_solved_without_the_sweep(q, monkeypatch):
    """The grids (other rolls, joint 5 held) or Newton from the closest samples solve it,
    never the sampled sweep (tens of ms); every solution shares the roll, or the joint 5,
    that the first was found with (the complete mode's set for it)."""
    solver = kinematics.default_robot()._ik
    monkeypatch.setattr(solver, "_pitch_sampled", lambda *a, **k: pytest.fail("swept"))
    T, pitch = ROBOT.fk(q), ROBOT.tool_pitch(q)
    sols = solver.solutions(T[:3, 3], pitch=pitch)
    assert abs(sols[0][3]) > 1e-6  # the roll moved
    assert len({s[3] for s in sols}) == 1 or len({s[4] for s in sols}) == 1
    check_solutions(sols, np.array(ROBOT.home), T[:3, 3], pitch=pitch)


def test_approach_newton_finish_does_not_accept_the_reversed_tool():
    # a stalled track finished by Newton on the approach error: that error also vanishes
    # with the tool reversed (TCP 122 mm off), so its result is checked by FK
    q = np.array([0.0, 41.734375, 0.0, 16.875, 0.0])
    T = ROBOT.fk(q)
    sols = ROBOT.ik(T[:3, 3], approach=T[:3, 2])
    check_solutions(sols, np.array(ROBOT.home), T[:3, 3], approach=T[:3, 2])


def test_pitch_root_on_two_limits_is_found():
    # joints 3 and 5 both at their upper limits: no in-limit grid sample is near the only
    # solution, the numerical finish starts from samples with the arm clipped into its limits
    q = np.array([0.0, 58.0, 90.0, 1.0, 90.0])
    T, pitch = ROBOT.fk(q), ROBOT.tool_pitch(q)
    sols = ROBOT.ik(T[:3, 3], pitch=pitch)
    check_solutions(sols, np.array(ROBOT.home), T[:3, 3], pitch=pitch)


@settings(max_examples=200, deadline=None)
@given(
    xyz=st.tuples(*[st.floats(-300.0, 300.0)] * 3),
    ab=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: sum(c * c for c in v) > 0.01),
    arm_branch=st.integers(0, 3),
    wrist=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
)
# on joint 1's axis with subnormal coordinates: theta1's cosine from atan2, not from ratios
@example(xyz=(5e-324, 5e-324, 0.0), ab=(0.0, 1.0, 1.0), arm_branch=0, wrist=(1.0, 0.0))
def test_fused_approach_map_matches_the_composed_one(xyz, ab, arm_branch, wrist):
    geo = ROBOT._ik.geo
    assert geo.simple_wrist
    n = math.sqrt(sum(c * c for c in ab))
    ab = tuple(c / n for c in ab)

    def close(u, v):
        d = [(a - b + math.pi) % (2 * math.pi) - math.pi for a, b in zip(u, v, strict=True)]
        return max(map(abs, d)) < 1e-9

    th_both, wrists = geo.approach_map_both(*xyz, ab, arm_branch, *wrist)
    for wrist_branch in (0, 1):
        th, wr = geo.approach_map(*xyz, ab, arm_branch, wrist_branch, *wrist)
        th_fast, wr_fast = geo.approach_map_fast(*xyz, ab, arm_branch, wrist_branch, *wrist)
        assert close(th[:3], th_fast[:3]) and close(th[:3], th_both[:3])
        assert th[3] == pytest.approx(th_fast[3], abs=1e-12)
        assert close(wr, wr_fast) and close(wr, wrists[wrist_branch])


def test_reach_bound_never_refuses_a_reachable_position():
    # any joint angles at all (not only inside the limits): the bound claims "whatever the
    # arm's limits", so no TCP position the chain can take may be refused
    rng = np.random.default_rng(5)
    Q = rng.uniform(-180.0, 180.0, (20000, 5))
    Q[:5000] = rng.uniform(LO, HI, (5000, 5))
    for P in ROBOT.fk_batch(Q)[:, :3, 3]:
        assert ROBOT._ik.may_reach(P.tolist()), P


@pytest.mark.parametrize(
    "target", [[600.0, 100.0, 50.0], [0.0, 0.0, 900.0], [100.0, -350.0, -200.0], [0, 0, -300]]
)
def test_far_target_is_refused_before_solving(target, monkeypatch):
    solver = kinematics.default_robot()._ik

    def no_solver(*_a, **_k):
        raise AssertionError("solved a target the reach bound refuses")

    for name in ("_position", "_pitch", "_approach", "_numeric"):
        monkeypatch.setattr(solver, name, no_solver)
    assert solver.solutions(target) == []
    assert solver.solutions(target, pitch=0.0) == []
    assert solver.solutions(target, approach=[0.0, 0.0, -1.0]) == []
    # the nearest reachable point comes from the cloud's starts, not from the solvers
    res = solver.solve(target)
    assert not res.reachable and "out of reach" in res.message
    assert ROBOT.solve_ik(res.nearest_position).reachable


def test_pitch_track_follows_q_near_along_a_jog():
    """track=True (a jog or line step): the one solution continuing q_near, the same as the
    nearest of the full search, found without the search (which is patched out)."""
    solver = kinematics.default_robot()._ik
    rng = np.random.default_rng(8)
    ticks = 0
    for _ in range(6):
        q = rng.uniform(0.6 * LO, 0.6 * HI)
        P, pitch = ROBOT.position(q), ROBOT.tool_pitch(q)
        d = rng.normal(size=3)
        d *= 2.0 / np.linalg.norm(d)
        for _ in range(25):
            P = P + d
            full = ROBOT.ik(P, pitch=pitch, q_near=q)
            if not full or np.abs(full[0] - q).max() > 5.0:
                break
            search = solver._pitch
            solver._pitch = None  # the track must not fall back to the search here
            try:
                tracked = solver.solutions(P, pitch=pitch, q_near=q, track=True)
            finally:
                solver._pitch = search
            assert len(tracked) == 1
            np.testing.assert_allclose(tracked[0], full[0], atol=1e-6)
            check_solutions(tracked, q, P, pitch=pitch)
            q, ticks = tracked[0], ticks + 1
    assert ticks > 100


def test_pitch_track_falls_back_to_every_solution_when_q_near_is_far():
    q = np.array([20.0, 10.0, 30.0, 0.0, 40.0])
    T, pitch = ROBOT.fk(q), ROBOT.tool_pitch(q)
    far = np.array([-60.0, -50.0, 80.0, 0.0, -80.0])
    tracked = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=far, track=True)
    full = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=far)
    assert len(full) == 2 and len(tracked) == len(full)
    for a, b in zip(tracked, full, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


# Found by a stress run (q_near = the generating joints): roots at the edge of the valid
# region, in a window of it narrower than the joint-5 samples (the target on the cylinder of
# the arm's offset h; the pitch margin nearly tangent to zero), tangent roots next to an edge
PITCH_EDGE_CASES = [
    [-21.7905, 38.7139, 46.0836, 106.5062, 49.9666],
    [-35.9069, 49.2432, 1.9399, 87.1479, 88.5373],
    [46.1092, -50.0366, 56.5133, 111.7332, -84.8615],
    [-61.4607, 54.1632, 35.5712, -35.7365, -79.1957],
    [41.559, -9.5577, 89.0595, 72.4713, -23.045],
]


@pytest.mark.parametrize("q", PITCH_EDGE_CASES)
def test_pitch_roots_at_the_edges_of_the_valid_region_are_found(q):
    q = np.array(q)
    T, pitch = ROBOT.fk(q), ROBOT.tool_pitch(q)
    sols = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=q)
    check_solutions(sols, q, T[:3, 3], pitch=pitch)
    np.testing.assert_allclose(sols[0], q, atol=1e-6)  # q_near's own roll and branch


def test_pitch_curves_at_one_joint5_equal_each_curve():
    """PitchRoots.at (the jog step's curve pick, the four curves' shared terms computed
    once) gives per valid curve the joints that curve's own closure gives, and no curve
    the closures call invalid."""
    solver = ROBOT._ik
    pr, g = solver.pitch_roots, solver.geo
    rng = np.random.default_rng(7)
    seen = 0
    for q in rng.uniform(LO, HI, (100, 5)):
        X, Y, Z = g.to_base(*ROBOT.position(q))
        k = math.sin(math.radians(ROBOT.tool_pitch(q))) / (pr.sg * pr.up)
        for q5 in (q[4], *rng.uniform(LO[4], HI[4], 2)):
            got = {ci: th for ci, *th in pr.at(X, Y, Z, k, q[3], q5)}
            for ci in range(4):
                f, joints = pr.curve(X, Y, Z, k, q[3], ci // 2, ci % 2)
                if f(q5) is None:
                    assert ci not in got
                    continue
                seen += 1
                np.testing.assert_allclose(got[ci], joints(q5), atol=1e-12)
    assert seen > 400


@pytest.mark.parametrize("m", [3, 4, 5])
def test_unrolled_least_squares_step_equals_the_linear_algebra(m):
    """kinematics.ik_numeric's generated step for m residual rows and 5 joints is
    -J^T (J J^T + lam I)^-1 r, and refuses (None) a matrix that is not positive definite."""
    from kinematics.ik_numeric import _dls_step

    rng = np.random.default_rng(m)
    for _ in range(300):
        J = rng.normal(size=(m, 5)) * rng.uniform(0.01, 300.0)
        r, lam = rng.normal(size=m), 10.0 ** rng.uniform(-3.0, 2.0)
        want = -(J.T @ np.linalg.solve(J @ J.T + lam * np.eye(m), r))
        got = _dls_step(J.tolist(), r.tolist(), lam, [True] * 5)
        np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
        free = [True, False, True, True, False]
        got = _dls_step(J.tolist(), r.tolist(), lam, free)
        Jf = J * np.array(free)
        want = -(Jf.T @ np.linalg.solve(Jf @ Jf.T + lam * np.eye(m), r))
        # two joints frozen: rank 3 of m rows, conditioned by lam alone (rounding ~1e-7)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-9 * np.abs(want).max())
    twice = [[1.0, 0.0, 0.0, 0.0, 0.0]] * 2 + [[0.0, 1.0, 0.0, 0.0, 0.0]] * (m - 2)
    assert _dls_step(twice, [1.0] * m, 0.0, [True] * 5) is None
