"""Brute-force IK references for the completeness tests: dense sampling, then damped least
squares to the tolerances. Slow (tenths of a second per target) and free of the solver's
search heuristics (no pruning, no starting point taken from q_near)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from kinematics.ik_numeric import Task, solve_dls

DISTINCT_DEG = 1e-3


def distinct(sols, tol: float = DISTINCT_DEG) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for s in sols:
        s = np.asarray(s, dtype=float)
        if not any(np.abs(s - o).max() <= tol for o in out):
            out.append(s)
    return out


def missing(want, have, tol: float = DISTINCT_DEG) -> list[np.ndarray]:
    """The solutions of ``want`` with none of ``have`` within tol degrees (every joint)."""
    return [w for w in want if not any(np.abs(np.asarray(h) - w).max() <= tol for h in have)]


def _polish(solver, task: Task, q0, frozen=()) -> np.ndarray | None:
    """Damped least squares from q0 inside the limits, the joints ``frozen`` held at q0's."""
    lo, hi = list(solver.lo), list(solver.hi)
    for i in frozen:
        lo[i] = hi[i] = float(q0[i])
    q, _err, t = solve_dls(solver.chain, task, q0, lo, hi, max_iter=200, tol=1e-12)
    return np.array(q) if task.satisfied(t, 1e-7, 1e-9) else None


def _polish_new(solver, task: Task, q0, known) -> np.ndarray | None:
    """Least squares over all joints from q0, unless a short run lands within KNOWN_DEG of a
    solution in ``known`` (it converges there: most starts do, and this is what keeps the
    brute force of task (b) within seconds); a run that stalls is stopped."""
    lo, hi = list(solver.lo), list(solver.hi)
    q, _err, t = solve_dls(solver.chain, task, q0, lo, hi, max_iter=SHORT_ITER, tol=1e-12)
    if any(np.abs(np.asarray(q) - k).max() <= KNOWN_DEG for k in known):
        return None
    if not task.satisfied(t, 1e-7, 1e-9):
        q, _err, t = solve_dls(
            solver.chain, task, q, lo, hi, max_iter=200, tol=1e-12, min_gain=STALL_GAIN
        )
    return np.array(q) if task.satisfied(t, 1e-7, 1e-9) else None


SHORT_ITER = 10
KNOWN_DEG = 0.01  # far below the 0.5 degrees between the closest pair of solutions seen
STALL_GAIN = 1e-3


def position_only(solver, P, wrist) -> list[np.ndarray]:
    """Task (a) with joints 4, 5 held at ``wrist``: least squares from a 4 x 4 x 4 grid of
    arm starts over the limits."""
    task = Task(tuple(map(float, P)))
    axes = [np.linspace(lo + 5.0, hi - 5.0, 4) for lo, hi in solver.limits[:3]]
    found = []
    for q1, q2, q3 in itertools.product(*axes):
        q = _polish(solver, task, [q1, q2, q3, *wrist], frozen=(3, 4))
        if q is not None:
            found.append(q)
    return distinct(found)


def _arm_q(geo, th, limits) -> list[float] | None:
    q = [geo.q_from_theta(i, th[i]) for i in range(3)]
    ok = all(lo - 1e-6 <= v <= hi + 1e-6 for v, (lo, hi) in zip(q, limits, strict=False))
    return q if ok else None


def with_pitch(solver, P, pitch: float, roll: float, step: float = 0.25) -> list[np.ndarray]:
    """Task (c) with joint 4 held at ``roll``: the pitch error sampled every ``step`` degrees of
    joint 5 for each of the four closed-form arm branches, each sign change bisected and the
    root polished by least squares (joint 4 held)."""
    g = solver.geo
    sin_e = math.sin(math.radians(pitch))
    task = Task(tuple(map(float, P)), up_component=sin_e)
    X, Y, Z = g.to_base(*map(float, P))
    up = g.dir_to_base(0.0, 0.0, 1.0)
    lo5, hi5 = solver.limits[4]
    xs = np.arange(lo5, hi5 + 0.5 * step, step)

    def err(q5, branch):
        th = g.arm(X, Y, Z, g.tcp3(roll, q5), branch)
        if th is None:
            return None, None
        u = g.dir_to_frame3(up, th[0], th[1] + th[2])
        a = g.approach3(g.theta(3, roll), g.theta(4, q5))
        return a[0] * u[0] + a[1] * u[1] + a[2] * u[2] - sin_e, th

    found = []
    for branch in range(4):
        fs = [err(x, branch)[0] for x in xs]
        for i in range(len(xs)):  # a root on a sample (joint 5 on a limit, say)
            th = err(xs[i], branch)[1] if fs[i] is not None and abs(fs[i]) < 1e-6 else None
            q = None if th is None else _arm_q(g, th, solver.limits)
            s = None if q is None else _polish(solver, task, [*q, roll, xs[i]], frozen=(3,))
            if s is not None:
                found.append(s)
        for i in range(len(xs) - 1):
            f0, f1 = fs[i], fs[i + 1]
            if f0 is None or f1 is None or (f0 > 0) == (f1 > 0):
                continue
            a, b = xs[i], xs[i + 1]
            for _ in range(60):
                m = 0.5 * (a + b)
                fm = err(m, branch)[0]
                if fm is None:
                    break
                if (fm > 0) == (f0 > 0):
                    a, f0 = m, fm
                else:
                    b = m
            m = 0.5 * (a + b)
            th = err(m, branch)[1]
            q = None if th is None else _arm_q(g, th, solver.limits)
            if q is not None:
                s = _polish(solver, task, [*q, roll, m], frozen=(3,))
                if s is not None:
                    found.append(s)
    return distinct(found)


def with_approach(solver, P, approach, step: float = 5.0) -> list[np.ndarray]:
    """Task (b): the wrist box sampled every ``step`` degrees; for each sample the four
    closed-form arm branches put the wrist centre on target, and the samples whose tool
    approach is within 0.3 (unit vectors) of the target one start least squares over all
    five joints."""
    g = solver.geo
    P = np.asarray(P, dtype=float)
    a = np.asarray(approach, dtype=float) / np.linalg.norm(approach)
    task = Task(tuple(P), approach=tuple(a))
    W = g.to_base(*(P - g.tool_length * a))
    ab = g.dir_to_base(*a)
    starts = []
    (lo4, hi4), (lo5, hi5) = solver.limits[3], solver.limits[4]
    for q4 in np.arange(lo4, hi4 + 1e-9, step):
        for q5 in np.arange(lo5, hi5 + 1e-9, step):
            w = g.o5_3(q4, q5)
            have = g.approach3(g.theta(3, q4), g.theta(4, q5))
            for branch in range(4):
                th = g.arm(*W, w, branch)
                if th is None:
                    continue
                want = g.dir_to_frame3(ab, th[0], th[1] + th[2])
                e = math.dist(want, have)
                if e < 0.3:
                    starts.append((e, [*(g.q_from_theta(i, th[i]) for i in range(3)), q4, q5]))
    starts.sort(key=lambda s: s[0])
    found = []
    for _e, q0 in starts:
        if any(np.abs(np.asarray(q0) - f).max() < 0.5 * step for f in found):
            continue  # a start next to a solution already found
        s = _polish_new(solver, task, q0, found)
        if s is not None:
            found.append(s)
    return distinct(found)
