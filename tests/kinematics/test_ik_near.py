"""The nearest-solution mode (kinematics.ik_near): one solution, the one continuing q_near."""

from __future__ import annotations

import numpy as np
import pytest

import kinematics.ik
import kinematics.ik_near as ik_near
from tests.kinematics.test_ik import HI, LO, ROBOT, check_solutions

SOLVER = ROBOT._ik


def near_cases(seed: int, n: int, spread: float):
    """(target joints, q_near) pairs: q_near = the target's joints moved by up to ``spread``
    degrees per joint, both inside the limits."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qt = rng.uniform(LO, HI)
        yield qt, np.clip(qt + rng.uniform(-spread, spread, 5), LO, HI)


def test_pitch_nearest_is_the_complete_modes_nearest_root_near_q_near():
    """q_near up to 3 degrees from the target's joints, its roll the target's (a jog or line
    step holds the roll): the Newton answer is one of the complete mode's roots for that
    roll, and its nearest one except at a fold, where two roots lie a few degrees apart and
    Newton continues to the one the target came from (seen on about 1 % of these)."""
    n = same = 0
    for qt, qn in near_cases(3, 300, 3.0):
        qn[3] = qt[3]
        T, pitch = ROBOT.fk(qt), ROBOT.tool_pitch(qt)
        got = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn, nearest=True)
        full = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn)
        assert len(got) == 1
        check_solutions(got, qn, T[:3, 3], pitch=pitch)
        dev = [float(np.abs(got[0] - f).max()) for f in full]
        assert min(dev) <= 1e-6, "not a root of the complete mode"
        n, same = n + 1, same + (dev[0] <= 1e-6)
        if dev[0] > 1e-6:
            assert dev[0] < 15.0, "a far root where the nearest is close"
    assert same >= 0.97 * n, (same, n)


def test_pitch_nearest_changes_the_roll_only_where_q_nears_has_no_root():
    """q_near's roll 3 degrees off the target's: where that roll has roots the answer keeps
    it; where it has none the answer is still a solution (the roll freed)."""
    kept = 0
    for qt, qn in near_cases(7, 150, 3.0):
        T, pitch = ROBOT.fk(qt), ROBOT.tool_pitch(qt)
        got = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn, nearest=True)
        check_solutions(got, qn, T[:3, 3], pitch=pitch)
        if SOLVER._pitch_roll(
            kinematics.ik.Task(tuple(T[:3, 3]), up_component=T[2, 2]), T[2, 2], qn[3]
        ):
            assert got[0][3] == qn[3]
            kept += 1
    assert kept >= 100


def test_approach_nearest_is_the_complete_modes_nearest_near_q_near():
    """q_near up to 5 degrees from the target's joints: the nearest solution of the
    complete mode, except near the wrist singularity (|q5| < 10 degrees: the solutions
    crowd there and a Newton step can land on another one; it is still a solution)."""
    n = same = 0
    for qt, qn in near_cases(4, 200, 5.0):
        T = ROBOT.fk(qt)
        got = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn, nearest=True)
        full = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn, complete=True)
        assert len(got) == 1
        check_solutions(got, qn, T[:3, 3], approach=T[:3, 2])
        if abs(qt[4]) >= 10.0:
            n, same = n + 1, same + (np.abs(got[0] - full[0]).max() <= 1e-6)
    assert same >= n - 2 and n > 150, (same, n)


@pytest.mark.parametrize("task", ["pitch", "approach"])
def test_nearest_solves_every_reachable_target_from_home(task):
    """q_near = home, far from most targets: Newton may fail, the fall-backs (the root
    search at home's roll, the roll freed, the complete solver) still solve every one."""
    rng = np.random.default_rng(5)
    for qt in rng.uniform(LO, HI, size=(120, 5)):
        T = ROBOT.fk(qt)
        kw = {"pitch": ROBOT.tool_pitch(qt)} if task == "pitch" else {"approach": T[:3, 2]}
        got = ROBOT.ik(T[:3, 3], nearest=True, **kw)
        assert len(got) == 1
        check_solutions(got, np.array(ROBOT.home), T[:3, 3], **kw)


def test_nearest_falls_back_to_the_complete_solver_when_newton_fails(monkeypatch):
    """Newton patched to fail: the answer is the complete mode's nearest. (The (c) scan runs
    its Newton inside one C call where built, out of the patch's reach: patched too.)"""
    monkeypatch.setattr(ik_near, "newton_near", lambda *a, **k: None)
    monkeypatch.setattr(ik_near, "pitch_scan", lambda *a, **k: None)
    q = np.array([20.0, 10.0, 30.0, 0.0, 40.0])
    T, pitch = ROBOT.fk(q), ROBOT.tool_pitch(q)
    qn = np.array([-60.0, -50.0, 80.0, 0.0, -80.0])
    got = ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn, nearest=True)
    np.testing.assert_allclose(got[0], ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn)[0], atol=1e-9)
    got = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn, nearest=True)
    want = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn)[0]
    np.testing.assert_allclose(got[0], want, atol=1e-9)


def test_nearest_refuses_out_of_reach_and_validates_input():
    assert ROBOT.ik([0.0, 0.0, 900.0], pitch=0.0, nearest=True) == []
    assert ROBOT.ik([0.0, 0.0, 900.0], approach=[0, 0, 1], nearest=True) == []
    with pytest.raises(ValueError, match="pitch"):
        ROBOT.ik([100.0, 0.0, 200.0], pitch=120.0, nearest=True)
    with pytest.raises(ValueError, match="approach"):
        ROBOT.ik([100.0, 0.0, 200.0], approach=[0, 0, 0], nearest=True)


def test_newton_near_rejects_the_reversed_tool():
    """The approach rows (a . e1, a . e2) also vanish with the tool reversed: from a start
    whose approach is the opposite of the target's, no 'solution' pointing backwards."""
    q = [10.0, 20.0, 30.0, 40.0, 50.0]
    T = ROBOT.fk(q)
    got = ik_near.newton_near(
        ROBOT.chain, ROBOT.compiled.frame, T[:3, 3], q, SOLVER.lo, SOLVER.hi,
        approach=(-T[:3, 2]).tolist(),
    )  # fmt: skip
    assert got is None
    got = ik_near.newton_near(
        ROBOT.chain, ROBOT.compiled.frame, T[:3, 3], q, SOLVER.lo, SOLVER.hi,
        approach=T[:3, 2].tolist(),
    )  # fmt: skip
    np.testing.assert_allclose(got, q, atol=1e-9)


def test_pitch_hold_keeps_q_nears_roll():
    for qt, qn in near_cases(6, 40, 3.0):
        T, pitch = ROBOT.fk(qt), ROBOT.tool_pitch(qt)
        got = ik_near.newton_near(
            ROBOT.chain, ROBOT.compiled.frame, T[:3, 3], qn, SOLVER.lo, SOLVER.hi,
            up_component=T[2, 2], hold=3,
        )  # fmt: skip
        if got is not None:
            assert got[3] == qn[3]
            check_solutions([np.array(got)], qn, T[:3, 3], pitch=pitch)


@pytest.mark.parametrize(("kind", "hold"), [("c", 3), ("c", None), ("b", None)])
def test_fused_newton_step_equals_the_least_squares_step(kind, hold):
    """The generated Newton function (frame, Jacobian, residual rows and the damped step in
    one) returns the residuals and the step of Task.rows + _dls_step, the held joint frozen."""
    from kinematics.ik_numeric import Task, _dls_step, _newton, perpendiculars

    rng = np.random.default_rng(9)
    fn = _newton(ROBOT.chain, kind, hold)
    for q in rng.uniform(LO, HI, size=(20, 5)).tolist():
        P = (100.0, -50.0, 200.0)
        if kind == "c":
            task, g = Task(P, up_component=0.3), 0.3
        else:
            a = np.array([0.2, -0.5, 0.8]) / np.linalg.norm([0.2, -0.5, 0.8])
            e, f = perpendiculars(a.tolist())
            task, g = Task(P, approach=tuple(a)), (*e, *f, *a)
        r, J, t = task.rows(ROBOT.chain, q)
        pos2, dir2, dq = fn(*q, *P, g, 1e-6)
        assert pos2 == pytest.approx(sum(v * v for v in r[:3]), rel=1e-12)
        if kind == "b" and float(np.dot(t[6:9], a)) < 0.0:
            assert dir2 == 4.0  # the tool reversed: the rows vanish there too
        else:
            assert dir2 * 100.0**2 == pytest.approx(sum(v * v for v in r[3:]), rel=1e-9)
        want = _dls_step(J, r, 1e-6, [k != hold for k in range(5)])
        np.testing.assert_allclose(dq, want, rtol=1e-7, atol=1e-9)


def test_geometric_start_only_when_q_nears_newton_fails(monkeypatch):
    """The geometric start costs a few closed-form passes: not computed when Newton from
    q_near already converged (it was, for every call, before)."""

    def no_start(*_a, **_k):
        raise AssertionError("geometric start computed although q_near's Newton converged")

    monkeypatch.setattr(ik_near, "_approach_start", no_start)
    monkeypatch.setattr(ik_near, "_pitch_start", no_start)
    for qt, qn in near_cases(10, 20, 1.0):
        qn[3] = qt[3]
        T, pitch = ROBOT.fk(qt), ROBOT.tool_pitch(qt)
        assert ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn, nearest=True)
        assert ROBOT.ik(T[:3, 3], pitch=pitch, q_near=qn, track=True)
        if abs(qt[4]) > 15.0:  # away from the wrist singularity
            assert ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn, nearest=True)


# (c) targets whose rolls with a solution form a band narrower than the roll grid's spacing,
# joint 5 near a limit: issue 14's slowest from home (4-56 ms, the sampled search) until the
# search with joint 5 held. (position mm, pitch degrees), from the benchmark's seeds 1-3
NARROW_BANDS = [
    ((42.623, 32.7758, 31.7149), -11.975),
    ((18.7143, -41.1888, 314.536), 69.0562),
    ((-80.012, -1.0125, 50.6313), -22.0242),  # narrow in joint 5 too: Newton from a root
    ((63.0645, -102.2696, 129.5362), -6.314),
    ((-27.0539, -119.8785, 178.1351), 17.1507),
    ((58.1052, 127.7753, 131.1724), -7.3712),
    ((72.1205, 32.7332, 49.9875), 1.7181),
    ((121.3037, -13.9654, 167.569), 12.974),
]


@pytest.mark.parametrize("P, pitch", NARROW_BANDS)
def test_a_narrow_band_of_rolls_is_solved_by_the_grids(P, pitch):
    """Found by the complete solver's fast part (IKSolver._pitch_grids: the grids of rolls
    and of joint 5 held, Newton from their roots), before least squares and the sampled
    search; the nearest mode from home answers with a solution too."""
    home = np.array(ROBOT.home, float)
    sin_e = float(np.sin(np.radians(pitch)))
    found, rest = SOLVER._pitch_grids(P, sin_e, home)
    assert found and rest is None
    check_solutions([np.array(q) for q in found[:1]], home, np.array(P), pitch=pitch)
    got = ROBOT.ik(P, pitch=pitch, q_near=home, nearest=True)
    check_solutions(got, home, np.array(P), pitch=pitch)


def test_roots_with_joint_5_held_are_solutions_with_that_joint_5():
    """PitchRoots swapped (joint 5 held, the roll the root): at a random target's own joint
    5 one root is the target's roll, and every root reproduces the target's position and
    pitch by FK with joint 5 at the held angle."""
    pr, g = SOLVER.pitch_roots5, SOLVER.geo
    rng = np.random.default_rng(14)
    own = 0
    for qt in rng.uniform(LO, HI, size=(120, 5)):
        T = ROBOT.fk(qt)
        X, Y, Z = g.to_base(*T[:3, 3])
        k = T[2, 2] / (pr.sg * pr.up)
        roots = pr.roots(X, Y, Z, k, float(qt[4]))
        for th1, th2, th3, q4 in roots:
            arm = [g.q_from_theta(i, t) for i, t in enumerate((th1, th2, th3))]
            q = np.array([*arm, q4, qt[4]])
            Tq = ROBOT.fk(q)
            assert np.abs(Tq[:3, 3] - T[:3, 3]).max() <= 1e-6
            assert Tq[2, 2] == pytest.approx(T[2, 2], abs=1e-9)
        own += any(abs(r[3] - qt[3]) < 1e-6 for r in roots)
    assert own >= 0.95 * 120, own
