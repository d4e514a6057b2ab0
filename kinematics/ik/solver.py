"""One IK: ``Solver.solutions`` / ``Solver.solve`` for position, position + pitch and
position + approach (kinematics.ik.arm has the closed forms).

Tasks (base frame, mm; angles in degrees):
  position only: the wrist (joints 4, 5) stays at ``q_near``'s; the arm in closed form.
  position + pitch (the approach's elevation, +90 pointing up): the roll (joint 4) stays at
      ``q_near``'s; closed form at a planar roll, else every root of the 1-D search in the
      wrist pitch.
  position + approach (the tool z axis): the alternating arm / wrist closed forms from
      q_near's wrist, one track per branch, finished by Newton (not guaranteed complete).
When the held joints give no solution inside the limits: a grid of wrists (position), the
planar roll, a grid of rolls and a roll search (pitch), a spread of wrists (approach), then
damped least squares from the nearest misses. A point the chain cannot stretch to is refused
by geometry first. Every returned solution is checked by FK on the real chain (a calibrated
chain: closed form on its ideal shape, then Newton on the real one) to POS_TOL, inside the
limits, outside the keep-out ``zones`` when given, distinct, nearest ``q_near`` first. A
chain not of this shape: damped least squares alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from kinematics.ik.arm import Arm, ideal_chain, q_of
from kinematics.ik.numeric import Task, dls

POS_TOL = 1e-6  # mm: a solution's FK position error at most this
LIMIT_TOL = 1e-9  # degrees
IDEAL_MARGIN_DEG = 5.0  # a non-ideal chain: the ideal shape's answer this far out is polished
DISTINCT_DEG = 1e-6
TRACK_MARGIN_DEG = 45.0  # approach tracks this far outside the arm's limits are dropped
ROLL_SEARCH = 8  # golden-section steps of the roll search
NEAR_DEG, NEAR_MM = 3.0, 25.0  # q_near continued: see _continued
REFINE_MARGIN_DEG = 10.0  # (pitch) a bracket's arm this far outside is not refined
APPROACH_MARGIN_DEG = 15.0  # a track's estimate this far outside the limits is dropped
GRID = 13  # per wrist joint: the fall-back wrists (position), the approach's second pass
ROLL_STRIDE = 8  # the first pass over the roll grid: every 8th (40 degrees apart here)
ROLL_GRID = 37  # the fall-back rolls (pitch): bands of rolls with a root can be 5 deg wide


@dataclass(frozen=True)
class IKResult:
    reachable: bool
    solutions: list[np.ndarray] = field(default_factory=list)
    nearest_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    message: str = ""


class Solver:
    """Built once per RobotModel (cached on it)."""

    def __init__(self, robot):
        chain = robot.chain
        self.chain = chain
        self.frame = robot.compiled.frame
        self.fj = robot.compiled.frame_jacobian
        self.lo = [j.min_deg for j in robot.joints]
        self.hi = [j.max_deg for j in robot.joints]
        self.home = tuple(float(v) for v in robot.home)
        self.n = len(chain.links)
        ideal = ideal_chain(chain)
        self.arm = None if ideal is None else Arm(ideal, keep=self._worth)
        self.exact = ideal == chain  # else every closed-form answer is polished on the real one
        self.links = chain.links if ideal is None else ideal.links
        self.centre = [0.5 * (lo + hi) for lo, hi in zip(self.lo, self.hi, strict=True)]
        self._free_lo, self._free_hi = [-1e9] * self.n, [1e9] * self.n
        if self.arm is not None:
            l4, l5 = self.links[3], self.links[4]
            t5 = sorted((l5.scale * self.lo[4] + l5.offset, l5.scale * self.hi[4] + l5.offset))
            self.t5_range = tuple(t5)
            conv = ((q_of(l4, t, self.centre[3]), k) for t, k in self.arm.planar)
            self.planar_q4 = [(q, k) for q, k in conv if self._in(3, q)]

    # ------------------------------------------------------------------ entry

    def solutions(self, position, *, pitch=None, approach=None, q_near=None, zones=None):
        """Every solution found (see the module docstring), nearest q_near first; empty when
        none. ``zones``: a kinematics.keepout.KeepOut; solutions putting a part in one are
        dropped."""
        return self._found(position, pitch, approach, q_near, zones)[0]

    def solve(self, position, *, pitch=None, approach=None, q_near=None, zones=None) -> IKResult:
        """The solutions, and when there are none the reachable point nearest the target and
        a message saying why (the zone, the joint limits, the pitch or approach)."""
        found, hit, P, qn, a = self._found(position, pitch, approach, q_near, zones)
        if found:
            n = len(found)
            return IKResult(True, found, np.array(P), f"{n} solution{'s' * (n != 1)}")
        where = "({:.1f}, {:.1f}, {:.1f}) mm".format(*P)
        if hit is not None:
            if hit.zone == "table":
                what = f"below the table (keep-out: no part below z = {zones.zones.table_z:g} mm)"
            else:
                what = f"in the keep-out box {hit.zone!r}"
            return IKResult(
                False, [], np.array(P),
                f"target {where} is unreachable: every solution puts the {hit.part} {what}",
            )  # fmt: skip
        near = self.nearest_reachable(P, qn)
        gap = math.dist(near, P)
        if gap <= 1e-4:
            what = "approach direction" if a is not None else "pitch"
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

    def _found(self, position, pitch, approach, q_near, zones):
        P, qn = self._inputs(position, q_near)
        task, a = self._task(P, pitch, approach)
        found = _ordered(self._solutions(task, qn) if self.may_reach(P) else [], qn)
        hit = None
        if zones is not None and found:
            clear = [q for q in found if not zones.hits(q)]
            if not clear:
                hit = zones.hits(found[0])[0]
            found = clear
        return found, hit, P, qn, a

    def may_reach(self, P) -> bool:
        """False when the position is certainly out of reach (geometry, no iteration)."""
        return self.arm is None or self.arm.may_reach(*self.arm.to_local(*P))

    def nearest_reachable(self, P, qn) -> list[float]:
        """The reachable TCP position nearest P: least squares on the position from q_near,
        home and the arm stretched towards P, the best end."""
        task = Task(tuple(P))
        toward = list(self.home)
        toward[0] = min(self.hi[0], max(self.lo[0], math.degrees(math.atan2(P[1], P[0]))))
        best, err = None, math.inf
        for s in (qn, self.home, toward):
            _q, f = dls(self.fj, task, s, self.lo, self.hi, max_iter=40, damping=1e-3)
            e = task.error(f)[0]
            if e < err:
                best, err = f, e
        return list(best[9:12])

    # ------------------------------------------------------------------ the tasks

    def _solutions(self, task: Task, qn) -> list[tuple]:
        if self.arm is None:
            return self._numeric(task, qn, ())
        X, Y, Z = self.arm.to_local(*task.position)
        th1 = self._th(0, qn[0])
        if task.approach is not None:
            return self._approach(task, qn, X, Y, Z, th1)
        if task.sin_pitch is not None:
            return self._pitch(task, qn, X, Y, Z, th1)
        return self._position(task, qn, X, Y, Z, th1)

    def _position(self, task, qn, X, Y, Z, th1) -> list[tuple]:
        q4, q5 = self._clip(3, qn[3]), self._clip(4, qn[4])
        # a non-ideal chain: also the nearest where the ideal misses (near the yaw axis)
        th = self.arm.position(X, Y, Z, self._th(3, q4), self._th(4, q5), th1, not self.exact)
        found = self._accept(th, task, (3, 4))
        if not self.exact:
            found = self._continued(task, [*qn[:3], q4, q5], found, (3, 4))
        if found:
            return found
        near = []  # (how far outside the limits, thetas) of the grid's closed forms
        for w4, w5 in self._grid2(q4, q5):
            th = self.arm.position(X, Y, Z, self._th(3, w4), self._th(4, w5), th1)
            found = self._accept(th, task, (3, 4))
            if found:
                return found
            near += [(self._excess(t), t) for t in th]
        return self._numeric(task, qn, (), self._starts(near))

    def _continued(self, task: Task, qn, found, hold) -> list[tuple]:
        """``found`` and, when none of it continues q_near (within NEAR_DEG) but q_near's TCP
        is close (NEAR_MM) or nothing was found, what Newton reaches from q_near with ``hold``
        kept: a root the closed form steps over (a fold, near the yaw axis, a limit; the
        ideal shape of a calibrated chain missing the real one's)."""
        if any(max(abs(a - b) for a, b in zip(q, qn, strict=True)) < NEAR_DEG for q in found):
            return found
        if found and math.dist(self.frame(*qn)[9:12], task.position) >= NEAR_MM:
            return found
        q, f = dls(self.fj, task, qn, self.lo, self.hi, hold=hold, max_iter=10)
        return [*found, tuple(q)] if task.met(f, POS_TOL) else found

    def _excess(self, th) -> float:
        """How far (degrees, worst joint) the thetas lie outside the limits."""
        worst = 0.0
        for i, t in enumerate(th):
            q = q_of(self.links[i], t, self.centre[i])
            worst = max(worst, self.lo[i] - q, q - self.hi[i])
        return worst

    def _pitch(self, task, qn, X, Y, Z, th1) -> list[tuple]:
        q4 = self._clip(3, qn[3])
        found, best = self._pitch_roll(task, X, Y, Z, th1, q4)
        found = self._continued(task, [*qn[:3], q4, qn[4]], found, (3,))
        if found:
            return found
        tried, near = {q4}, [best]
        for r in self._rolls(q4):
            if r in tried:
                continue
            tried.add(r)
            found, b = self._pitch_roll(task, X, Y, Z, th1, r)
            if found:
                return found
            near.append(b)
        return self._roll_search(task, X, Y, Z, th1, near) or self._numeric(task, qn, ())

    def _pitch_roll(self, task, X, Y, Z, th1, r):
        """The solutions with the roll at r, and (how far the best root is outside the
        limits, r, its thetas) for the searches after."""
        planar = next((k for q, k in self.planar_q4 if abs(q - r) < 1e-12), None)
        th4 = self._th(3, r)
        se = task.sin_pitch
        if planar is not None:
            th = self.arm.pitch_planar(X, Y, Z, se, th4, planar, th1)
        else:
            th = self.arm.pitch_held(X, Y, Z, se, th4, self.t5_range, th1)
        found = self._accept(th, task, (3,))
        best = min(((self._excess(t), r, t) for t in th), default=(math.inf, r, None))
        return found, best

    def _roll_search(self, task, X, Y, Z, th1, near) -> list[tuple]:
        """Where the rolls with a solution are a band between the grid's: golden-section
        search over the roll for the root least outside the limits, from the grid's best."""
        near = sorted((b for b in near if b[0] < math.inf), key=lambda b: b[0])
        step = (self.hi[3] - self.lo[3]) / (ROLL_GRID - 1)
        for _e, r, _t in near[:2]:
            a, c = max(self.lo[3], r - step), min(self.hi[3], r + step)
            g = 0.5 * (math.sqrt(5.0) - 1.0)
            for _ in range(ROLL_SEARCH):
                x1, x2 = c - g * (c - a), a + g * (c - a)
                f1, b1 = self._pitch_roll(task, X, Y, Z, th1, x1)
                if f1:
                    return f1
                f2, b2 = self._pitch_roll(task, X, Y, Z, th1, x2)
                if f2:
                    return f2
                if b1[0] < b2[0]:
                    c = x2
                else:
                    a = x1
        starts = self._starts([(e, t) for e, _r, t in near if t is not None])
        return self._numeric(task, (), (), starts) if starts else []

    def _starts(self, near, n: int = 4) -> list[list[float]]:
        """The n closed-form answers least outside the limits, clipped into them."""
        near.sort(key=lambda e: e[0])
        return [[self._clip(i, q_of(self.links[i], v, self.centre[i])) for i, v in enumerate(t)]
                for _e, t in near[:n]]  # fmt: skip

    def _approach(self, task, qn, X, Y, Z, th1) -> list[tuple]:
        a = self.arm.dir_local(*task.approach)
        found = self._approach_from(
            task, a, X, Y, Z, [(self._th(3, qn[3]), self._th(4, qn[4]))], th1
        )
        if not found:  # a second pass from a spread of wrists
            grid = [(self._th(3, r), self._th(4, p)) for r in self._grid1(3, qn[3])[::3]
                    for p in self._grid1(4, qn[4])[::4]]  # fmt: skip
            found = self._approach_from(task, a, X, Y, Z, grid, th1)
        return found or self._numeric(task, qn, ())

    def _approach_from(self, task, a, X, Y, Z, wrists, th1) -> list[tuple]:
        found, seen = [], []
        for t in self.arm.approach(X, Y, Z, a, wrists, th1, keep=self._near_limits):
            q = [q_of(self.links[i], v, self.centre[i]) for i, v in enumerate(t)]
            if self._excess(t) > APPROACH_MARGIN_DEG or any(
                max(abs(x - y) for x, y in zip(q, o, strict=True)) < 1.0 for o in seen
            ):  # far outside the limits after the rounds, or a track another one is on
                continue
            seen.append(q)
            # unclipped: a track can come in from beyond a limit
            q, f = dls(self.fj, task, q, self._free_lo, self._free_hi, max_iter=12)
            if task.met(f, POS_TOL):
                q = self._q([self._th(i, v) for i, v in enumerate(q)])
                if q is not None:
                    found.append(tuple(q))
        return found

    def _worth(self, th) -> bool:
        """(t1, t2, t3, t5) within REFINE_MARGIN_DEG of the limits: a root worth refining."""
        for i, t in zip((0, 1, 2, 4), th, strict=True):
            q = q_of(self.links[i], t, self.centre[i])
            if q < self.lo[i] - REFINE_MARGIN_DEG or q > self.hi[i] + REFINE_MARGIN_DEG:
                return False
        return True

    def _near_limits(self, th, margin: float = TRACK_MARGIN_DEG) -> bool:
        """Whether the arm thetas are within ``margin`` degrees of the arm joints' limits."""
        for i in range(3):
            q = q_of(self.links[i], th[i], self.centre[i])
            if q < self.lo[i] - margin or q > self.hi[i] + margin:
                return False
        return True

    # ------------------------------------------------------------------ helpers

    def _accept(self, thetas, task: Task, hold) -> list[tuple]:
        """The closed-form thetas as joint angles inside the limits whose FK meets the task
        (polished by least squares with ``hold`` kept when it does not: rounding near a
        singularity, a calibrated chain)."""
        out = []
        tol = LIMIT_TOL if self.exact else IDEAL_MARGIN_DEG  # the real chain's may be inside
        for th in thetas:
            q = self._q(th, tol)
            if q is None:
                continue
            if not task.met(self.frame(*q), POS_TOL):
                q, f = dls(self.fj, task, q, self.lo, self.hi, hold=hold, max_iter=8)
                if not task.met(f, POS_TOL):
                    continue
            out.append(tuple(q))
        return out

    def _numeric(self, task: Task, qn, hold, starts=()) -> list[tuple]:
        """The general method: damped least squares from ``starts``, q_near, home and the
        limits' centre; the first solution."""
        for s in (*starts, *((qn, self.home, self.centre) if qn else ())):
            q, f = dls(self.fj, task, s, self.lo, self.hi, hold=hold, max_iter=60)
            if task.met(f, POS_TOL) and self._within(q):
                return [tuple(q)]
        return []

    def _q(self, th, tol: float = LIMIT_TOL):
        """Thetas -> joint angles inside the limits (clipped when within tol), or None."""
        out = []
        for i, t in enumerate(th):
            q = q_of(self.links[i], t, self.centre[i])
            if q < self.lo[i]:
                if q < self.lo[i] - tol:
                    return None
                q = self.lo[i]
            elif q > self.hi[i]:
                if q > self.hi[i] + tol:
                    return None
                q = self.hi[i]
            out.append(q)
        return out

    def _th(self, i: int, q: float) -> float:
        lk = self.links[i]
        return lk.scale * q + lk.offset

    def _in(self, i: int, q: float) -> bool:
        return self.lo[i] - LIMIT_TOL <= q <= self.hi[i] + LIMIT_TOL

    def _clip(self, i: int, q: float) -> float:
        return min(self.hi[i], max(self.lo[i], q))

    def _within(self, q) -> bool:
        return all(self._in(i, v) for i, v in enumerate(q))

    def _rolls(self, q4: float):
        """q4, the planar rolls, then the roll grid coarse to fine (every ROLL_STRIDE-th roll,
        then the halves between, ...; each pass nearest q4 first): the band of rolls with a
        root is mostly tens of degrees wide, so a coarse pass meets it in a few tries."""
        yield q4
        for q, _k in self.planar_q4:
            yield q
        lo, hi = self.lo[3], self.hi[3]
        seen, stride = set(), ROLL_STRIDE
        while stride >= 1:
            ks = [k for k in range(0, ROLL_GRID, stride) if k not in seen]
            seen.update(ks)
            g = (lo + (hi - lo) * k / (ROLL_GRID - 1) for k in ks)
            yield from sorted(g, key=lambda v: abs(v - q4))
            stride //= 2

    def _grid1(self, i: int, near: float, n: int = GRID) -> list[float]:
        lo, hi = self.lo[i], self.hi[i]
        g = [lo + (hi - lo) * k / (n - 1) for k in range(n)]
        return sorted(g, key=lambda v: abs(v - near))

    def _grid2(self, q4: float, q5: float) -> list[tuple[float, float]]:
        pts = [(a, b) for a in self._grid1(3, q4) for b in self._grid1(4, q5)]
        return sorted(pts, key=lambda w: (w[0] - q4) ** 2 + (w[1] - q5) ** 2)

    def _inputs(self, position, q_near):
        P = position.tolist() if type(position) is np.ndarray else list(position)
        if len(P) != 3 or not all(math.isfinite(float(v)) for v in P):
            raise ValueError(f"position must be 3 finite numbers (got {position})")
        P = [float(v) for v in P]
        if q_near is None:
            qn = self.home
        else:
            qn = tuple(
                float(v) for v in (q_near.tolist() if type(q_near) is np.ndarray else q_near)
            )
        if len(qn) != self.n or not all(math.isfinite(v) for v in qn):
            raise ValueError(f"q_near must be {self.n} finite angles (got {q_near})")
        return P, qn

    def _task(self, P, pitch, approach) -> tuple[Task, tuple | None]:
        if pitch is not None and approach is not None:
            raise ValueError("give either pitch or approach, not both")
        if approach is not None:
            a = [float(v) for v in approach]
            n = math.sqrt(sum(v * v for v in a)) if len(a) == 3 else 0.0
            if not n > 1e-12 or not math.isfinite(n):
                raise ValueError(f"approach must be a non-zero finite 3-vector (got {approach})")
            a = (a[0] / n, a[1] / n, a[2] / n)
            return Task(tuple(P), approach=a), a
        if pitch is not None:
            e = float(pitch)
            if not -90.0 <= e <= 90.0:
                raise ValueError(f"pitch must be within -90..90 degrees (got {pitch})")
            return Task(tuple(P), sin_pitch=math.sin(math.radians(e))), None
        return Task(tuple(P)), None


def _ordered(found, qn) -> list[np.ndarray]:
    """Distinct solutions, nearest q_near first."""
    found = sorted(found, key=lambda q: sum((a - b) ** 2 for a, b in zip(q, qn, strict=True)))
    out: list[tuple] = []
    for q in found:
        if all(max(abs(a - b) for a, b in zip(q, o, strict=True)) > DISTINCT_DEG for o in out):
            out.append(q)
    return [np.array(q) for q in out]
