"""The compiled kinematics (kinematics/_native.c via kinematics.native) against the pure-Python
path, in one process: the same FK, frame, Jacobian, batch FK and nearest-mode IK to 1e-9 on
random joint vectors and targets (the slowest of issue 14 included), on the shipped arm and
on arms with other DH tables (the C code takes the table as data). Under CI=true the compiled
part must be built: a machine without a C compiler is noticed there, and falls back elsewhere.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import kinematics
from kinematics import ik_near, native
from kinematics.fk import CompiledFK
from kinematics.ik_numeric import newton_near
from kinematics.model import parse_robot

CI = os.environ.get("CI", "").lower() == "true"
TOL = 1e-9
SLOW_TARGETS = [((-17.45, 34.55, 452.13), 68.5), ((-248.9, -37.9, 210.1), None)]


def _require_native():
    if not native.available():
        if CI:
            pytest.fail("kinematics._native is not built (CI=true): is a C compiler installed?")
        pytest.skip("kinematics._native not built (no C compiler at install): pure Python only")


def _variant(joints, tool=None, convention=None) -> kinematics.RobotModel:
    """The shipped file with other twists, offsets and senses per joint."""
    data = tomllib.loads(kinematics.DEFAULT_ROBOT_FILE.read_text())
    for j, (alpha, off, sense) in zip(data["joints"], joints, strict=True):
        j.update(alpha=alpha, theta_offset=off, sense=sense)
    if tool:
        data["tool"].update(tool)
    return parse_robot(data, factory=kinematics.RobotModel)


def _robots():
    yield "shipped", kinematics.default_robot()
    yield "modified", kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")
    yield (
        "generic",
        _variant(
            [
                (41.0, 11.0, -1),
                (-90.0, 170.0, 1),
                (0.0, -80.0, 1),
                (270.0, 35.0, -1),
                (97.0, 5.0, 1),
            ],
            tool={"alpha": 21.0, "a": 4.0, "theta": -27.0},
        ),
    )
    yield (
        "parallel",
        _variant(
            [(0.0, 25.0, 1), (0.0, 80.0, -1), (0.0, -15.0, 1), (90.0, 40.0, 1), (0.0, 12.0, -1)]
        ),
    )


ROBOTS = dict(_robots())


def pair(robot):
    """(pure Python, compiled) models of the same robot file."""
    _require_native()
    return dataclasses.replace(robot, native=False), dataclasses.replace(robot, native=True)


def test_the_compiled_part_is_in_use_when_built():
    if native.FORCED_PURE:
        assert kinematics.default_robot().compiled.native is None
        pytest.skip("ARMPENDANT_PURE_KINEMATICS=1: pure Python forced")
    _require_native()
    robot = kinematics.default_robot()
    assert robot.compiled.native is not None
    assert robot.compiled.matrix is robot.compiled.native.matrix
    assert robot._ik.compiled.native is robot.compiled.native
    pure = dataclasses.replace(robot, native=False)
    assert pure.compiled.native is None


def test_the_environment_variable_forces_pure_python():
    """ARMPENDANT_PURE_KINEMATICS=1 (read once at import): new models use pure Python."""
    code = (
        "import kinematics, kinematics.native as n; r = kinematics.default_robot(); "
        "print(n.FORCED_PURE, r.compiled.native is None, r.ik([200.0, 0.0, 150.0], pitch=0.0, "
        "nearest=True) != [])"
    )
    env = {**os.environ, "ARMPENDANT_PURE_KINEMATICS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True", "True"]


def test_native_true_without_the_build_is_an_error(monkeypatch):
    monkeypatch.setattr(native, "_native", None)
    with pytest.raises(RuntimeError, match="not built"):
        CompiledFK(kinematics.default_robot().chain, native=True)
    assert CompiledFK(kinematics.default_robot().chain).native is None  # falls back


@pytest.mark.parametrize("name", list(ROBOTS))
def test_fk_frame_jacobian_batch_match_the_python_path(name):
    py, c = pair(ROBOTS[name])
    rng = np.random.default_rng(11)
    Q = rng.uniform(-250.0, 250.0, size=(400, 5))
    for q in Q:
        ql = q.tolist()
        np.testing.assert_allclose(c.fk(q), py.fk(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(c.jacobian(ql), py.jacobian(ql), rtol=0, atol=TOL)
        np.testing.assert_allclose(c.position(q), py.position(q), rtol=0, atol=TOL)
        assert abs(c.tool_pitch(q) - py.tool_pitch(q)) <= TOL
        fc, fp = c.compiled.frame(*ql), py.compiled.frame(*ql)
        assert type(fc) is tuple and len(fc) == 12
        np.testing.assert_allclose(fc, fp, rtol=0, atol=TOL)
    # a batch over a chunk boundary, a strided view, one row and none
    big = np.repeat(Q, 12, axis=0)  # 4800 rows
    for batch in (big, big[::3], Q[:1], Q[:0], Q.T.copy().T):
        got, want = c.fk_batch(batch), py.fk_batch(batch)
        assert got.shape == want.shape == (len(batch), 4, 4)
        np.testing.assert_allclose(got, want, rtol=0, atol=TOL)


def test_the_compiled_calls_refuse_what_the_python_ones_refuse():
    for robot in pair(ROBOTS["shipped"]):
        with pytest.raises(ValueError, match="5 joint angles"):
            robot.fk([1.0, 2.0, 3.0, 4.0])
        with pytest.raises(ValueError, match="5 joint angles"):
            robot.jacobian([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        with pytest.raises(ValueError, match="5 joint angles"):
            robot.fk([1.0, 2.0, "x", 4.0, 5.0])
        with pytest.raises(ValueError, match=r"expected shape \(N, 5\)"):
            robot.fk_batch(np.zeros((3, 4)))
        with pytest.raises(ValueError, match=r"expected shape \(N, 5\)"):
            robot.fk_batch(np.zeros(5))
    Q = np.tile([10.0, 20.0, 30.0, 40.0, 50.0], (3, 1))
    before = Q.copy()
    pair(ROBOTS["shipped"])[1].fk_batch(Q)
    assert np.array_equal(Q, before)


def _targets(robot, seed: int, n: int):
    """(position, approach, pitch, q_near home, q_near perturbed) for n random in-limit joint
    vectors, then issue 14's slow targets."""
    rng = np.random.default_rng(seed)
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    home = np.array(robot.home, float)
    out = []
    for q in rng.uniform(lo, hi, size=(n, 5)):
        T = robot.fk(q)
        qp = np.clip(q + rng.uniform(-10.0, 10.0, 5), lo, hi)
        out.append((T[:3, 3], T[:3, 2], robot.tool_pitch(q), home, qp))
    for P, pitch in SLOW_TARGETS:
        q = robot.ik(P, pitch=pitch)[0] if pitch is not None else robot.ik(P)[0]
        T = robot.fk(q)
        out.append((T[:3, 3], T[:3, 2], robot.tool_pitch(q), home, q))
    return out


@pytest.mark.parametrize("name", ["shipped", "modified"])
def test_nearest_mode_ik_matches_the_python_path(name):
    """(b) and (c) in the nearest mode (what the server calls) from home and from the target
    perturbed: the same solution from both paths, also where Newton fails and the Python
    fallbacks (geometric start, root search, complete solver) take over."""
    py, c = pair(ROBOTS[name])
    n = 0
    for P, a, pitch, home, qp in _targets(py, 5, 60):
        for qn in (home, qp):
            for kw in ({"approach": a}, {"pitch": pitch}):
                got = c.ik(P, q_near=qn, nearest=True, **kw)
                want = py.ik(P, q_near=qn, nearest=True, **kw)
                assert len(got) == len(want) == 1, (P, kw, qn)
                np.testing.assert_allclose(got[0], want[0], rtol=0, atol=TOL)
                n += 1
    assert n == 4 * 62


def test_newton_near_matches_the_python_loop():
    """The C loop itself, held roll and free, approach: the same iterate (or the same
    refusal) as kinematics.ik_numeric's Python loop; also the reversed tool's refusal."""
    py, c = pair(ROBOTS["shipped"])
    solver = py._ik
    rng = np.random.default_rng(8)
    lo, hi = np.array(solver.lo), np.array(solver.hi)
    outcomes = set()
    for _ in range(150):
        qt = rng.uniform(lo, hi)
        q0 = np.clip(qt + rng.uniform(-40.0, 40.0, 5), lo, hi).tolist()
        T = py.fk(qt)
        cases = [
            {"up_component": T[2, 2], "hold": 3},
            {"up_component": T[2, 2], "hold": None},
            {"approach": T[:3, 2].tolist()},
            {"approach": (-T[:3, 2]).tolist()},
        ]
        for kw in cases:
            args = (py.chain, py.compiled.frame, T[:3, 3], q0, solver.lo, solver.hi)
            want = newton_near(*args, **kw)
            got = newton_near(*args, native=c.compiled.native, **kw)
            assert (got is None) == (want is None), kw
            outcomes.add(got is None)
            if got is not None:
                assert type(got) is list
                np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
    assert outcomes == {True, False}  # both the converged and the refused cases were seen


@pytest.mark.parametrize("name", ["shipped", "modified"])
def test_geometric_starts_match_the_python_path(name):
    """The nearest mode's geometric starts (kinematics.ik_near._approach_start and
    _pitch_start) in C: the same start (the closed-form arm branches, the wrist aimed along
    the approach, the candidate nearest q0) as the Python loops, also from far starts."""
    py, c = pair(ROBOTS[name])
    sp, sc = py._ik, c._ik
    assert sc.native_geo is not None and sp.native_geo is None
    rng = np.random.default_rng(4)
    lo, hi = np.array(sp.lo), np.array(sp.hi)
    seen = set()
    for _ in range(400):
        qt = rng.uniform(lo, hi)
        q0 = np.clip(qt + rng.uniform(-90.0, 90.0, 5), lo, hi).tolist()
        T = py.fk(qt)
        P, a = T[:3, 3].tolist(), T[:3, 2].tolist()
        for fn, args in ((ik_near._approach_start, (P, a, q0)), (ik_near._pitch_start, (P, q0))):
            want, got = fn(sp, *args), fn(sc, *args)
            assert (got is None) == (want is None)
            seen.add((fn.__name__, got is None))
            if fn is ik_near._approach_start:  # every start, nearest first
                assert len(got) == len(want) == 8
            if got is not None:
                np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
    assert ("_approach_start", False) in seen and ("_pitch_start", False) in seen


@pytest.mark.parametrize("name", ["shipped", "modified"])
def test_pitch_scan_starts_match_the_python_path(name):
    """The (c) scan's starts (kinematics.ik_near.pitch_scan_starts: sign changes of the
    pitch residual along joint 5, the branch ends bisected) in C: the same starts in the
    same order as the Python loop, at q0's roll and at others; and the scan's solution."""
    py, c = pair(ROBOTS[name])
    sp, sc = py._ik, c._ik
    rng = np.random.default_rng(6)
    lo, hi = np.array(sp.lo), np.array(sp.hi)
    counts, solved = [], 0
    for _ in range(60):
        qt = rng.uniform(lo, hi)
        q0 = np.clip(qt + rng.uniform(-90.0, 90.0, 5), lo, hi).tolist()
        P, sin_e = py.fk(qt)[:3, 3].tolist(), float(py.fk(qt)[2, 2])
        for q4 in (q0[3], float(rng.uniform(lo[3], hi[3]))):
            want = ik_near.pitch_scan_starts(sp, P, sin_e, q0, q4)
            got = ik_near.pitch_scan_starts(sc, P, sin_e, q0, q4)
            assert len(got) == len(want)
            counts.append(len(got))
            if got:
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)
        for own in (True, False):
            want = ik_near.pitch_scan(sp, P, sin_e, q0, own)
            got = ik_near.pitch_scan(sc, P, sin_e, q0, own)
            assert (got is None) == (want is None)
            if got is not None:
                solved += 1
                np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
    assert max(counts) >= 2 and min(counts) == 0 and solved >= 60


@pytest.mark.parametrize("impl", ["py", "c"])
def test_nearest_pitch_from_home_rarely_needs_the_complete_solver(impl):
    """From home, Newton from home and from the geometric start fail on about a quarter of
    random (c) targets; the scan at home's roll solves about a third of those before the
    Python root search, and the scan over other rolls nearly all that home's roll cannot
    reach, so few reach the complete solver's slow part (IKSolver._pitch_rest: least
    squares, then the sampled sweep, milliseconds: issue 14's p99). Before the scan 25-30 %
    reached the root search and ~17 % the complete solver; the answer keeps home's roll
    wherever the root search finds a root for it."""
    py, c = pair(ROBOTS["shipped"]) if impl == "c" else (ROBOTS["shipped"], None)
    robot = c if impl == "c" else dataclasses.replace(py, native=False)
    solver = robot._ik
    calls = []
    for name in ("_pitch_roll", "_pitch_rest"):
        real = getattr(solver, name)

        def spy(*args, _real=real, _name=name, **kw):
            out = _real(*args, **kw)
            own = _name == "_pitch_roll" and args[2] == 0.0  # home's roll
            calls.append((_name if _name == "_pitch_rest" or own else "grid", own and bool(out)))
            return out

        setattr(solver, name, spy)
    rng = np.random.default_rng(11)
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    home = np.array(robot.home, float)
    n = 150
    for q in rng.uniform(lo, hi, size=(n, 5)):
        before = len(calls)
        got = robot.ik(robot.position(q), pitch=robot.tool_pitch(q), nearest=True)
        assert len(got) == 1
        T = robot.fk(got[0])
        assert np.linalg.norm(T[:3, 3] - robot.position(q)) < 1e-6
        if ("_pitch_roll", True) in calls[before:]:  # home's roll (0) has a root
            assert got[0][3] == home[3] == 0.0
    roots = sum(name == "_pitch_roll" for name, _ in calls)
    complete = sum(name == "_pitch_rest" for name, _ in calls)
    assert roots <= 0.25 * n and complete <= 0.02 * n, (roots, complete)


@pytest.mark.parametrize("impl", ["py", "c"])
def test_nearest_approach_tries_the_geometric_starts_first_when_q_near_is_far(impl, monkeypatch):
    """(b): when q_near's TCP is more than ik_near.FAR_MM from the target (from home: Newton
    from there failed on about half the targets, its full 24 evaluations each) the geometric
    starts come first; near q_near (a jog, a line step) Newton from q_near still does. In C
    the whole sequence is one call (_native.approach_near): its report of which came first
    is checked (and its solutions against the Python path's in
    test_nearest_mode_ik_matches_the_python_path)."""
    py, c = pair(ROBOTS["shipped"]) if impl == "c" else (ROBOTS["shipped"], None)
    robot = c if impl == "c" else dataclasses.replace(py, native=False)
    starts = []
    real = ik_near._approach_newton

    def spy(solver, P, a, q0, *rest):
        starts.append(list(q0))
        return real(solver, P, a, q0, *rest)

    monkeypatch.setattr(ik_near, "_approach_newton", spy)
    if impl == "c":
        nat = robot.compiled.native
        real_c = nat.approach_near

        def spy_c(geo, P, a, rows, q0, *rest):
            q, starts_first = real_c(geo, P, a, rows, q0, *rest)
            starts.append("starts" if starts_first else list(q0))
            return q, starts_first

        monkeypatch.setattr(nat, "approach_near", spy_c)
    rng = np.random.default_rng(12)
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    home = np.array(robot.home, float)
    far = near = 0
    for q in rng.uniform(lo, hi, size=(40, 5)):
        T = robot.fk(q)
        for qn in (home, np.clip(q + 1.0, lo, hi)):
            starts.clear()
            got = robot.ik(T[:3, 3], approach=T[:3, 2], q_near=qn, nearest=True)
            assert len(got) == 1
            dist = np.linalg.norm(robot.position(qn) - T[:3, 3])
            if dist > ik_near.FAR_MM:
                far += 1
                assert starts[0] != qn.tolist()
            else:
                near += 1
                assert starts[0] == qn.tolist()
    assert far >= 20 and near >= 40


@pytest.mark.parametrize("held", [4, 5])
@pytest.mark.parametrize("name", ["shipped", "modified"])
def test_pitch_root_search_matches_the_python_path(name, held):
    """kinematics.ik_pitch.PitchRoots.roots in C (kinematics._native.pitch_roots): the same
    roots in the same order as the Python search (PitchRoots.roots_py) to 1e-9, at the
    target's own roll, at roll 0 (home's) and at a random roll, on random targets and issue
    14's slowest; the same with joint 5 held instead (PitchRoots swapped: the target's own
    joint 5, its limit, a random angle). Why 1e-9 holds: both run the same steps in the
    same order in doubles (the samples differ only by NumPy's matrix product rounding
    against the C sums, an ulp) and both refine each bracket to 1e-12 degrees (Illinois),
    so a root agrees to ~1e-12; a different bracket decision would change the count, which
    is checked too."""
    py, c = pair(ROBOTS[name])
    which = "pitch_roots" if held == 4 else "pitch_roots5"
    pp, pc = getattr(py._ik, which), getattr(c._ik, which)
    assert pp.native is None and pc.native is not None
    assert pp.swapped is (held == 5)
    rng = np.random.default_rng(21)
    lo, hi = np.array(py._ik.lo), np.array(py._ik.hi)
    j = held - 1
    cases = []
    for q in rng.uniform(lo, hi, size=(150, 5)):
        T = py.fk(q)
        X, Y, Z = py._ik.geo.to_base(*T[:3, 3])
        k = T[2, 2] / (pp.sg * pp.up)
        others = (0.0 if held == 4 else hi[j], float(rng.uniform(lo[j], hi[j])))
        cases += [(X, Y, Z, k, v) for v in (q[j], *others)]
    for P, pitch in SLOW_TARGETS:
        X, Y, Z = py._ik.geo.to_base(*P)
        k = np.sin(np.radians(pitch if pitch is not None else 30.0)) / (pp.sg * pp.up)
        cases += [(X, Y, Z, k, v) for v in (0.0, 45.0, -60.0)]
    total = 0
    for case in cases:
        want = pp.roots(*case)
        got = pc.roots(*case)
        assert pc.native(*case) == got  # the C result itself, not a Python fall-back
        assert len(got) == len(want), case
        if want:
            np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
        total += len(want)
    assert total >= len(cases)  # most cases have roots (a test that finds none proves little)
    # k = 0 (the singular points of PitchRoots.singular) stays in Python on both paths
    X, Y, Z = py._ik.geo.to_base(200.0, 0.0, 150.0)
    assert pc.roots(X, Y, Z, 0.0, 90.0) == pp.roots(X, Y, Z, 0.0, 90.0)


@pytest.mark.parametrize("name", ["shipped", "modified", "generic"])
def test_reach_bound_matches_the_python_path(name):
    """The reach bound every IK call tests first (kinematics.ik_reach.ReachBound.may_reach,
    the base transform included) in C: the same verdict as Python on points in and around
    the reach, the refusals among them; where the arm lacks the closed form neither has it."""
    py, c = pair(ROBOTS[name])
    sp, sc = py._ik, c._ik
    if sp.reach is None:
        assert sc._may_reach is None
        return
    assert sc._may_reach is not None and sp._may_reach is None
    rng = np.random.default_rng(9)
    verdicts = set()
    for P in rng.uniform(-700.0, 700.0, size=(3000, 3)).tolist():
        want = sp.may_reach(P)
        assert sc.may_reach(P) is want, P
        verdicts.add(want)
    assert verdicts == {True, False}


@pytest.mark.parametrize("name", ["shipped", "modified"])
def test_pitch_candidate_rolls_match_the_python_path(name):
    """PitchRoots.has_candidate (the complete (c) solver's test of each grid roll) in C
    (kinematics._native.pitch_candidate): the same verdict and the same near samples (the
    numerical finish's starts, in order, to 1e-9) as the Python loop, with and without them."""
    py, c = pair(ROBOTS[name])
    pp, pc = py._ik.pitch_roots, c._ik.pitch_roots
    assert pp.native_candidate is None and pc.native_candidate is not None
    rng = np.random.default_rng(22)
    lo, hi = np.array(py._ik.lo), np.array(py._ik.hi)
    verdicts, nears = set(), 0
    for q in rng.uniform(lo, hi, size=(120, 5)):
        T = py.fk(q)
        X, Y, Z = py._ik.geo.to_base(*T[:3, 3])
        k = T[2, 2] / (pp.sg * pp.up)
        for q4 in (q[3], 0.0, float(rng.uniform(lo[3], hi[3]))):
            want_near, got_near = [], []
            want = pp.has_candidate(X, Y, Z, k, q4, want_near)
            assert pc.has_candidate(X, Y, Z, k, q4, got_near) is want
            assert pc.has_candidate(X, Y, Z, k, q4) is pp.has_candidate(X, Y, Z, k, q4)
            assert len(got_near) == len(want_near)
            for (ga, gq), (wa, wq) in zip(got_near, want_near, strict=True):
                assert abs(ga - wa) <= TOL
                np.testing.assert_allclose(gq, wq, rtol=0, atol=TOL)
            verdicts.add(want)
            nears += len(want_near)
    assert verdicts == {True, False} and nears > 100
