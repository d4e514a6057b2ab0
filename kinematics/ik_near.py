"""The nearest-solution mode of the IK: one solution, the one continuing q_near.

What the product uses (app/server/motion.py ``ik_near``: jogs, straight-line steps, moves):
it takes the first solution only, so the complete root search (every root for the held roll,
kinematics.ik_pitch) is spent on solutions nobody looks at. Here:

1. damped Newton from q_near on the reduced task (kinematics.ik_numeric.newton_near:
   position + pitch with q_near's roll held, or position + approach), inside the limits;
2. the same from a geometric start: the arm in closed form for the target with q_near's
   wrist (joint 1 from the wrist point's azimuth, joints 2, 3 by the law of cosines; for an
   approach the wrist centre is known, the wrist aimed along the approach), the branch
   nearest q_near (for (b) each branch in turn, nearest first);
3. (c) the complete root search at q_near's roll (IKSolver._pitch_roll), its nearest root;
   then Newton with the roll free (where q_near's roll has no solution at all: the
   continuation changes the roll a little instead of jumping to another roll of a grid);
4. the complete solver, its nearest solution: every reachable target the complete mode
   solves is still solved.

What comes back is a solution (FK-checked to 1e-7 mm, pitch / approach to 1e-10), not
certified to be the nearest: from a q_near far from every solution Newton can end on
another branch than the nearest. Near q_near (a jog or line step, a few degrees) it is the
nearest root of the complete mode for q_near's roll (tests/kinematics/test_ik_near.py).
"""

from __future__ import annotations

import math

from kinematics.ik_numeric import Task, newton_near

TRACK_DEG = 10.0  # (c) track: the furthest a joint may be from q_near's (a jog step: < 2)
VERTICAL = 1.0 - 1e-9  # |sin pitch| above this: the pitch row's gradient vanishes


def _clip(solver, q) -> list[float]:
    return [min(h, max(lo, float(v))) for v, lo, h in zip(q, solver.lo, solver.hi, strict=True)]


def _closest(cands, qn):
    """The candidate joint vector nearest qn (Euclidean, degrees), or None."""
    best, pick = math.inf, None
    for q in cands:
        d = sum((a - b) * (a - b) for a, b in zip(q, qn, strict=True))
        if d < best:
            best, pick = d, q
    return pick


def _first(solver, found, qn):
    from kinematics.ik import _ordered

    out = _ordered(found, qn)
    return tuple(out[0].tolist()) if out else None


def _pitch_newton(solver, P, sin_e, q0, hold=3):
    return newton_near(
        solver.chain, solver.compiled.frame, P, q0, solver.lo, solver.hi,
        up_component=sin_e, hold=hold, native=solver.compiled.native,
    )  # fmt: skip


def _pitch_start(solver, P, q0):
    """Geometric start for (c): the arm in closed form for P with q0's wrist, the branch
    nearest q0 (any branch, also outside the limits: Newton clips it in)."""
    g = solver.geo
    if g is None:
        return None
    X, Y, Z = g.to_base(*P)
    if solver.native_geo is not None:
        arm = solver.compiled.native.pitch_start(solver.native_geo, (X, Y, Z), q0)
    else:
        arms = g.arm_all_q(X, Y, Z, g.tcp3(q0[3], q0[4]), solver._wide)
        arm = _closest([a[:3] for a in arms], q0[:3])
    return None if arm is None else _clip(solver, (*arm, q0[3], q0[4]))


def track_pitch(solver, P, sin_e, qn) -> tuple | None:
    """``track=True``: Newton from q_near (roll held), then from the geometric start, then
    the curve following of IKSolver._pitch_track; the one solution when it lies within
    TRACK_DEG of q_near at every joint, else None (the caller runs the complete search)."""
    if abs(sin_e) > VERTICAL or not solver.within(qn):
        return None
    for k in range(2):  # the geometric start only computed when q_near's fails
        q0 = qn if k == 0 else _pitch_start(solver, P, qn)
        q = None if q0 is None else _pitch_newton(solver, P, sin_e, q0)
        if q is not None and max(abs(a - b) for a, b in zip(q, qn, strict=True)) <= TRACK_DEG:
            return tuple(q)
    return solver._pitch_track(P, sin_e, qn)


def nearest_pitch(solver, P, sin_e, qn) -> tuple | None:
    """(c) in the nearest mode (steps 1-4 of the module docstring)."""
    if abs(sin_e) <= VERTICAL:
        q0 = _clip(solver, qn)
        for k in range(2):  # the geometric start only computed when q_near's fails
            start = q0 if k == 0 else _pitch_start(solver, P, q0)
            q = None if start is None else _pitch_newton(solver, P, sin_e, start)
            if q is not None:
                return tuple(q)
        if solver.pitch_roots is not None and solver._in(3, qn[3]):
            task = Task(tuple(P), up_component=sin_e)
            q = _first(solver, solver._pitch_roll(task, sin_e, qn[3]), qn)
            if q is not None:
                return q
        q = _pitch_newton(solver, P, sin_e, q0, hold=None)
        if q is not None:
            return tuple(q)
    return _first(solver, solver._pitch(P, sin_e, qn), qn)


def _approach_start(solver, P, a, q0) -> list:
    """Geometric starts for (b): the wrist centre P - L a is exact, the arm in closed form
    for it (q0's wrist sets the wrist centre's offset in frame 3), the wrist aimed along a;
    every (arm branch, wrist branch), nearest q0 first (any branch, also outside the
    limits: the caller clips the one it uses)."""
    g = solver.geo
    if g is None or g.tool_length is None:
        return []
    L = g.tool_length
    target = g.to_base(P[0] - L * a[0], P[1] - L * a[1], P[2] - L * a[2])
    ab = g.dir_to_base(*a)
    th4, th5 = g.theta(3, q0[3]), g.theta(4, q0[4])
    if solver.native_geo is not None:
        return solver.compiled.native.approach_start(solver.native_geo, target, ab, th4, th5, q0)
    qt = g.q_from_theta
    cands = []
    for branch in range(4):
        th, wrs = g.approach_map_both(*target, ab, branch, th4, th5)
        arm = (qt(0, th[0]), qt(1, th[1]), qt(2, th[2]))
        for wr in wrs:
            if wr is not None:
                cands.append((*arm, qt(3, wr[0]), qt(4, wr[1])))
    cands.sort(key=lambda q: sum((x - y) * (x - y) for x, y in zip(q, q0, strict=True)))
    return cands


def nearest_approach(solver, P, a, qn) -> tuple | None:
    """(b) in the nearest mode: Newton from q_near, then from each geometric start, nearest
    first (the nearest one alone left about 10 % of the targets from home to the complete
    solver, milliseconds; the others bring that to about 1 %), then the approach solver's
    nearest solution."""
    q0 = _clip(solver, qn)
    q = _approach_newton(solver, P, a, q0)
    if q is None:  # the geometric starts only computed when q_near's Newton fails
        for start in _approach_start(solver, P, a, q0):
            q = _approach_newton(solver, P, a, _clip(solver, start))
            if q is not None:
                break
    if q is not None:
        return tuple(q)
    return _first(solver, solver._approach(P, a, qn), qn)


def _approach_newton(solver, P, a, q0):
    return newton_near(
        solver.chain, solver.compiled.frame, P, q0, solver.lo, solver.hi,
        approach=a, native=solver.compiled.native,
    )  # fmt: skip
