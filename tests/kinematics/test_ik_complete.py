"""IK completeness: which solutions come back must not depend on q_near (only their order
does), except through the joints the task holds at q_near's values; and they must be every
solution a brute-force search (tests/kinematics/ik_reference.py) finds.

(a) position only holds the wrist (joints 4, 5), (c) position + pitch holds the roll (joint 4):
a 5-axis arm has a 2- and a 1-parameter family of solutions there, the held joints pick one
finite set. (b) position + approach holds nothing: its fast (default) path is not complete (see
the strict xfail), its ``complete=True`` mode is.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinematics
from tests.kinematics import ik_reference as ref

ROBOT = kinematics.default_robot()
SOLVER = ROBOT._ik
LO = np.array(SOLVER.lo)
HI = np.array(SOLVER.hi)


def check_valid(sols, q_near, P, pitch=None, approach=None):
    """Inside the limits, position error <= 1e-6 mm, task orientation met, nearest first,
    pairwise distinct by more than the comparison tolerance."""
    dists = [float(np.linalg.norm(s - q_near)) for s in sols]
    assert dists == sorted(dists), "not nearest to q_near first"
    for s in sols:
        assert ROBOT.within_limits(s), ROBOT.limit_violations(s)
        T = ROBOT.fk(s)
        assert np.abs(T[:3, 3] - P).max() <= 1e-6
        if pitch is not None:
            assert T[2, 2] == pytest.approx(math.sin(math.radians(pitch)), abs=1e-9)
        if approach is not None:
            assert np.abs(T[:3, 2] - approach).max() <= 1e-8
    assert len(ref.distinct(sols)) == len(sols), "two solutions within 1e-3 degrees"


def same_set(a, b) -> str:
    """'' when a and b hold the same solutions (within 1e-3 degrees), else what differs."""
    lack_b, lack_a = ref.missing(a, b), ref.missing(b, a)
    if not lack_a and not lack_b:
        return ""
    show = [[round(v, 3) for v in s.tolist()] for s in lack_b + lack_a]
    return f"only in one of the two sets: {show}"


def lacks(reference, sols) -> str:
    """'' when sols hold every solution of the brute force (they may hold more: its sampling
    can miss a root at the edge of the reachable region; check_valid vouches for those)."""
    lack = ref.missing(reference, sols)
    return f"missing {[[round(v, 3) for v in s.tolist()] for s in lack]}" if lack else ""


def targets(seed: int, n: int):
    rng = np.random.default_rng(seed)
    return rng, [rng.uniform(LO, HI) for _ in range(n)]


def _set_problems(q, sets, reference) -> list[str]:
    """What is wrong with one target's solution sets (one per q_near): a set that differs
    from the first, or a first set lacking a solution of the brute-force ``reference``."""
    tag = f"q = {q.round(3).tolist()}"
    out = [f"{tag}: q_near changed the set: {d}" for s in sets[1:] if (d := same_set(sets[0], s))]
    if diff := lacks(reference, sets[0]):
        out.append(f"{tag}: against brute force: {diff}")
    return out


def test_position_only_is_complete_for_the_held_wrist():
    rng, qs = targets(30, 24)
    problems = []
    for k, q in enumerate(qs):
        P = ROBOT.position(q)
        # even k: q_near's wrist is the target's (a solution exists there); odd: any wrist
        wrist = q[3:] if k % 2 == 0 else rng.uniform(LO[3:], HI[3:])
        nears = [np.r_[rng.uniform(LO[:3], HI[:3]), wrist] for _ in range(3)]
        nears.append(np.r_[q[:3], wrist])
        sets = [ROBOT.ik(P, q_near=qn) for qn in nears]
        for qn, sols in zip(nears, sets, strict=True):
            assert sols, f"no solution for the reachable target of q = {q.tolist()}"
            check_valid(sols, qn, P)
        held = sets[0][0][3:]
        assert all(np.abs(s[3:] - held).max() <= 1e-9 for s in sets[0]), "several wrists"
        if k % 2 == 0:
            np.testing.assert_allclose(held, wrist, atol=1e-9)
            assert not ref.missing([q], sets[0]), "the generating joints are missing"
        problems += _set_problems(q, sets, ref.position_only(SOLVER, P, held))
    assert not problems, "\n".join(problems)


def test_position_and_pitch_is_complete_for_the_held_roll():
    rng, qs = targets(31, 40)
    problems = []
    for k, q in enumerate(qs):
        P, pitch = ROBOT.position(q), ROBOT.tool_pitch(q)
        # even k: q_near's roll is the target's; odd: any roll (it may have no solution, and
        # the solver then finishes at a roll of its own)
        roll = q[3] if k % 2 == 0 else rng.uniform(LO[3], HI[3])
        nears = [np.r_[rng.uniform(LO[:3], HI[:3]), roll, rng.uniform(LO[4], HI[4])]]
        nears += [np.r_[q[:3], roll, q[4]], np.r_[0.0, 0.0, 0.0, roll, 0.0]]
        sets = [ROBOT.ik(P, pitch=pitch, q_near=qn) for qn in nears]
        for qn, sols in zip(nears, sets, strict=True):
            assert sols, f"no solution for the reachable target of q = {q.tolist()}"
            check_valid(sols, qn, P, pitch=pitch)
        held = sets[0][0][3]
        assert all(abs(s[3] - held) <= 1e-9 for s in sets[0]), "several rolls"
        if k % 2 == 0:
            assert held == pytest.approx(roll, abs=1e-9)
            assert not ref.missing([q], sets[0]), "the generating joints are missing"
        problems += _set_problems(q, sets, ref.with_pitch(SOLVER, P, pitch, held))
    assert not problems, "\n".join(problems)


def test_position_and_approach_solutions_are_valid_for_any_q_near():
    rng, qs = targets(32, 30)
    for q in qs:
        T = ROBOT.fk(q)
        for qn in (q, rng.uniform(LO, HI), np.array(ROBOT.home)):
            sols = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=qn)
            assert sols
            check_valid(sols, qn, T[:3, 3], approach=T[:3, 2])


# Targets where the brute force finds solutions the default (fast) solver's tracks (one fixed
# point per arm branch x wrist branch, iterated from q_near's wrist) do not reach: a track can
# have further fixed points, mostly near the wrist singularity (|q5| below ~15 degrees) and
# near folds.
APPROACH_GAPS = [
    [-85.57, 40.69, 9.95, -37.1, 43.06],  # four solutions, the tracks find one
    [51.85, 20.44, 16.86, 87.01, 8.83],
    [3.31, -29.09, 86.91, -42.71, -31.51],  # two solutions 0.5 degrees apart (near a fold)
]


@pytest.mark.xfail(strict=True, reason="(b) fast path: a track returns one fixed point")
@pytest.mark.parametrize("q", APPROACH_GAPS)
def test_position_and_approach_fast_path_is_complete(q):
    T = ROBOT.fk(q)
    sols = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=q)
    check_valid(sols, np.array(q), T[:3, 3], approach=T[:3, 2])
    assert not lacks(ref.with_approach(SOLVER, T[:3, 3], T[:3, 2]), sols)


def test_position_and_approach_complete_mode():
    """``complete=True`` adds the one-angle sweep (kinematics.ik_approach): the same set for
    every q_near, and every solution the brute force finds. Eight random targets besides
    the gaps: the brute force costs seconds per target (this test took ~290 s of its 300 s
    timeout on a loaded machine with sixteen)."""
    rng, qs = targets(33, 8)
    problems = []
    for q in [*map(np.array, APPROACH_GAPS), *qs]:
        T = ROBOT.fk(q)
        P, a = T[:3, 3], T[:3, 2]
        nears = [q, rng.uniform(LO, HI), np.array(ROBOT.home)]
        sets = [SOLVER.solutions(P, approach=a, q_near=qn, complete=True) for qn in nears]
        for qn, sols in zip(nears, sets, strict=True):
            check_valid(sols, qn, P, approach=a)
        assert not ref.missing([q], sets[0]), "the generating joints are missing"
        problems += _set_problems(q, sets, ref.with_approach(SOLVER, P, a))
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("q", APPROACH_GAPS)
def test_robot_model_ik_offers_the_complete_mode(q):
    """RobotModel.ik(..., complete=True) is the solver's complete mode, not the fast path."""
    T = ROBOT.fk(q)
    sols = ROBOT.ik(T[:3, 3], approach=T[:3, 2], q_near=q, complete=True)
    check_valid(sols, np.array(q), T[:3, 3], approach=T[:3, 2])
    assert not lacks(ref.with_approach(SOLVER, T[:3, 3], T[:3, 2]), sols)
