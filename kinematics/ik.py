"""Inverse kinematics for what a 5-axis arm can do.

Tasks (targets in the base frame, mm; angles in degrees):
  (a) position only: the wrist joints (4, 5) stay at ``q_near``'s values and joints 1-3 are
      solved in closed form (up to 4 solutions); if none is inside the limits other wrist
      settings are tried, then the numerical solver.
  (b) position + approach (the tool z axis, a unit vector): a wrist-centre iteration over the
      closed-form arm and wrist solutions (up to 8 tracks).
  (c) position + pitch (the approach's elevation above the horizontal, +90 = pointing up):
      joint 4 (roll) stays at ``q_near``'s value; joint 5 is the root of one equation on four
      curves (kinematics.ik_pitch: the pitch fixes theta2 + theta3 in closed form, the
      shoulder closes the loop), the arm in closed form from it. ``track=True`` (a jog or
      line step) first runs the nearest mode's Newton from q_near, then follows q_near's own
      curve, and returns that one solution when close.
``nearest=True`` (kinematics.ik_near): for (b) and (c) one solution, the one damped Newton
reaches from q_near (roll held for (c)), the searches below only where that fails.
A target outside the reach bound (kinematics.ik_reach) is refused before any solving.
Every solution is inside the joint limits; distinct solutions come nearest to ``q_near``
first. Structures without the closed form use damped least squares throughout.

What "every solution" means (a 5-axis arm has a 2-parameter family of solutions for (a) and
a 1-parameter one for (c); the held joints pick one finite set):
  (a) every solution with q_near's wrist: all four closed-form arm branches, exactly. When that
      wrist has none inside the limits, every solution with the first wrist found by a search
      that depends on q_near's wrist only. So the set depends on q_near's joints 4, 5 only.
  (c) every root over joint 5's range with q_near's roll, on each of the four curves: sign
      changes between 37 fixed samples, folds (a small minimum of |f| whose parabola comes
      near zero), the edges of the valid region (bisected, the interval before them
      resampled densely) and windows of it narrower than the sample spacing (their edges in
      closed form) are bracketed; at a pitch of 0 the points where the approach lies along
      joint 2's axis (the pitch holds for any arm, the curves meet) add the position-only
      closed form with that wrist. Not guaranteed: two roots closer than the spacing without
      a detected fold between them. When that roll has none, every root with the roll the
      fall-back finds (the rolls of a fixed grid nearest q_near's first), else every root
      with joint 5 held at the first angle of a fixed grid that has one (the roll the
      unknown, the same search with the wrist joints' roles exchanged: where the rolls with
      a solution are a band narrower than the roll grid), else Newton and least squares
      from the closest starts. The set depends on q_near's joints 4 and 5 only.
  (b) holds nothing (position and approach fix a finite set). The default fast path is NOT
      complete: each track returns the one fixed point it reaches from q_near's wrist, and the
      tracks whose first estimate lies well inside the limits are run first, the others only
      when those find nothing. A track can have further fixed points (mostly near the wrist
      singularity, |q5| below ~15 degrees, and near folds): on random targets about one in
      twelve has a solution that is not returned, and which ones come back can depend on
      q_near. What is returned is always a solution, the nearest first.
      ``solutions(..., complete=True)`` adds the sweep of kinematics.ik_approach (one angle,
      the rest in closed form; ~6 ms median, ~20 ms p99): on 294 random targets it returned
      every solution the brute force of tests/kinematics/ik_reference.py finds, the same set
      for each q_near tried. Not guaranteed: two roots of the sweep closer than its
      refinement resolves with no fold detected, and theta1 where the wrist point passes
      within a few mm of joint 1's axis (the sweep alone missed 2 of those 294; the fast
      path's tracks, kept in the result, supplied them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from kinematics.ik_approach import ApproachSweep
from kinematics.ik_geometry import ArmGeometry, limit_excess
from kinematics.ik_near import (
    TRACK_DEG,
    free_roll_newton,
    hold_roll_newton,
    nearest_approach,
    nearest_pitch,
    track_pitch,
)
from kinematics.ik_numeric import Task, perpendiculars, seeds, solve_dls
from kinematics.ik_pitch import PitchRoots
from kinematics.ik_reach import Cloud, ReachBound
from kinematics.ik_roots import anderson, bracketed_root, brackets, golden_min

POSITION_TOL = 1e-7  # mm: a numerical solution counts when its position error is below this
DIRECTION_TOL = 1e-9  # approach direction error (unit vector) for the numerical solver
LIMIT_TOL = 1e-9  # degrees
# (c) joint 5 held (_pitch_held5): roots with the arm at most this far outside its limits
# (degrees) are starts for Newton, the HELD5_TRIES closest
HELD5_OUTSIDE_DEG, HELD5_TRIES = 20.0, 3
ROOT_LIMIT_TOL = 1e-6  # degrees: (c) a root this far past a limit is clipped onto it
DISTINCT_DEG = 1e-6
WRIST_ITER = 8  # a track not converged by then is finished numerically
SINGULAR_SIN5 = 0.35
PITCH_FINISH_STARTS = 2  # (c): numerical finishes tried after q_near's roll finds no root
PITCH_FINISH_ITER = 25
PITCH_FAR_STARTS = 3  # (c): last resort, starts from grid points with the arm clipped in
PITCH_GRID = 13
# (c): a sample this far outside the reach (1 - |cos elbow|) is not searched for a window
REACH_NEAR = 0.5
# a branch whose arm is this far (degrees) outside the limits at every joint-5 sample is
# skipped: between samples 15 degrees apart the arm joints move less than that
PITCH_SKIP_DEG = 30.0  # joint-5 samples per arm branch when bracketing the pitch roots
ILL_CONDITIONED = 1e-5  # |sin elbow| below which a closed-form solution is checked by FK
CHECK_SIN_ELBOW = 1e-3  # the same for the approach iteration (its rounding is amplified)
COARSE_DEG = 35.0  # first pass (q_near's wrist): tracks this far outside the limits are dropped
SURE_DEG = 12.0  # first-pass estimates this close to the limits are run first
PRUNE_DEG = 10.0  # after PRUNE_AT + 1 iterations
PRUNE_AT = 2
SEARCH_MIN_STEP = 0.02  # degrees: the position-only wrist search stops below this step
CONVERGED_RAD = 1e-10  # wrist iteration step (rad) that counts as converged
NEAREST_STARTS = 3  # cloud points whose joints start the nearest-reachable search
CLOUD_STARTS = 3  # ... and the numerical fall-backs (before the fixed spread of seeds)
SEED_GATE_MM = 25.0  # the fixed seeds run only for targets this close to a cloud point
STALL_GAIN = 1e-4  # least squares from cloud points stops when a step gains less than this
# (c): roll offsets tried around the candidate rolls without a root (q_near's first), the
# nearest offsets of all of them first: at the top of the reach the rolls with a root can be
# an interval 1.5 degrees wide between the grid's rolls
ROLL_STEPS = tuple(0.9375 * i for i in range(1, 9))
ROLL_REFINED = 8
TRACK_ITER = 12
ACCEPT_RAD = 2e-9  # |G(x) - x| below which the wrist G(x) is taken with the arm solved for x


@dataclass(frozen=True)
class IKResult:
    reachable: bool
    solutions: list[np.ndarray] = field(default_factory=list)
    nearest_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    message: str = ""


TAU = 2.0 * math.pi


class IKSolver:
    """Built once per RobotModel (cached on it)."""

    def __init__(self, robot):
        self.chain = robot.chain
        self.compiled = robot.compiled
        self.limits = tuple((j.min_deg, j.max_deg) for j in robot.joints)
        self.lo = [lo for lo, _ in self.limits]
        self.hi = [hi for _, hi in self.limits]
        self.home = tuple(robot.home)
        self.geo = g = ArmGeometry.from_chain(robot.chain, self.limits)
        self.sweep = None if g is None else ApproachSweep.from_chain(robot.chain)
        self.pitch_roots = PitchRoots.from_geometry(g, self.limits)
        # the same search with joint 5 held and the roll the unknown (see _pitch_held5)
        self.pitch_roots5 = PitchRoots.from_geometry(g, self.limits, swapped=True)
        self.reach = None if g is None else ReachBound(g)
        if g is not None:
            self._map = g.approach_map_fast if g.simple_wrist else g.approach_map
        # per joint: theta offset, theta per degree, limits' centre, limits (for conversions)
        self._conv = tuple(
            (lk.offset, lk.scale, 0.5 * (lo + hi), lo, hi)
            for lk, (lo, hi) in zip(robot.chain.links, self.limits, strict=True)
        )
        self._conv_arm = self._conv[:3]
        self._conv_wrist = self._conv[3:]
        # the arm's limits widened far enough that the closed form returns every branch
        self._wide = tuple((lo - 180.0, hi + 180.0) for lo, hi in self.limits)
        # (c): joint-5 samples, the same for every call (none taken from q_near)
        self._pitch_grid = np.linspace(*self.limits[4], PITCH_GRID).tolist()
        # the geometric starts of the nearest mode in C (kinematics.native), or None
        n = self.compiled.native
        self.native_geo = None if n is None else n.geometry(g, self._wide)
        for pr in (self.pitch_roots, self.pitch_roots5):
            if n is not None and pr is not None:
                packed = pr.pack()
                pr.native = n.pitch_roots(packed)
                pr.native_candidate = n.pitch_candidate(packed)
        self._may_reach = None if n is None or self.reach is None else n.may_reach(self.reach)

    # ------------------------------------------------------------------ public

    def solutions(
        self,
        position,
        *,
        pitch=None,
        approach=None,
        q_near=None,
        complete: bool = False,
        track: bool = False,
        nearest: bool = False,
    ) -> list[np.ndarray]:
        """``nearest``: the nearest-solution mode (kinematics.ik_near's docstring): at most
        one solution, the one Newton reaches from q_near (for (c) roll held first), else the
        nearest of the complete search; for (b) and (c) only (position alone is closed form).
        ``complete``: for (b) (and a pitch of +-90), also every solution of the
        one-angle sweep (kinematics.ik_approach): milliseconds instead of microseconds.
        ``track``: for (c), first the nearest mode's Newton from q_near with its roll held
        (kinematics.ik_near.track_pitch): when that converges within TRACK_DEG of q_near,
        that one solution alone (a jog or line step: tens of microseconds instead of the
        full root search); otherwise every solution as without it."""
        P, qn = self._inputs(position, q_near)
        if pitch is not None and approach is not None:
            raise ValueError("give either pitch or approach, not both")
        refuse = not self.may_reach(P)
        if approach is not None:
            a = approach.tolist() if type(approach) is np.ndarray else [*map(float, approach)]
            n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) if len(a) == 3 else 0.0
            if not n > 1e-12 or not math.isfinite(n):
                raise ValueError(f"approach must be a non-zero finite 3-vector (got {approach})")
            a = [a[0] / n, a[1] / n, a[2] / n]
            if nearest:
                q = None if refuse else nearest_approach(self, P, a, qn)
                return [] if q is None else [np.array(q)]
            found = [] if refuse else self._approach(P, a, qn, complete)
        elif pitch is not None:
            e = float(pitch)
            if not -90.0 <= e <= 90.0:
                raise ValueError(f"pitch must be within -90..90 degrees (got {pitch})")
            sin_e = math.sin(math.radians(e))
            if nearest:
                q = None if refuse else nearest_pitch(self, P, sin_e, qn)
                return [] if q is None else [np.array(q)]
            q = None if refuse or not track else track_pitch(self, P, sin_e, qn)
            if q is not None:
                return [np.array(q)]
            found = [] if refuse else self._pitch(P, sin_e, qn, complete)
        else:
            found = [] if refuse else self._position(P, qn)
        return _ordered(found, qn)

    def may_reach(self, P) -> bool:
        """False when the position is certainly out of reach (kinematics.ik_reach: a few
        microseconds); True when it has to be solved to tell."""
        if self._may_reach is not None:  # the same test in C
            return self._may_reach(*P)
        return self.reach is None or self.reach.may_reach(*self.geo.to_base(*P))

    @cached_property
    def cloud(self) -> Cloud:
        return Cloud(self.compiled, self.lo, self.hi)

    def solve(self, position, *, pitch=None, approach=None, q_near=None):
        sols = self.solutions(position, pitch=pitch, approach=approach, q_near=q_near)
        P, qn = self._inputs(position, q_near)
        if sols:
            n = len(sols)
            return IKResult(True, sols, np.array(P), f"{n} solution{'s' * (n != 1)}")
        near = self.nearest_reachable(P, qn)
        gap = math.dist(near, P)
        where = "({:.1f}, {:.1f}, {:.1f}) mm".format(*P)
        if gap <= 1e-4:
            what = "approach direction" if approach is not None else "pitch"
            msg = (
                f"position {where} is reachable, but not with the requested {what} "
                "inside the joint limits"
            )
        else:
            msg = (
                f"target {where} is out of reach within the joint limits; nearest reachable "
                "point ({:.1f}, {:.1f}, {:.1f}) mm is {:.1f} mm away".format(*near, gap)
            )
        return IKResult(False, [], np.array(near), msg)

    def nearest_reachable(self, P, qn) -> list[float]:
        """The reachable TCP position nearest to P: least squares from the joints of the
        cloud points nearest to P (and q_near), the best end."""
        task = Task(tuple(P))
        best_t, best = None, math.inf
        for s in [*self.cloud.nearest(P, NEAREST_STARTS), list(qn)]:
            _q, err, t = solve_dls(
                self.chain, task, s, self.lo, self.hi, max_iter=40, min_gain=STALL_GAIN
            )
            if err < best:
                best_t, best = t, err
        return list(best_t[9:12])

    # ------------------------------------------------------------------ helpers

    def _inputs(self, position, q_near):
        P = position.tolist() if type(position) is np.ndarray else list(position)
        isfinite = math.isfinite
        if len(P) != 3 or not (isfinite(P[0]) and isfinite(P[1]) and isfinite(P[2])):
            raise ValueError(f"position must be 3 finite numbers (got {position})")
        P = [float(P[0]), float(P[1]), float(P[2])]
        if q_near is None:
            qn = self.home
        else:
            qn = tuple(q_near.tolist() if type(q_near) is np.ndarray else map(float, q_near))
        if len(qn) != len(self.limits):
            raise ValueError(f"q_near must have {len(self.limits)} angles")
        return P, qn

    def _arm_q(self, th) -> tuple[float, float, float] | None:
        """Joint 1-3 degrees from DH thetas, or None when outside the limits."""
        return self._joints_in(th[:3])

    def _in(self, i: int, q: float) -> bool:
        lo, hi = self.limits[i]
        return lo - LIMIT_TOL <= q <= hi + LIMIT_TOL

    def _wrist_grid(self, qn) -> list[tuple[float, float]]:
        """Wrist settings to try, nearest to q_near's first: a 5 x 5 grid over the limits plus
        q_near's and home's values of each wrist joint."""
        axes = []
        for i in (3, 4):
            lo, hi = self.limits[i]
            extra = [self._clip(i, qn[i]), self._clip(i, self.home[i])]
            axes.append(sorted({*np.linspace(lo, hi, 5).tolist(), *extra}))
        pts = [(a, b) for a in axes[0] for b in axes[1]]
        pts.sort(key=lambda w: (w[0] - qn[3]) ** 2 + (w[1] - qn[4]) ** 2)
        return pts

    # ------------------------------------------------------------------ (a) position

    def _position(self, P, qn) -> list[tuple]:
        g = self.geo
        if g is None:
            return self._numeric(Task(tuple(P)), qn)
        X, Y, Z = g.to_base(*P)
        q4, q5 = qn[3], qn[4]
        if self._in(3, q4) and self._in(4, q5):
            found = self._position_wrist(P, X, Y, Z, q4, q5)
            if found:
                return found
        grid = self._wrist_grid(qn)
        for q4, q5 in grid:
            found = self._position_wrist(P, X, Y, Z, q4, q5)
            if found:
                return found
        starts = sorted((self._position_excess(X, Y, Z, q4, q5), q4, q5) for q4, q5 in grid)
        found = self._position_search(P, (X, Y, Z), [s for s in starts[:3] if s[0] < math.inf])
        if found:
            return found
        # seeded from home's arm, not q_near's: the result depends on q_near's wrist only
        found = self._numeric(Task(tuple(P)), self._held(qn, (3, 4)), first=True)
        if found:  # every arm branch for the wrist found
            found += self._position_wrist(P, X, Y, Z, found[0][3], found[0][4])
        return found

    def _held(self, qn, keep) -> tuple:
        """home with q_near's values at the joints ``keep`` (those the task holds): what the
        searches start from, so that the solutions found depend on those joints only."""
        return tuple(qn[i] if i in keep else h for i, h in enumerate(self.home))

    def _position_excess(self, X, Y, Z, q4, q5) -> float:
        """How far (degrees, worst joint) the best arm solution for wrist (q4, q5) lies outside
        the limits: 0 inside, inf when the arm cannot reach the point at all."""
        g = self.geo
        (l1, h1), (l2, h2), (l3, h3) = self.limits[:3]
        best = math.inf
        for q1, q2, q3, _s in g.arm_all_q(X, Y, Z, g.tcp3(q4, q5), self._wide):
            e = max(l1 - q1, q1 - h1, l2 - q2, q2 - h2, l3 - q3, q3 - h3)
            if e < best:
                best = e
        return max(best, 0.0)

    def _position_search(self, P, XYZ, starts) -> list[tuple]:
        """Pattern search over the wrist box from the given (excess, q4, q5) starts for a
        wrist whose arm solution is inside the limits: each try is one closed-form solve, so
        this costs well under a millisecond where damped least squares from many seeds cost
        tens (the targets land here when q_near's wrist and the grid miss a narrow region)."""
        (lo4, hi4), (lo5, hi5) = self.limits[3], self.limits[4]
        for e, q4, q5 in starts:
            s4, s5 = (hi4 - lo4) / 8.0, (hi5 - lo5) / 8.0
            while s4 > SEARCH_MIN_STEP or s5 > SEARCH_MIN_STEP:
                for d4, d5 in _MOVES:
                    c4 = min(hi4, max(lo4, q4 + d4 * s4))
                    c5 = min(hi5, max(lo5, q5 + d5 * s5))
                    ec = self._position_excess(*XYZ, c4, c5)
                    if ec <= 0.0:
                        found = self._position_wrist(P, *XYZ, c4, c5)
                        if found:
                            return found
                    if ec < e:
                        e, q4, q5 = ec, c4, c5
                        break
                else:
                    s4, s5 = 0.5 * s4, 0.5 * s5
        return []

    def _position_wrist(self, P, X, Y, Z, q4, q5) -> list[tuple]:
        g = self.geo
        found = []
        for q1, q2, q3, sin_elbow in g.arm_all_q(X, Y, Z, g.tcp3(q4, q5), self.limits):
            q = (q1, q2, q3, q4, q5)
            if sin_elbow < ILL_CONDITIONED:
                q = self._accept(Task(tuple(P)), q)
            if q is not None:
                found.append(q)
        return found

    def _accept(self, task: Task, q, hold=None) -> tuple | None:
        """q if it meets the task's tolerances, else q polished numerically (or None), joint
        ``hold`` kept at q's value."""
        if task.satisfied(self.compiled.frame(*q), POSITION_TOL, DIRECTION_TOL):
            return tuple(q)
        return self._polish(task, q, max_iter=20, hold=hold)

    # ------------------------------------------------------------------ (b) approach

    def _approach(self, P, a, qn, complete: bool = False) -> list[tuple]:
        found = self._approach_fast(P, a, qn)
        if complete and self.sweep is not None:
            found = found + self._approach_sweep(P, a)
        return found

    def _approach_sweep(self, P, a) -> list[tuple]:
        """Every solution of the one-angle sweep inside the limits, checked by FK."""
        g, task = self.geo, Task(tuple(P), approach=tuple(a))
        found = []
        for th in self.sweep.solutions(g.to_base(*P), g.dir_to_base(*a)):
            q = self._joints_in(th)
            q = None if q is None else self._accept(task, q)
            if q is not None:
                found.append(q)
        return found

    def _approach_fast(self, P, a, qn) -> list[tuple]:
        g = self.geo
        task = Task(tuple(P), approach=tuple(a))
        if g is None or g.tool_length is None:
            return self._numeric(task, qn)
        L = g.tool_length
        target = g.to_base(P[0] - L * a[0], P[1] - L * a[1], P[2] - L * a[2])
        ab = g.dir_to_base(*a)
        found, starts = self._approach_tracks(task, target, ab, qn[3], qn[4])
        if found:
            return found
        # other starting wrists (the iteration from q_near's may end in a region it cannot
        # leave, near the wrist singularity), then stalled tracks finished numerically
        for s in starts[:2]:
            q = self._polish(task, s, max_iter=10)
            if q is not None:
                return [q]
        for q4, q5 in self._wrist_grid(qn)[1::4]:
            found, more = self._approach_tracks(task, target, ab, q4, q5)
            if found:
                return found
            starts += more
        for s in starts[:6]:
            q = self._polish(task, s, max_iter=40)
            if q is not None:
                return [q]
        return self._numeric(task, qn)

    def _approach_tracks(self, task, target, ab, q4, q5):
        """All tracks started from wrist (q4, q5): (solutions, stalled tracks' last joints).
        A first cheap pass drops the tracks that cannot end inside the limits; those whose
        first estimate is well inside run first, the doubtful ones only if they find nothing."""
        g = self.geo
        th4g, th5g = g.theta(3, q4), g.theta(4, q5)
        sure, doubtful = [], []
        base_ok = [True, True]  # per shoulder side: branches 0/2 and 1/3 share theta1
        for arm_branch in (0, 1, 2, 3):
            if not base_ok[arm_branch & 1]:
                continue
            th, wrs = g.approach_map_both(*target, ab, arm_branch, th4g, th5g)
            excess = self._excess(th, self._conv_arm)
            if excess > COARSE_DEG:
                base_ok[arm_branch & 1] = self._excess(th, self._conv[:1]) <= COARSE_DEG
                continue
            arm_sure = excess <= SURE_DEG
            for wrist_branch, wr in enumerate(wrs):
                excess = COARSE_DEG + 1.0 if wr is None else self._wrist_excess(wr)
                if excess > COARSE_DEG:
                    continue
                track = ((target, ab, arm_branch, wrist_branch, task), wr)
                if arm_sure and excess <= SURE_DEG:
                    sure.append(track)
                else:
                    doubtful.append(track)
        found, starts = [], []
        for tracks in (sure, doubtful):
            for track, wr in tracks:
                q, last = self._approach_track(track, wr, (th4g, th5g))
                if q is not None:
                    found.append(q)
                elif last is not None:
                    starts.append(last)
            if found:
                break
        return found, starts

    def _approach_map(self, track, x):
        """One pass (ArmGeometry.approach_map) as the fixed-point map G: returns
        (G(x) - x, G(x), arm thetas) or None."""
        target, ab, arm_branch, wrist_branch, _task = track
        th, wr = self._map(*target, ab, arm_branch, wrist_branch, x[0], x[1])
        if wr is None:
            return None
        d0 = (wr[0] - x[0] + math.pi) % TAU - math.pi
        d1 = (wr[1] - x[1] + math.pi) % TAU - math.pi
        return (d0, d1), (x[0] + d0, x[1] + d1), th

    def _approach_track(self, track, x, x0=None):
        """Fixed point x = G(x) of ``_approach_map``, accelerated (Anderson with two
        differences: in two unknowns a secant method); where that stalls (near the wrist
        singularity G bends sharply) Newton with a finite-difference Jacobian takes over.
        Returns (solution or None, last joints or None): the last joints of a track that still
        did not converge, to be finished numerically. x0: the point whose image x is (the
        first pass's wrist), which seeds the secant history."""
        target, ab, arm_branch, wrist_branch, _task = track
        X, Y, Z = target
        step, pi = self._map, math.pi
        x4, x5 = x
        prev = old = None  # the secant history: (f0, f1, g0, g1) of the last two points
        if x0 is not None:
            x4 = x0[0] + (x4 - x0[0] + pi) % TAU - pi
            x5 = x0[1] + (x5 - x0[1] + pi) % TAU - pi
            prev = (x4 - x0[0], x5 - x0[1], x4, x5)
        for it in range(WRIST_ITER):
            th, wr = step(X, Y, Z, ab, arm_branch, wrist_branch, x4, x5)
            if wr is None:
                return None, None
            d0 = (wr[0] - x4 + pi) % TAU - pi
            d1 = (wr[1] - x5 + pi) % TAU - pi
            if -ACCEPT_RAD < d0 < ACCEPT_RAD and -ACCEPT_RAD < d1 < ACCEPT_RAD:
                # the arm for wrist x with the wrist G(x): the approach is exact and the wrist
                # centre moved by at most ~20 mm/rad * |G(x) - x| (a few 1e-8 mm)
                return self._approach_result(track, (x4 + d0, x5 + d1), th)
            if it == PRUNE_AT and (
                self._excess(th, self._conv_arm) > PRUNE_DEG
                or self._wrist_excess((x4, x5)) > PRUNE_DEG
            ):
                return None, None
            new = (d0, d1, x4 + d0, x5 + d1)
            x4, x5 = anderson(new, prev, old)
            old, prev = prev, new
        x = (x4, x5)
        x, th = self._approach_newton(track, x)
        if th is not None:
            # the approach error also vanishes with the tool reversed: checked by FK
            return self._approach_result(track, x, th, verify=True)
        g = self.geo
        m = self._approach_map(track, x)
        if m is None:
            return None, None
        th = m[2]
        return None, [g.q_from_theta(i, th[i]) for i in range(3)] + [
            g.q_from_theta(3, x[0]),
            g.q_from_theta(4, x[1]),
        ]

    def _approach_error(self, track, x, basis):
        """Wrist thetas x -> arm solved for the wrist centre (position exact) -> the tool's
        approach error in frame 3 along the two fixed unit vectors ``basis``, and the arm.
        Unlike G(x) - x this stays well conditioned at the wrist singularity."""
        g = self.geo
        target, ab, arm_branch, _wb, _task = track
        q4 = (x[0] - g.offset[3]) / g.scale[3]
        q5 = (x[1] - g.offset[4]) / g.scale[4]
        th = g.arm(*target, g.o5_3(q4, q5), arm_branch, True)
        want = g.dir_to_frame3(ab, th[0], th[1] + th[2])
        have = g.approach3(x[0], x[1])
        d = (have[0] - want[0], have[1] - want[1], have[2] - want[2])
        e1, e2 = basis
        return (
            d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2],
            d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2],
        ), th

    def _approach_newton(self, track, x, max_iter: int = 8, h: float = 1e-7):
        """Damped Newton (finite-difference Jacobian) on the approach error over the wrist
        thetas: (x, arm thetas) when converged, else (x, None)."""
        g = self.geo
        target, ab, arm_branch, _wb, _task = track
        th = g.arm(
            *target, g.o5_3(g.q_from_theta(3, x[0]), g.q_from_theta(4, x[1])), arm_branch, True
        )
        basis = perpendiculars(g.dir_to_frame3(ab, th[0], th[1] + th[2]))
        f, th = self._approach_error(track, x, basis)
        for _ in range(max_iter):
            norm = max(abs(f[0]), abs(f[1]))
            if norm < CONVERGED_RAD:
                return x, th
            f1, _ = self._approach_error(track, (x[0] + h, x[1]), basis)
            f2, _ = self._approach_error(track, (x[0], x[1] + h), basis)
            a, c = (f1[0] - f[0]) / h, (f1[1] - f[1]) / h
            b, d = (f2[0] - f[0]) / h, (f2[1] - f[1]) / h
            det = a * d - b * c
            if det == 0.0:
                return x, None
            dx = ((-d * f[0] + b * f[1]) / det, (c * f[0] - a * f[1]) / det)
            t = 1.0
            while t > 0.05:
                xn = (x[0] + t * dx[0], x[1] + t * dx[1])
                fn, thn = self._approach_error(track, xn, basis)
                if max(abs(fn[0]), abs(fn[1])) < norm:
                    x, f, th = xn, fn, thn
                    break
                t *= 0.5
            else:
                return x, None
        return (x, th) if max(abs(f[0]), abs(f[1])) < CONVERGED_RAD else (x, None)

    def _approach_result(self, track, x, th, verify: bool = False):
        """(solution, None) of a converged track; a fixed point on the clamped (stretched)
        arm is no solution but a good start for the numerical finish: (None, joints)."""
        q = self._approach_solution(track, x, th, verify)
        if q is None and th[3] < CHECK_SIN_ELBOW:
            g = self.geo
            return None, [g.q_from_theta(i, th[i]) for i in range(3)] + [
                g.q_from_theta(3, x[0]),
                g.q_from_theta(4, x[1]),
            ]
        return q, None

    def _approach_solution(self, track, x, th, verify: bool = False):
        """Joint angles of a converged track, or None outside the limits; checked by FK
        (and polished) when ill-conditioned or ``verify``."""
        g = self.geo
        target, _ab, arm_branch, _wb, task = track
        ill = th[3] < CHECK_SIN_ELBOW
        if ill:  # clamped or nearly stretched: solve again, unclamped
            q4, q5 = g.q_from_theta(3, x[0]), g.q_from_theta(4, x[1])
            th = g.arm(*target, g.o5_3(q4, q5), arm_branch)
            if th is None:
                return None
        q = self._joints_in((th[0], th[1], th[2], x[0], x[1]))
        return self._accept(task, q) if (ill or verify) and q is not None else q

    def _joints_in(self, ths, tol: float = LIMIT_TOL) -> tuple | None:
        """Joint degrees (clipped onto the limits) from the first len(ths) DH thetas, or None
        when one is more than ``tol`` outside its limits: ``_arm_q`` for all joints in one
        loop."""
        out = []
        for i, (off, k, c, lo, hi) in enumerate(self._conv[: len(ths)]):
            q = (ths[i] - off) / k
            q = c + (q - c + 180.0) % 360.0 - 180.0
            if q < lo - tol or q > hi + tol:
                return None
            out.append(hi if q > hi else lo if q < lo else q)
        return tuple(out)

    _excess = staticmethod(limit_excess)

    def _wrist_excess(self, wr) -> float:
        """The same for joints 4, 5. Near the wrist singularity (sin theta5 small) theta4 is
        not yet meaningful and is not checked."""
        if abs(math.sin(wr[1])) > SINGULAR_SIN5:
            return self._excess(wr, self._conv_wrist)
        return self._excess((wr[1],), self._conv_wrist[1:])

    def _clip(self, i: int, q: float) -> float:
        lo, hi = self.limits[i]
        return min(hi, max(lo, q))

    # ------------------------------------------------------------------ (c) pitch

    def _pitch(
        self, P, up_component, qn, complete: bool = False, own_done: bool = False
    ) -> list[tuple]:
        """``own_done``: the caller found no root at q_near's roll already (the nearest
        mode): that search is not repeated."""
        if self.pitch_roots is None:
            return self._pitch_sampled(P, up_component, qn, complete)
        found, rest = self._pitch_grids(P, up_component, qn, complete, own_done)
        return found or self._pitch_rest(rest)

    def _pitch_grids(self, P, up_component, qn, complete: bool = False, own_done: bool = False):
        """The fast part of _pitch: q_near's roll, a grid of rolls, a grid of joint-5 angles
        held. (solutions, None), or ([], what _pitch_rest needs to go on)."""
        pr = self.pitch_roots
        task = Task(tuple(P), up_component=up_component)
        if self._in(3, qn[3]) and not own_done:
            found = self._pitch_roll(task, up_component, qn[3])
            if found:
                return found, None
            # a root the sampled curves miss (f touching zero between samples: the pitch at
            # its extreme for this roll, a joint on its limit): Newton from q_near, roll held
            if self.within(qn):
                q = hold_roll_newton(self, P, up_component, qn)
                if q is not None:
                    return [tuple(q)], None
        vertical = abs(up_component) > 1.0 - 1e-12
        if vertical:
            # (nearly) straight up or down: the approach task (its roll is not held), after
            # the curves at q_near's roll (within 1e-5 degrees of 90 they still have roots,
            # which keep the roll) and before their other rolls (at the top of the reach the
            # approach straight up can miss what 1e-5 degrees off it reaches)
            found = self._pitch_sampled(P, up_component, qn, complete)
            if found:
                return found, None
        # no root with q_near's roll: the rolls of a fixed grid, nearest to q_near's first;
        # the first whose samples show a root near the limits is solved
        X, Y, Z = self.geo.to_base(*P)
        k = up_component / (pr.sg * pr.up)
        near: list = []
        tried = qn[3] if self._in(3, qn[3]) else None
        missed = [tried] if tried is not None else []
        for q4 in sorted(pr.rolls, key=lambda r: abs(r - qn[3])):
            if q4 != tried and pr.has_candidate(X, Y, Z, k, q4, near):
                found = self._pitch_roll(task, up_component, q4)
                if found:
                    return found, None
                missed.append(q4)
        found = [] if vertical else self._pitch_held5(task, up_component, qn)
        if found:
            return found, None
        # the in-limit samples closest to a root, as joints: starts for Newton here and for
        # the least squares of _pitch_rest
        near.sort(key=lambda e: e[0])
        g = self.geo
        starts = [
            [*(g.q_from_theta(i, s[i]) for i in range(3)), s[3], s[4]]
            for _e, s in near[: PITCH_FINISH_STARTS + 1]
        ]
        if not vertical:
            # Newton, every joint free (in C: a tenth of the least squares finish)
            for q0 in starts:
                q = free_roll_newton(self, P, up_component, q0)
                if q is not None:
                    return self._pitch_all(task, up_component, q), None
        return [], (task, up_component, qn, complete, starts, missed, vertical)

    def _pitch_held5(self, task: Task, sin_e, qn) -> list[tuple]:
        """Solutions with joint 5 held at the angles of a grid, the roll the unknown
        (PitchRoots swapped): where the rolls with a solution form a band narrower than the
        roll grid's spacing, joint 5 near a limit, joint 5 changes along the solutions about
        ten times faster than the roll, so the band spans several degrees of joint 5. The
        angles nearest a limit of joint 5 first (where such bands lie); each is solved
        outright (a pair of roots at a fold, the usual case there, shows no candidate)."""
        pr = self.pitch_roots5
        if pr is None:
            return []
        X, Y, Z = self.geo.to_base(*task.position)
        k = sin_e / (pr.sg * pr.up)
        (lo4, hi4), (lo5, hi5) = self.limits[3:5]
        found, outside = [], []
        for q5 in sorted(pr.rolls, key=lambda v: (min(v - lo5, hi5 - v), abs(v - qn[4]))):
            for th1, th2, th3, q4 in pr.roots(X, Y, Z, k, q5):
                q = self._joints_in((th1, th2, th3), HELD5_OUTSIDE_DEG)
                if q is None:
                    continue
                excess = max(self._excess((th1, th2, th3), self._conv_arm), lo4 - q4, q4 - hi4)
                if excess > ROOT_LIMIT_TOL:
                    outside.append((excess, (*q, self._clip(3, q4), q5)))
                    continue
                q = self._accept(task, (*q, self._clip(3, q4), q5), hold=4)
                if q is not None:
                    found.append(q)
            if found:
                return found
        # a band narrow in joint 5 too (between two of its angles; seen with joints 1 and 3
        # near their limits): Newton, roll free, from the roots that came closest to the
        # limits, clipped into them
        outside.sort(key=lambda e: e[0])
        for _e, q0 in outside[:HELD5_TRIES]:
            q = free_roll_newton(self, task.position, sin_e, q0)
            if q is not None:
                return self._pitch_all(task, sin_e, q)
        return []

    def _pitch_rest(self, rest) -> list[tuple]:
        """The slow part of _pitch, after _pitch_grids found nothing."""
        task, up_component, qn, complete, starts, missed, vertical = rest
        P = task.position
        # none on the grid (the rolls with a solution can be a narrow interval): least
        # squares, roll free, from the in-limit samples closest to a root
        for q0 in starts:
            q = self._polish(task, q0, max_iter=PITCH_FINISH_ITER)
            if q is not None:
                return self._pitch_all(task, up_component, q)
        # candidate rolls whose folds stay just above zero (near the top of the reach the
        # rolls with a root can be an interval 1.5 degrees wide): the rolls around them
        lo4, hi4 = self.limits[3]
        for h in ROLL_STEPS:
            for r in missed[:ROLL_REFINED]:
                for q4 in (r + h, r - h):
                    found = lo4 <= q4 <= hi4 and self._pitch_roll(task, up_component, q4)
                    if found:
                        return found
        return [] if vertical else self._pitch_sampled(P, up_component, qn, complete)

    def _pitch_track(self, P, sin_e, qn) -> tuple | None:
        """The solution continuing q_near: on the curve of kinematics.ik_pitch whose arm at
        q_near's joint 5 is nearest q_near's arm, the root of f by secant steps from q_near's
        joint 5, roll held; None unless it converges inside the limits within TRACK_DEG of
        q_near (every joint)."""
        pr, g = self.pitch_roots, self.geo
        if pr is None or abs(sin_e) > 1.0 - 1e-12 or not self.within(qn):
            return None
        X, Y, Z = g.to_base(*P)
        k = sin_e / (pr.sg * pr.up)
        q4, x0 = qn[3], qn[4]
        best, pick = math.inf, None
        qt = g.q_from_theta
        for ci, th1, th2, th3 in pr.at(X, Y, Z, k, q4, x0):
            d = max(abs(qt(0, th1) - qn[0]), abs(qt(1, th2) - qn[1]), abs(qt(2, th3) - qn[2]))
            if d < best:
                best, pick = d, ci
        if pick is None or best > TRACK_DEG:
            return None
        fc, jc = pr.curve(X, Y, Z, k, q4, pick // 2, pick % 2)
        lo5, hi5 = self.limits[4]
        f0, x1 = fc(x0), x0 + 1e-3
        f1 = fc(x1)
        for _ in range(TRACK_ITER):
            if f1 is None or f0 is None:
                return None
            if abs(f1) < 1e-11:
                break
            if f1 == f0:
                return None
            x0, f0, x1 = x1, f1, x1 - f1 * (x1 - x0) / (f1 - f0)
            if not lo5 - 1.0 <= x1 <= hi5 + 1.0:
                return None
            f1 = fc(x1)
        else:
            return None
        q = self._joints_in(jc(x1))
        if q is None or not self._in(4, x1):
            return None
        q = self._accept(Task(tuple(P), up_component=sin_e), (*q, q4, min(hi5, max(lo5, x1))), 3)
        if q is None or max(abs(a - b) for a, b in zip(q, qn, strict=True)) > TRACK_DEG:
            return None
        return q

    def within(self, q) -> bool:
        lims = self.limits
        return all(
            lo - LIMIT_TOL <= v <= hi + LIMIT_TOL for v, (lo, hi) in zip(q, lims, strict=True)
        )

    def _pitch_sampled(self, P, up_component, qn, complete: bool = False) -> list[tuple]:
        g = self.geo
        task = Task(tuple(P), up_component=up_component)
        if g is None:
            return self._numeric(task, qn)
        if abs(up_component) > 1.0 - 1e-12:  # straight up or down: the approach is known
            up = [0.0, 0.0, math.copysign(1.0, up_component)]
            return self._approach(P, up, qn, complete)
        q4s = [qn[3]] if self._in(3, qn[3]) else []
        q4s += [float(v) for v in np.linspace(*self.limits[3], 13)]
        near: list[tuple[float, list[float]]] = []
        far: list[tuple] = []  # grid points with the arm outside: (|error|, thetas, q4, q5)
        for k, q4 in enumerate(q4s):
            found = self._pitch_roll_sampled(task, up_component, q4, (near, far))
            if found:
                return found
            if k == 0:
                # no root for q_near's roll: usually a fold (the pitch is an extreme at this
                # position), which a short numerical finish from the closest samples resolves
                # far sooner than sweeping every roll
                near.sort(key=lambda e: e[0])
                for _e, s in near[:PITCH_FINISH_STARTS]:
                    q = self._polish(task, s, max_iter=PITCH_FINISH_ITER)
                    if q is not None:
                        return self._pitch_all(task, up_component, q, sampled=True)
        # a fold (the pitch is an extreme for this position) hides between grid points:
        # start the numerical solver from the grid points that came closest
        # a root on the limits' corners (joints 3 and 5 both at a limit, say) may have no
        # in-limit sample nearby: the arm clipped into its limits is a start there
        near.sort(key=lambda e: e[0])
        far.sort(key=lambda e: e[0] + self._excess(e[1], self._conv_arm))
        extra = [q for _, q in near[:4]] + [
            [*(self._clip(i, g.q_from_theta(i, th[i])) for i in range(3)), q4, q5]
            for _f, th, q4, q5 in far[:PITCH_FAR_STARTS]
        ]
        found = self._numeric(task, self._held(qn, (3,)), extra=extra, first=True)
        return self._pitch_all(task, up_component, found[0], sampled=True) if found else []

    def _pitch_all(self, task: Task, sin_e, q, sampled: bool = False) -> list[tuple]:
        """A solution found numerically and every other one with its roll."""
        if sampled or self.pitch_roots is None:
            return [q, *self._pitch_roll_sampled(task, sin_e, q[3], ([], []))]
        return [q, *self._pitch_roll(task, sin_e, q[3])]

    def _pitch_roll(self, task: Task, sin_e, q4) -> list[tuple]:
        """Solutions with joint 4 at q4: the roots of kinematics.ik_pitch's f on its four
        curves, inside the limits, checked by FK."""
        pr = self.pitch_roots
        X, Y, Z = self.geo.to_base(*task.position)
        k = sin_e / (pr.sg * pr.up)
        found = []
        for th1, th2, th3, q5 in pr.roots(X, Y, Z, k, q4):
            # a root on a limit can come out a few 1e-9 degrees past it: clipped, FK-checked
            q = self._joints_in((th1, th2, th3), ROOT_LIMIT_TOL)
            if q is not None:
                q = self._accept(task, (*q, q4, q5), hold=3)
            if q is not None:
                found.append(q)
        return found

    def _pitch_roll_sampled(self, task: Task, sin_e, q4, samples) -> list[tuple]:
        """Solutions with joint 4 at q4: roots of the pitch error over joint 5's range, per
        arm branch. Appends the grid points to ``samples`` = (near, far): (|error|, joints)
        of those with the arm inside the limits to near, (|error|, arm thetas, q4, q5) of the
        others to far (only the last resort converts them)."""
        near, far = samples
        g = self.geo
        X, Y, Z = g.to_base(*task.position)
        up = g.dir_to_base(0.0, 0.0, 1.0)
        th4 = g.theta(3, q4)
        found = []
        grid = self._pitch_grid
        wrist: dict[float, tuple] = {}  # q5 -> (TCP, approach) in frame 3: shared by branches

        def wrist_at(q5):
            out = wrist.get(q5)
            if out is None:
                out = wrist[q5] = (g.tcp3(q4, q5), g.approach3(th4, g.theta(4, q5)))
            return out

        windows: dict[int, list[float]] = {}  # per shoulder side: see _reach_windows
        for branch in range(4):

            def err(q5, branch=branch):
                w, a = wrist_at(q5)
                th = g.arm(X, Y, Z, w, branch)
                if th is None:
                    return None, None
                u = g.dir_to_frame3(up, th[0], th[1] + th[2])
                return a[0] * u[0] + a[1] * u[1] + a[2] * u[2] - sin_e, th

            side = branch & 1
            if side not in windows:
                windows[side] = self._reach_windows(X, Y, Z, wrist_at, side)
            xs = sorted([*grid, *windows[side]]) if windows[side] else grid
            vals = [err(x) for x in xs]
            ths = [th for _f, th in vals if th is not None]
            if min((self._excess(th, self._conv_arm) for th in ths), default=99.0) > PITCH_SKIP_DEG:
                continue  # the arm stays far outside its limits: no root here can be used
            for x, (f, th) in zip(xs, vals, strict=True):
                q = None if th is None else self._arm_q(th)
                if q is not None:
                    near.append((abs(f), [*q, q4, x]))
                elif th is not None:
                    far.append((abs(f), th, q4, x))
            fv = [f for f, _ in vals]
            for x0, f0, x1, f1 in brackets(lambda x: err(x)[0], xs, fv, DIRECTION_TOL):
                root = bracketed_root(lambda x: err(x)[0], x0, f0, x1, f1)
                th = None if root is None else err(root)[1]
                q = None if th is None else self._arm_q(th)
                if q is not None:
                    q = self._accept(task, (*q, q4, root), hold=3)
                if q is not None:
                    found.append(q)
        return found

    def _reach_windows(self, X, Y, Z, wrist_at, side: int) -> list[float]:
        """Joint-5 angles inside reachable windows narrower than the sample spacing (the arm,
        shoulder ``side``, near full stretch): at each sample that is out of reach but closer
        to it than its neighbours, golden section on the reach margin between them."""
        g, grid = self.geo, self._pitch_grid
        n = len(grid)
        margins = [g.reach_margin(X, Y, Z, wrist_at(x)[0], side) for x in grid]
        out = []
        for i, m in enumerate(margins):
            if not -REACH_NEAR <= m < 0.0:
                continue
            if (i > 0 and margins[i - 1] > m) or (i < n - 1 and margins[i + 1] > m):
                continue
            lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, n - 1)]
            x, v = golden_min(lambda x: -g.reach_margin(X, Y, Z, wrist_at(x)[0], side), lo, hi)
            if x is not None and v < 0.0:
                out.append(x)
        return out

    # ------------------------------------------------------------------ numerical

    def _numeric(self, task: Task, qn, extra=(), first: bool = False) -> list[tuple]:
        """Damped least squares from each start; with ``first`` only until one succeeds."""
        found = []
        cloud = self.cloud
        starts = [*extra, *cloud.nearest(task.position, CLOUD_STARTS)]
        for k, s in enumerate(starts):
            q = self._polish(task, s, stall=k >= len(extra))
            if q is not None:
                found.append(q)
                if first:
                    return found
        if found or cloud.distance(task.position) > SEED_GATE_MM:
            # no cloud point near: the cloud's starts have settled it (a reachable target
            # this far from all of them is not known to occur)
            return found
        for s in seeds(self.lo, self.hi, [qn], count=8):
            q = self._polish(task, s, stall=True)
            if q is not None:
                found.append(q)
                if first:
                    break
        return found

    def _polish(
        self, task: Task, q0, max_iter: int = 100, hold=None, stall: bool = False
    ) -> tuple | None:
        """Damped least squares from q0 (joint ``hold`` kept at q0's value); the solution if
        it meets the task's tolerances."""
        lo, hi = self.lo, self.hi
        if hold is not None:
            lo, hi = list(lo), list(hi)
            lo[hold] = hi[hold] = q0[hold]
        gain = STALL_GAIN if stall else 0.0
        q, _err, t = solve_dls(self.chain, task, q0, lo, hi, max_iter=max_iter, min_gain=gain)
        return tuple(q) if task.satisfied(t, POSITION_TOL, DIRECTION_TOL) else None


_MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _ordered(found, qn) -> list[np.ndarray]:
    """Distinct solutions, nearest to qn first (Euclidean distance in joint degrees)."""
    if len(found) == 1:
        return [np.array(found[0])]
    dist = math.dist
    found = sorted(found, key=lambda q: dist(q, qn))
    out: list[tuple] = []
    for q in found:
        for o in out:
            if not (
                abs(q[0] - o[0]) > DISTINCT_DEG or abs(q[1] - o[1]) > DISTINCT_DEG
                or abs(q[2] - o[2]) > DISTINCT_DEG or abs(q[3] - o[3]) > DISTINCT_DEG
                or abs(q[4] - o[4]) > DISTINCT_DEG
            ):  # fmt: skip
                break
        else:
            out.append(q)
    return [np.array(q) for q in out]
