"""Every branch is found: the solver's set against a brute force that knows nothing of the
closed forms (a dense grid of joint vectors through the batch FK, the cells nearest the task
polished by least squares), and completeness over seeded random reachable targets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinematics
from kinematics.ik.numeric import Task, dls

ROBOT = kinematics.default_robot()
SOLVER = ROBOT.solver
LO = np.array([j.min_deg for j in ROBOT.joints])
HI = np.array([j.max_deg for j in ROBOT.joints])
SAME_DEG = 1e-4


def brute_force(task: Task, held: dict[int, float], steps: dict[int, int]) -> list[np.ndarray]:
    """Every solution with the joints ``held`` fixed: a grid over the other joints, its
    points within a few mm (and of the pitch) spread 8 degrees apart, each polished by
    Levenberg-Marquardt with the held joints kept; the distinct ones inside the limits."""
    axes = [
        np.array([held[i]]) if i in held else np.linspace(LO[i], HI[i], steps[i]) for i in range(5)
    ]
    Q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 5)
    T = ROBOT.fk_batch(Q)
    err = np.linalg.norm(T[:, :3, 3] - np.array(task.position), axis=1)
    if task.sin_pitch is not None:
        err += 100.0 * np.abs(T[:, 2, 2] - task.sin_pitch)
    order = np.argsort(err)
    order = order[err[order] < 25.0]
    picked: list[np.ndarray] = []
    for k in order[:4000]:
        if all(np.abs(Q[k] - p).max() > 8.0 for p in picked):
            picked.append(Q[k])
    out: list[np.ndarray] = []
    fj = ROBOT.compiled.frame_jacobian
    for p in picked:
        q, f = dls(fj, task, p.tolist(), SOLVER.lo, SOLVER.hi, hold=tuple(held), max_iter=80)
        q = np.array(q)
        fresh = all(np.abs(q - o).max() > SAME_DEG for o in out)
        if fresh and task.met(f, 1e-6) and ROBOT.within_limits(q):
            out.append(q)
    return out


def _missing(want, have):
    return [w for w in want if not any(np.abs(np.asarray(h) - w).max() <= 1e-3 for h in have)]


@pytest.mark.parametrize("seed", range(6))
def test_position_only_finds_every_arm_branch_of_the_held_wrist(seed):
    q = np.random.default_rng(seed).uniform(LO, HI)
    P = ROBOT.position(q)
    sols = ROBOT.ik(P, q_near=q)
    ref = brute_force(Task(tuple(P)), {3: q[3], 4: q[4]}, {0: 61, 1: 41, 2: 51})
    assert ref, "the brute force found nothing (it must at least find q)"
    assert not _missing(ref, sols), (q, ref, sols)
    for s in sols:  # and nothing the brute force does not know, with that wrist
        assert s[3:] == pytest.approx(q[3:], abs=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_position_and_pitch_finds_every_root_of_the_held_roll(seed):
    q = np.random.default_rng(100 + seed).uniform(LO, HI)
    P, pitch = ROBOT.position(q), ROBOT.tool_pitch(q)
    sols = ROBOT.ik(P, pitch=pitch, q_near=q)
    task = Task(tuple(P), sin_pitch=math.sin(math.radians(pitch)))
    ref = brute_force(task, {3: q[3]}, {0: 37, 1: 25, 2: 31, 4: 37})
    assert ref
    assert not _missing(ref, sols), (q, ref, sols)
    assert all(s[3] == pytest.approx(q[3], abs=1e-9) for s in sols)


def _completeness(kw_of, n: int, seed: int) -> tuple[float, list]:
    rng = np.random.default_rng(seed)
    solved, bad = 0, []
    for _ in range(n):
        q = rng.uniform(LO, HI)
        T = ROBOT.fk(q)
        kw = kw_of(q, T)
        sols = ROBOT.ik(T[:3, 3], **kw)
        solved += bool(sols)
        for s in sols:
            Ts = ROBOT.fk(s)
            wrong = np.abs(Ts[:3, 3] - T[:3, 3]).max() > 1e-6 or not ROBOT.within_limits(s)
            if "pitch" in kw:
                wrong |= abs(Ts[2, 2] - T[2, 2]) > 1e-9
            if "approach" in kw:
                wrong |= np.abs(Ts[:3, 2] - T[:3, 2]).max() > 1e-8
            if wrong:
                bad.append((q, s))
    return solved / n, bad


@pytest.mark.parametrize(
    "task",
    ["position", "pitch", "approach"],
)
def test_fresh_targets_from_home_are_solved(task):
    """Random reachable targets (FK of random joints in the limits) from q_near = home, on
    1,000 (approach 300): no wrong solution, and at least 99.9 % solved (the issue's floor;
    benchmarks/kinematics.py counts it on 100,000), 99 % for the approach's 300 (about 0.1 %
    missed: there is no complete search for the approach)."""
    kw_of = {
        "position": lambda q, T: {},
        "pitch": lambda q, T: {"pitch": ROBOT.tool_pitch(q)},
        "approach": lambda q, T: {"approach": T[:3, 2]},
    }[task]
    rate, bad = _completeness(kw_of, 1000 if task != "approach" else 300, seed=7)
    assert not bad
    assert rate >= (0.999 if task != "approach" else 0.99), rate
