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
3. (c) the scan at q_near's roll (pitch_scan: starts where the closed-form arm's pitch
   residual changes sign along joint 5, Newton with the roll held from them; the starts in
   C where built); then the complete root search at q_near's roll (IKSolver._pitch_roll),
   its nearest root (so q_near's roll is kept wherever it has a root); then Newton with
   the roll free (where q_near's roll has no solution at all: the continuation changes
   the roll a little);
4. the complete solver's grids (IKSolver._pitch_grids: the root search at a grid of rolls,
   then at a grid of joint-5 angles held), the nearest solution of the first that has one;
   then the scan at a grid of other rolls, nearest q_near's first; then the rest of the
   complete solver (IKSolver._pitch_rest), its nearest solution: every reachable target the
   complete mode solves is still solved.

What comes back is a solution (FK-checked to 1e-7 mm, pitch / approach to 1e-10), not
certified to be the nearest: from a q_near far from every solution Newton can end on
another branch than the nearest. Near q_near (a jog or line step, a few degrees) it is the
nearest root of the complete mode for q_near's roll (tests/kinematics/test_ik_near.py).
"""

from __future__ import annotations

import math

from kinematics.ik_numeric import _NEAR, NEAR_ITER, Task, approach_rows, newton_near

TRACK_DEG = 10.0  # (c) track: the furthest a joint may be from q_near's (a jog step: < 2)
# (b): q_near's TCP this far (mm) from the target: the geometric starts before Newton from
# q_near (from home Newton failed on about half the targets, 24 evaluations each)
FAR_MM = 100.0
VERTICAL = 1.0 - 1e-9  # |sin pitch| above this: the pitch row's gradient vanishes


def _clip(solver, q) -> list[float]:
    """q clipped into the limits, as min(hi, max(lo, v)) per joint (NaN -> lo), in half its
    time (a (b) solve from home called it twice: ~7 us each on the loaded host)."""
    return [
        lo if not v >= lo else hi if v > hi else v
        for v, lo, hi in zip(map(float, q), solver.lo, solver.hi, strict=True)
    ]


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


def _pitch_newton(solver, P, sin_e, q0, hold=3, max_iter=NEAR_ITER):
    return newton_near(
        solver.chain, solver.compiled.frame, P, q0, solver.lo, solver.hi,
        up_component=sin_e, hold=hold, native=solver.compiled.native, max_iter=max_iter,
    )  # fmt: skip


def hold_roll_newton(solver, P, sin_e, qn) -> tuple | None:
    """(c) by Newton from q_near with its roll held: the solution continuing q_near, or None."""
    if abs(sin_e) > VERTICAL:
        return None
    q = _pitch_newton(solver, P, sin_e, qn)  # hold=3: the roll stays q_near's
    return None if q is None else tuple(q)


def free_roll_newton(solver, P, sin_e, q0) -> tuple | None:
    """(c) by Newton from q0 (clipped into the limits), every joint free: a solution near
    q0, or None."""
    if abs(sin_e) > VERTICAL:
        return None
    q = _pitch_newton(solver, P, sin_e, _clip(solver, q0), hold=None)
    return None if q is None else tuple(q)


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
    own_done = False  # the root search at q_near's roll found nothing
    q0 = _clip(solver, qn)
    vertical = abs(sin_e) > VERTICAL
    if not vertical:
        for k in range(2):  # the geometric start only computed when q_near's fails
            start = q0 if k == 0 else _pitch_start(solver, P, q0)
            q = None if start is None else _pitch_newton(solver, P, sin_e, start)
            if q is not None:
                return tuple(q)
        q = pitch_scan(solver, P, sin_e, q0, own=True)
        if q is not None:
            return q
        if solver.pitch_roots is not None and solver._in(3, qn[3]):
            task = Task(tuple(P), up_component=sin_e)
            q = _first(solver, solver._pitch_roll(task, sin_e, qn[3]), qn)
            if q is not None:
                return q
            own_done = True
        q = _pitch_newton(solver, P, sin_e, q0, hold=None)
        if q is not None:
            return tuple(q)
    if solver.pitch_roots is None:
        q = None if vertical else pitch_scan(solver, P, sin_e, q0, own=False)
        return q if q is not None else _first(solver, solver._pitch(P, sin_e, qn), qn)
    # the complete search's grids (of rolls, then of joint 5 held: one root search in C per
    # roll with a candidate) before the scan of the other rolls, Newton from each roll's
    # starts in turn, which costs more where it fails (most targets that get this far)
    found, rest = solver._pitch_grids(P, sin_e, qn, own_done=own_done)
    if found:
        return _first(solver, found, qn)
    q = None if vertical else pitch_scan(solver, P, sin_e, q0, own=False)
    return q if q is not None else _first(solver, solver._pitch_rest(rest), qn)


SCAN_Q5 = 13  # (c) scan: joint-5 samples over its limits per roll
SCAN_ROLLS = 25  # ... rolls over joint 4's limits, after q0's own (nearest q0's first)
SCAN_MARGIN = 10.0  # degrees: a start further outside the limits is not tried
SCAN_EDGE = 10  # bisections of a branch's end between two samples
SCAN_COARSE = 4  # every 4th roll first (30 degrees apart on the shipped arm)
SCAN_TRIES = 4  # Newton tries per roll, nearest starts first
SCAN_ITER = 4  # Newton steps from a scan start (position exact, pitch nearly: 2-3 steps)


def _arm_branches(g, X, Y, Z, w) -> list:
    """The four branches of the closed-form arm (ArmGeometry.arm_all_q's formulas, index
    2 * shoulder + elbow), joint degrees, unlimited; None where a branch does not exist."""
    vx, vy, h = g.link3(w)
    rho2 = X * X + Y * Y - h * h
    out = [None] * 4
    if rho2 < 0.0:
        return out
    r0, sg, a2 = math.sqrt(rho2), g.sigma1, g.a2
    base, y1 = math.atan2(Y, X), sg * (Z - g.d1)
    L2 = vx * vx + vy * vy
    L, phi = math.sqrt(L2), math.atan2(vy, vx)
    qt = g.q_from_theta
    for ir, r in enumerate((r0, -r0)):
        q1 = qt(0, base - math.atan2(-sg * h, r))
        x1 = r - g.a1
        cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L)
        if abs(cg) > 1.0:
            continue
        s0, e = math.sqrt(1.0 - cg * cg), math.atan2(y1, x1)
        for ie, sgm in enumerate((s0, -s0)):
            q3 = qt(2, math.atan2(sgm, cg) - phi)
            q2 = qt(1, e - math.atan2(L * sgm, a2 + L * cg))
            out[2 * ir + ie] = (q1, q2, q3)
    return out


def _scan_rolls(solver, q4) -> list[float]:
    """q4, then a coarse grid of rolls (every SCAN_COARSE-th of SCAN_ROLLS over joint 4's
    limits), then the rest, each nearest q4 first (bands of rolls with a solution are often
    wide: the coarse ones find one sooner)."""
    lo, hi = solver.limits[3]
    grid = [lo + (hi - lo) * i / (SCAN_ROLLS - 1) for i in range(SCAN_ROLLS)]
    coarse = sorted(grid[::SCAN_COARSE], key=lambda r: abs(r - q4))
    fine = sorted((r for i, r in enumerate(grid) if i % SCAN_COARSE), key=lambda r: abs(r - q4))
    return [q4, *coarse, *fine]


def pitch_scan_starts(solver, P, sin_e, q0, q4) -> list:
    """(c) starts at roll q4: the arm in closed form on a joint-5 grid, per branch; where
    the pitch residual (approach z - sin_e) changes sign between two samples, the start at
    the linearly interpolated joint 5 (position exact, pitch nearly). Where a branch ends
    between two samples (the reach's edge) the edge is bisected (SCAN_EDGE steps): a sign
    change before it gives a start the same way, else the edge itself when the residual
    falls towards it. Nearest q0 first, unclipped, those within SCAN_MARGIN of the limits
    (kinematics._native.scan_starts does the same in C)."""
    g = solver.geo
    X, Y, Z = g.to_base(*P)
    if solver.native_geo is not None:
        return solver.compiled.native.scan_starts(
            solver.native_geo, (X, Y, Z), sin_e, q0, q4, SCAN_Q5, solver.lo, solver.hi,
            SCAN_MARGIN, SCAN_EDGE,
        )  # fmt: skip
    lo5, hi5 = solver.limits[4]
    frame = solver.compiled.frame
    cands = []

    def arm(b, x):
        return _arm_branches(g, X, Y, Z, g.tcp3(q4, x))[b]

    def add(b, x):
        a = arm(b, x)
        if a is not None:
            q = (*a, q4, x)
            if all(
                lo - SCAN_MARGIN <= v <= hi + SCAN_MARGIN
                for v, lo, hi in zip(q, solver.lo, solver.hi, strict=True)
            ):
                cands.append(q)

    def crossing(b, x0, v0, x1, v1):
        if (v0 > 0.0) != (v1 > 0.0):
            add(b, x0 - v0 * (x1 - x0) / (v1 - v0))
            return True
        return False

    def edge(b, xg, vg, xb):
        good, bad = xg, xb
        for _ in range(SCAN_EDGE):
            m = 0.5 * (good + bad)
            if arm(b, m) is not None:
                good = m
            else:
                bad = m
        if good == xg:
            return
        ve = frame(*arm(b, good), q4, good)[8] - sin_e
        if not crossing(b, xg, vg, good, ve) and abs(ve) < abs(vg):
            add(b, good)

    prev = [None] * 4  # per branch: None, (q5, None) past the edge, or (q5, residual)
    for i in range(SCAN_Q5):
        q5 = lo5 + (hi5 - lo5) * i / (SCAN_Q5 - 1)
        arms = _arm_branches(g, X, Y, Z, g.tcp3(q4, q5))
        for b, a in enumerate(arms):
            v = None if a is None else frame(*a, q4, q5)[8] - sin_e
            p = prev[b]
            if p is not None:
                if v is not None and p[1] is not None:
                    crossing(b, p[0], p[1], q5, v)
                elif v is not None:
                    edge(b, q5, v, p[0])
                elif p[1] is not None:
                    edge(b, p[0], p[1], q5)
            prev[b] = (q5, v)
    cands.sort(key=lambda q: sum((x - y) * (x - y) for x, y in zip(q, q0, strict=True)))
    return cands


def pitch_scan(solver, P, sin_e, q0, own: bool) -> tuple | None:
    """(c) Newton (roll held) from the scan's starts (the SCAN_TRIES nearest q0 per roll):
    ``own``: at q0's roll only, else at the grid rolls (_scan_rolls, q0's excluded); the
    first solution, or None."""
    if solver.geo is None:
        return None
    rolls = _scan_rolls(solver, q0[3])
    rolls = rolls[:1] if own else rolls[1:]
    if solver.native_geo is not None:  # the same loop in C, Newton included
        q = solver.compiled.native.scan_solve(
            solver.native_geo, P, solver.geo.to_base(*P), sin_e, q0, rolls, SCAN_Q5,
            solver.lo, solver.hi, SCAN_MARGIN, SCAN_EDGE, SCAN_TRIES, _NEAR, SCAN_ITER,
        )  # fmt: skip
        return None if q is None else tuple(q)
    for q4 in rolls:
        for start in pitch_scan_starts(solver, P, sin_e, q0, q4)[:SCAN_TRIES]:
            q = _pitch_newton(solver, P, sin_e, start, max_iter=SCAN_ITER)  # clipped there
            if q is not None:
                return tuple(q)
    return None


def _approach_start(solver, P, a, q0) -> list:
    """Geometric starts for (b): the wrist centre P - L a is exact, the arm in closed form
    for it (q0's wrist sets the wrist centre's offset in frame 3), the wrist aimed along a;
    every (arm branch, wrist branch), nearest q0 first (any branch, also outside the
    limits: the caller clips the one it uses)."""
    if solver.native_geo is not None:
        return solver.compiled.native.approach_start(solver.native_geo, P, a, q0)
    g = solver.geo
    if g is None or g.tool_length is None:
        return []
    L = g.tool_length
    target = g.to_base(P[0] - L * a[0], P[1] - L * a[1], P[2] - L * a[2])
    ab = g.dir_to_base(*a)
    th4, th5 = g.theta(3, q0[3]), g.theta(4, q0[4])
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
    nearest solution. With q_near's TCP more than FAR_MM from the target the geometric
    starts come before Newton from q_near."""
    q0 = _clip(solver, qn)
    g = approach_rows(a)
    if solver.native_geo is not None:  # the same sequence in one C call
        q, _far = solver.compiled.native.approach_near(
            solver.native_geo, P, a, g, q0, solver.lo, solver.hi, _NEAR, NEAR_ITER, FAR_MM
        )
        return q if q is not None else _first(solver, solver._approach(P, a, qn), qn)
    t = solver.compiled.frame(*q0)
    far = (t[9] - P[0]) ** 2 + (t[10] - P[1]) ** 2 + (t[11] - P[2]) ** 2 > FAR_MM * FAR_MM
    q = None if far else _approach_newton(solver, P, a, q0, g)
    if q is None:  # the geometric starts only computed when q_near's Newton fails
        for start in _approach_start(solver, P, a, q0):
            q = _approach_newton(solver, P, a, start, g)  # newton_near clips the start in
            if q is not None:
                break
    if q is None and far:
        q = _approach_newton(solver, P, a, q0, g)
    if q is not None:
        return tuple(q)
    return _first(solver, solver._approach(P, a, qn), qn)


def _approach_newton(solver, P, a, q0, g=None):
    """Newton (b) from q0; ``g``: approach_rows(a), computed once per target (then the C
    loop is called directly: P is already floats)."""
    n = solver.compiled.native
    if n is not None and g is not None:
        return n.newton_near("b", None, q0, P, g, solver.lo, solver.hi, _NEAR, NEAR_ITER)
    return newton_near(
        solver.chain, solver.compiled.frame, P, q0, solver.lo, solver.hi,
        approach=a, native=solver.compiled.native, rows=g,
    )  # fmt: skip
