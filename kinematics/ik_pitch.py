"""Task (c), position + pitch with the roll (joint 4) held, as one equation in joint 5.

Structure required (``PitchRoots.from_geometry``): the closed-form arm of ik_geometry and the
world's up direction along joint 1's axis. Then, in frame 3, "up" depends on theta2 + theta3
only: u3 = sg (sin t23, ca3 cos t23, -sa3 cos t23) (sg = sin alpha1). For a wrist (q4, q5) the
tool approach a3 in frame 3 is fixed, so the pitch fixes t23 in closed form,
``P1 sin t23 + P2 cos t23 = k`` (P1 = a3x, P2 = ca3 a3y - sa3 a3z, k = sin(pitch) / sg): two
roots (sign ``sigma``) or none. With t23 known the TCP's planar offset from the elbow is
V = Rot(t23) (vx, vy), and the shoulder must close the loop: ``|S - V| = a2`` with
S = (r - a1, sg (Z - d1)), r = tau sqrt(X^2 + Y^2 - h^2) (shoulder side ``tau``). So the roots of

    f(q5) = |S - V(q5)| - a2   (mm)

on the four curves (tau, sigma) are the solutions, and theta1..3 follow from atan2s. No trig of
the arm is needed to evaluate f: the TCP and approach in frame 3 (hence vx, vy, h, P1, P2) are
bilinear in (1, cos th4, sin th4) x (1, cos th5, sin th5), with coefficients found once from
the chain. f is evaluated on a fixed grid of joint-5 angles for all four curves in one pass;
sign changes, folds (a small local minimum of |f|) and the edges of the valid region (where
the pitch cannot be met, or the target is on joint 1's axis) are bracketed, then refined in
plain floats. The same samples over a grid of rolls pick the roll for the fall-back
when q_near's roll has no solution.
"""

from __future__ import annotations

import itertools
import math
import struct
from dataclasses import dataclass

import numpy as np

from kinematics.ik_geometry import limit_excess
from kinematics.ik_roots import bracketed_root, edge_point, golden_min, parabola_min, signed

GRID = 37  # joint-5 samples over its limits (5 degrees apart for the shipped arm)
ROLL_GRID = 13  # rolls tried, nearest to q_near's first, when q_near's has no root
FOLD_MM = 20.0  # |f| below which a local minimum of |f| is searched for a pair of roots
EDGE_ZERO = 1e-3  # mm: |f| at an edge of the valid region below which the edge is a root
STEEP_MM = 40.0  # ... when f is this close to zero at one of its ends
WINDOW_D = 0.3  # |d| below which narrow windows of the valid region are looked for
STEEP_D = 0.05  # R2 - k^2 below which an interval is resampled (f steep near an edge)
VERTEX_MM = 3.0  # ... and whose parabola through the samples comes this close to zero
LIMIT_MARGIN = 25.0  # degrees: a bracket with the arm this far outside its limits is skipped
CANDIDATE_DEG = 5.0  # fall-back: a roll is solved when a sample near a root is this close
# mm: a fold whose minimum |f| is below this is a tangent root. Rounding of the pitch is
# amplified where R2 is small (t23 turns fast with k there): 3.5e-12 seen at roll 90
TANGENT_MM = 1e-9
EDGE_NEAR_MM = 1.0  # fall-back: a sample next to an edge with |f| below this is a candidate
EDGE_STEPS, EDGE_FINE = 14, 32  # bisections of an edge, and more where |f| < FOLD_MM there
SINGULAR_R2 = 0.01  # R2 at a sample below which a minimum of R2 nearby is located
SINGULAR_TOL = 1e-10  # sqrt(R2) + |k| at a point below which the pitch holds for any arm


@dataclass
class _Roll:
    """The coefficients of one roll: rows vx, vy, h, P1, P2 over (1, cos th5, sin th5)."""

    m: tuple[tuple[float, float, float], ...]
    a: np.ndarray  # the same as a (5, 3) array


def wrist_coefficients(g) -> np.ndarray:
    """K (5, 3, 3): vx, vy, h (ArmGeometry.link3 of the TCP in frame 3) and P1, P2 (see the
    module docstring) at wrist thetas (th4, th5) are sum_ij K[o, i, j] b4_i b5_j with
    b = (1, cos th, sin th): exact, from the values at 0, 90 and 180 degrees."""
    angles = (0.0, 0.5 * math.pi, math.pi)
    (k4, k5), (o4, o5) = g.scale[3:5], g.offset[3:5]
    F = np.empty((5, 3, 3))
    for i, t4 in enumerate(angles):
        for j, t5 in enumerate(angles):
            vx, vy, h = g.link3(g.tcp3((t4 - o4) / k4, (t5 - o5) / k5))
            a = g.approach3(t4, t5)
            F[:, i, j] = (vx, vy, h, a[0], g.ca3 * a[1] - g.sa3 * a[2])
    Bi = np.linalg.inv(np.array(((1.0, 1.0, 0.0), (1.0, 0.0, 1.0), (1.0, -1.0, 0.0))))
    return np.einsum("ai,oij,bj->oab", Bi, F, Bi)


class PitchRoots:
    """Built once per IK solver; see the module docstring."""

    def __init__(self, geo, limits, up_sign: float, swapped: bool = False):
        self.g = g = geo
        self.limits = limits
        # swapped: joint 5 held and joint 4 the unknown. The coefficients are bilinear in
        # the two wrist joints, so the same search runs with their roles exchanged: below,
        # "q4" / "roll" is then joint 5 and "q5" joint 4. It finds the solutions whose rolls
        # form a band too narrow for a grid of rolls (joint 5 near a limit: along the
        # solutions joint 5 turns ten times faster than the roll there)
        self.swapped = swapped
        held, free = (4, 3) if swapped else (3, 4)
        (self.lo5, self.hi5) = limits[free]
        self.k4, self.o4 = g.scale[held], g.offset[held]
        self.k5, self.o5 = g.scale[free], g.offset[free]
        self.sg = g.sigma1
        self.up = up_sign
        K = wrist_coefficients(g)
        self.K = np.ascontiguousarray(K.transpose(0, 2, 1)) if swapped else K
        self.q5 = np.linspace(self.lo5, self.hi5, GRID)
        th5 = self.k5 * self.q5 + self.o5
        self.B5 = np.stack((np.ones(GRID), np.cos(th5), np.sin(th5)))
        self.x5 = self.q5.tolist()
        lo4, hi4 = limits[held]
        self.rolls = np.linspace(lo4, hi4, ROLL_GRID).tolist()
        conv = []
        for i in range(3):
            lo, hi = limits[i]
            conv.append((g.offset[i], g.scale[i], 0.5 * (lo + hi), lo, hi))
        self.conv = conv
        self._cache: dict[float, _Roll] = {}
        # roots() and has_candidate() in C (kinematics._native.pitch_roots, pitch_candidate
        # bound to pack()), set by the solver
        self.native = self.native_candidate = None

    @staticmethod
    def from_geometry(geo, limits, swapped: bool = False):
        """None unless world up lies along joint 1's axis (then u3 depends on t23 only)."""
        if geo is None:
            return None
        up = geo.dir_to_base(0.0, 0.0, 1.0)
        if abs(up[0]) > 1e-12 or abs(up[1]) > 1e-12:
            return None
        return PitchRoots(geo, limits, 1.0 if up[2] > 0 else -1.0, swapped)

    def wrist(self, q_held: float, q_free: float) -> tuple[float, float]:
        """(joint 4, joint 5) degrees from the held joint and the root."""
        return (q_free, q_held) if self.swapped else (q_held, q_free)

    # ------------------------------------------------------------------ coefficients

    def roll(self, q4: float) -> _Roll:
        r = self._cache.get(q4)
        if r is None:
            t4 = self.k4 * q4 + self.o4
            b = (1.0, math.cos(t4), math.sin(t4))
            K = self.K
            m = tuple(
                tuple(b[0] * K[o, 0, j] + b[1] * K[o, 1, j] + b[2] * K[o, 2, j] for j in range(3))
                for o in range(5)
            )
            r = _Roll(tuple(tuple(float(v) for v in row) for row in m), np.array(m))
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[q4] = r
        return r

    # ------------------------------------------------------------------ sampling

    def samples(self, X, Y, Z, k, q4) -> np.ndarray:
        """f on the joint-5 grid for the four curves of roll q4: (4, GRID), curve index
        2 * tau + sigma, nan where invalid. One NumPy pass: the op count, not the grid
        size, sets the cost."""
        g = self.g
        vx, vy, h, P1, P2 = self.roll(q4).a @ self.B5
        rho2 = (X * X + Y * Y) - h * h
        R2 = P1 * P1 + P2 * P2
        d = R2 - k * k
        bad = (rho2 < 0.0) | (d < 0.0)
        sq = np.sqrt(np.maximum(d, 0.0)) * _SIG  # (2, N): sigma +1, -1
        r = np.sqrt(np.maximum(rho2, 0.0)) * _TAU  # (2, 1, N): tau +1, -1
        s23 = (k * P1 + sq * P2) / R2
        c23 = (k * P2 - sq * P1) / R2
        Vx = c23 * vx - s23 * vy
        Vy = s23 * vx + c23 * vy
        f = np.hypot((r - g.a1) - Vx, (self.sg * (Z - g.d1)) - Vy) - g.a2  # (2, 2, N)
        f = f.reshape(4, -1)
        f[:, bad] = np.nan
        self.last_d = d  # the pitch margin R2 - k^2 per sample (small: f is steep there)
        # whether the target is near the cylinder of the offset h (rho2 changes sign nearby)
        self.last_rho_edge = bool((rho2 < 0.0).any())
        return f

    def sides(self, X, Y, Z, q4) -> tuple[int, ...]:
        """The shoulder sides (tau) whose joint 1 comes within LIMIT_MARGIN of its limits
        for some joint 5: joint 1 depends on the wrist only through the offset h, whose
        range is known in closed form (joint 1 is monotonic in h)."""
        m2 = self.roll(q4).m[2]
        dh = math.hypot(m2[1], m2[2])
        R0 = X * X + Y * Y
        off, sc, c, lo, hi = self.conv[0]
        out = []
        for ti in (0, 1):
            qs = []
            for h in (m2[0] - dh, m2[0] + dh):
                rho2 = R0 - h * h
                if rho2 < 0.0:
                    qs = None
                    break
                r = math.sqrt(rho2) * (1.0 if ti == 0 else -1.0)
                sgh = self.sg * h
                q = (math.atan2(Y * r + sgh * X, X * r - sgh * Y) - off) / sc
                qs.append(c + (q - c + 180.0) % 360.0 - 180.0)
            if (
                qs is None  # on joint 1's axis
                or abs(qs[0] - qs[1]) > 90.0  # wrapped
                or (min(qs) <= hi + LIMIT_MARGIN and max(qs) >= lo - LIMIT_MARGIN)
            ):
                out.append(ti)
        return tuple(out)

    def excess(self, th) -> float:
        """Degrees by which the arm at DH thetas th lies outside its limits (worst joint)."""
        return limit_excess(th, self.conv)

    def curve(self, X, Y, Z, k, q4, ti: int, si: int):
        """(f, joints) for curve (tau, sigma) at roll q4: f(q5) -> float or None, joints(q5)
        -> (th1, th2, th3) or None."""
        g = self.g
        (m0, m1, m2, m3, m4) = self.roll(q4).m
        k5, o5, sg, a1, a2 = self.k5, self.o5, self.sg, g.a1, g.a2
        R0 = X * X + Y * Y
        y1c = sg * (Z - g.d1)
        tau = 1.0 if ti == 0 else -1.0
        sig = 1.0 if si == 0 else -1.0
        sqrt, cos, sin, hypot = math.sqrt, math.cos, math.sin, math.hypot

        def parts(q5, clip=False):
            t = k5 * q5 + o5
            c, s = cos(t), sin(t)
            vx = m0[0] + m0[1] * c + m0[2] * s
            vy = m1[0] + m1[1] * c + m1[2] * s
            h = m2[0] + m2[1] * c + m2[2] * s
            P1 = m3[0] + m3[1] * c + m3[2] * s
            P2 = m4[0] + m4[1] * c + m4[2] * s
            rho2 = R0 - h * h
            R2 = P1 * P1 + P2 * P2
            d = R2 - k * k
            if rho2 < 0.0 or d < 0.0:
                if not clip:
                    return None
                rho2, d = max(rho2, 0.0), max(d, 0.0)
            sq = sig * sqrt(d)
            s23 = (k * P1 + sq * P2) / R2
            c23 = (k * P2 - sq * P1) / R2
            r = tau * sqrt(rho2)
            dx = r - a1 - (c23 * vx - s23 * vy)
            dy = y1c - (s23 * vx + c23 * vy)
            return dx, dy, r, h, s23, c23

        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m0, m1, m2
        (m30, m31, m32), (m40, m41, m42) = m3, m4
        kk = k * k

        def f(q5):
            # parts(q5) inlined, the same operations in the same order (the root searches
            # call this tens of times per roll)
            t = k5 * q5 + o5
            c, s = cos(t), sin(t)
            h = m20 + m21 * c + m22 * s
            rho2 = R0 - h * h
            P1 = m30 + m31 * c + m32 * s
            P2 = m40 + m41 * c + m42 * s
            R2 = P1 * P1 + P2 * P2
            d = R2 - kk
            if rho2 < 0.0 or d < 0.0:
                return None
            vx = m00 + m01 * c + m02 * s
            vy = m10 + m11 * c + m12 * s
            sq = sig * sqrt(d)
            s23 = (k * P1 + sq * P2) / R2
            c23 = (k * P2 - sq * P1) / R2
            r = tau * sqrt(rho2)
            return hypot(r - a1 - (c23 * vx - s23 * vy), y1c - (s23 * vx + c23 * vy)) - a2

        def joints(q5):
            p = parts(q5, clip=True)
            dx, dy, r, h, s23, c23 = p
            sgh = sg * h
            th1 = math.atan2(Y * r + sgh * X, X * r - sgh * Y)
            th2 = math.atan2(dy, dx)
            return th1, th2, math.atan2(s23, c23) - th2

        return f, joints

    def at(self, X, Y, Z, k, q4, q5) -> list[tuple[int, float, float, float]]:
        """(curve index, th1, th2, th3) of every curve valid at joint 5 = q5: what
        ``curve(...)[1](q5)`` gives per curve, the shared terms computed once (a jog step
        picks its curve from these)."""
        g = self.g
        (m0, m1, m2, m3, m4) = self.roll(q4).m
        t = self.k5 * q5 + self.o5
        c, s = math.cos(t), math.sin(t)
        vx = m0[0] + m0[1] * c + m0[2] * s
        vy = m1[0] + m1[1] * c + m1[2] * s
        h = m2[0] + m2[1] * c + m2[2] * s
        P1 = m3[0] + m3[1] * c + m3[2] * s
        P2 = m4[0] + m4[1] * c + m4[2] * s
        rho2 = X * X + Y * Y - h * h
        R2 = P1 * P1 + P2 * P2
        d = R2 - k * k
        if rho2 < 0.0 or d < 0.0:
            return []
        y1c = self.sg * (Z - g.d1)
        sgh = self.sg * h
        out = []
        rs = math.sqrt(rho2)
        sq = math.sqrt(d)
        atan2 = math.atan2
        for ti, r in ((0, rs), (1, -rs)):
            th1 = atan2(Y * r + sgh * X, X * r - sgh * Y)
            for si, q in ((0, sq), (1, -sq)):
                s23 = (k * P1 + q * P2) / R2
                c23 = (k * P2 - q * P1) / R2
                th2 = atan2(y1c - (s23 * vx + c23 * vy), r - g.a1 - (c23 * vx - s23 * vy))
                out.append((2 * ti + si, th1, th2, atan2(s23, c23) - th2))
        return out

    def pack(self) -> bytes:
        """This solver's data for kinematics._native.pitch_roots (its PR struct): the grid
        size, K, the conversions, limits and thresholds, then the joint-5 grid and the cos,
        sin of its thetas."""
        g = self.g
        vals = [float(GRID), *self.K.ravel().tolist(), self.k4, self.o4, self.k5, self.o5]
        vals += [self.sg, g.a1, g.a2, g.d1, self.lo5, self.hi5]
        vals += [v for c in self.conv for v in c]
        vals += [FOLD_MM, EDGE_ZERO, STEEP_MM, WINDOW_D, STEEP_D, VERTEX_MM, LIMIT_MARGIN]
        vals += [TANGENT_MM, EDGE_STEPS, EDGE_FINE, *self.x5, *self.B5[1], *self.B5[2]]
        return struct.pack(f"{len(vals)}d", *vals)

    def roots(self, X, Y, Z, k, q4) -> list[tuple[float, ...]]:
        """(th1, th2, th3, q5 degrees) of every root on the four curves of roll q4 whose
        bracket has the arm within LIMIT_MARGIN of its limits (limits not applied to the
        result). In C where built (the same steps; the pitch singularity at k = 0 and a
        C buffer overflow run here)."""
        if self.native is not None and abs(k) >= SINGULAR_TOL:
            out = self.native(X, Y, Z, k, q4)
            if out is not None:
                return out
        return self.roots_py(X, Y, Z, k, q4)

    def roots_py(self, X, Y, Z, k, q4) -> list[tuple[float, ...]]:
        """roots() in Python (the reference)."""
        xs = self.x5
        taus = self.sides(X, Y, Z, q4)
        f = self.samples(X, Y, Z, k, q4)
        d = self.last_d
        if not taus:
            return []
        if len(taus) == 1:
            f[2 * (1 - taus[0]) : 4 - 2 * taus[0]] = np.nan
        valid = ~np.isnan(f)
        a = np.abs(f)
        neg = f < 0.0
        both = valid[:, :-1] & valid[:, 1:]
        sc = both & (neg[:, :-1] != neg[:, 1:])
        edge = valid[:, :-1] != valid[:, 1:]
        mid = a[:, 1:-1]
        fold = (mid < FOLD_MM) & (mid < a[:, :-2]) & (mid < a[:, 2:])
        fold &= (neg[:, 1:-1] == neg[:, :-2]) & (neg[:, 1:-1] == neg[:, 2:])
        zero = a < 1e-12
        work: dict[int, list] = {}
        # the ends: |f| still falling towards a limit of joint 5 (a fold may lie just inside)
        ends = np.zeros_like(sc)
        ends[:, 0] = (a[:, 0] < FOLD_MM) & (a[:, 0] < a[:, 1]) & (neg[:, 0] == neg[:, 1])
        ends[:, -1] = (a[:, -1] < FOLD_MM) & (a[:, -1] < a[:, -2]) & (neg[:, -1] == neg[:, -2])
        # near an edge (outside the samples too) t23 turns like a square root and f can dip
        # through zero between samples: those intervals are resampled densely
        steep = both & (np.minimum(d[:-1], d[1:]) < STEEP_D)
        steep &= np.minimum(a[:, :-1], a[:, 1:]) < STEEP_MM
        for kind, mask in ((0, sc), (1, zero), (2, edge), (3, fold), (4, ends), (5, steep)):
            ci, ii = np.nonzero(mask)
            for c, i in zip(ci.tolist(), ii.tolist(), strict=True):
                work.setdefault(c, []).append((kind, i))
        # valid windows of the pitch margin d narrower than the sample spacing: d is a
        # trigonometric polynomial of degree 2 in theta5, its roots come in closed form
        rho_edge = self.last_rho_edge
        if rho_edge or ((d < 0.0).any() and np.abs(d).min() < WINDOW_D):
            wins = self.windows(k, q4, X * X + Y * Y)
        else:
            wins = []
        if wins:
            for ci in range(4):
                if ci // 2 in taus:
                    work.setdefault(ci, [])
        out = []
        for ci, items in work.items():
            fc, jc = self.curve(X, Y, Z, k, q4, ci // 2, ci % 2)
            fl = f[ci].tolist()
            brs = []
            for kind, i in items:
                if kind == 0:
                    brs.append((xs[i], fl[i], xs[i + 1], fl[i + 1]))
                elif kind == 1:
                    brs.append((xs[i], fl[i], xs[i], fl[i]))
                elif kind == 2:
                    gi, bi = (i, i + 1) if valid[ci, i] else (i + 1, i)
                    pi = 2 * gi - bi  # the sample before gi, away from the edge
                    inside = 0 <= pi < len(xs)
                    prev = (xs[pi], fl[pi]) if inside and valid[ci, pi] else None
                    brs += _edge_brackets(fc, xs[gi], xs[bi], fl[gi], prev, inside and not prev)
                elif kind == 3:
                    brs += _fold(fc, xs[i : i + 3], fl[i : i + 3])
                elif kind == 5:
                    brs += _dense_brackets(fc, xs[i], xs[i + 1], fl[i], fl[i + 1])
                elif i == 0:
                    brs += _fold(fc, xs[:3], fl[:3], end=0)
                else:
                    brs += _fold(fc, xs[-3:], fl[-3:], end=2)
            for w0, w1 in wins:
                pts = [(x, v) for x in _spread(w0, w1) if (v := fc(x)) is not None]
                brs += _point_brackets(fc, pts)
            for x0, f0, x1, f1 in brs:
                xm = x0 if x0 == x1 else x0 - f0 * (x1 - x0) / (f1 - f0)
                if self.excess(jc(xm)) > LIMIT_MARGIN:
                    continue
                root = bracketed_root(fc, x0, f0, x1, f1)
                if root is not None:
                    out.append((*jc(root), root))
        if abs(k) < SINGULAR_TOL:
            out += self.singular(X, Y, Z, k, q4, d)
        return out

    def singular(self, X, Y, Z, k, q4, d) -> list[tuple[float, ...]]:
        """The roots at the points where the pitch no longer fixes t23: P1 = P2 = 0 (the
        approach along joint 2's axis, e.g. roll 90 with joint 5 at 90 on the shipped arm),
        which meets a pitch of 0 (k = 0) whatever the arm. The four curves meet there and f
        jumps, so such a root is not a root of f: it is the position-only closed form with
        that wrist. ``d``: the samples' R2 - k^2. Found as the minima of R2 (golden section
        between the samples around each sampled local minimum below SINGULAR_R2)."""
        g, xs, n = self.g, self.x5, GRID
        m3, m4 = self.roll(q4).m[3:5]
        k5, o5, cos, sin = self.k5, self.o5, math.cos, math.sin

        def r2(q5):
            t = k5 * q5 + o5
            c, s = cos(t), sin(t)
            P1 = m3[0] + m3[1] * c + m3[2] * s
            P2 = m4[0] + m4[1] * c + m4[2] * s
            return P1 * P1 + P2 * P2

        R2 = (d + k * k).tolist()
        out = []
        for i in range(n):
            v = R2[i]
            if v > SINGULAR_R2 or (i > 0 and R2[i - 1] < v) or (i < n - 1 and R2[i + 1] <= v):
                continue
            x, fx = golden_min(r2, xs[max(i - 1, 0)], xs[min(i + 1, n - 1)])
            if x is None or v <= fx:
                x, fx = xs[i], v
            if math.sqrt(fx) + abs(k) > SINGULAR_TOL:
                continue
            w = g.tcp3(*self.wrist(q4, x))
            for branch in range(4):
                th = g.arm(X, Y, Z, w, branch)
                if th is not None:
                    out.append((th[0], th[1], th[2], x))
        return out

    def windows(self, k, q4, R0) -> list[tuple[float, float]]:
        """Joint-5 intervals (degrees, inside the limits) of the valid region (the pitch can
        be met: d = P1^2 + P2^2 - k^2 >= 0, and rho2 = R0 - h^2 >= 0) that hold no grid
        sample. With z = exp(i theta5), z^2 d is a quartic in z: its roots on the unit
        circle are the edges of d; h = +-sqrt(R0) gives those of rho2 in closed form."""
        (h0, hc, hs), (a0, a1, a2), (b0, b1, b2) = self.roll(q4).m[2:5]
        C0 = a0 * a0 + b0 * b0 + 0.5 * (a1 * a1 + a2 * a2 + b1 * b1 + b2 * b2) - k * k
        C1, S1 = 2.0 * (a0 * a1 + b0 * b1), 2.0 * (a0 * a2 + b0 * b2)
        C2 = 0.5 * (a1 * a1 - a2 * a2 + b1 * b1 - b2 * b2)
        S2 = a1 * a2 + b1 * b2
        coef = [0.5 * (C2 - 1j * S2), 0.5 * (C1 - 1j * S1), C0, 0.5 * (C1 + 1j * S1)]
        coef.append(0.5 * (C2 + 1j * S2))
        thetas = []
        if any(abs(c) > 1e-300 for c in coef[:4]):
            thetas += [math.atan2(z.imag, z.real) for z in np.roots(coef).tolist()
                       if abs(abs(z) - 1.0) < 1e-6]  # fmt: skip
        A, phi = math.hypot(hc, hs), math.atan2(hs, hc)
        for side in (1.0, -1.0):  # h0 + A cos(theta - phi) = +-sqrt(R0)
            u = (side * math.sqrt(R0) - h0) / A if A > 0.0 else 2.0
            if -1.0 <= u <= 1.0:
                thetas += [phi + math.acos(u), phi - math.acos(u)]
        c5 = 0.5 * (self.lo5 + self.hi5)
        edges = []
        for t in thetas:
            q = (t - self.o5) / self.k5
            edges.append(c5 + (q - c5 + 180.0) % 360.0 - 180.0)
        edges.sort()
        out = []
        xs = self.x5
        for e0, e1 in itertools.pairwise(edges):
            lo, hi = max(e0, self.lo5), min(e1, self.hi5)
            if lo >= hi or not self._valid(0.5 * (e0 + e1), k, q4, R0):
                continue
            if not any(lo <= x <= hi for x in xs):
                out.append((lo, hi))
        return out

    def _valid(self, q5, k, q4, R0) -> bool:
        t = self.k5 * q5 + self.o5
        c, s = math.cos(t), math.sin(t)
        m2, m3, m4 = self.roll(q4).m[2:5]
        h = m2[0] + m2[1] * c + m2[2] * s
        P1 = m3[0] + m3[1] * c + m3[2] * s
        P2 = m4[0] + m4[1] * c + m4[2] * s
        return k * k <= P1 * P1 + P2 * P2 and h * h <= R0

    def has_candidate(self, X, Y, Z, k, q4, near=None) -> bool:
        """Whether roll q4 may have a root inside the limits, from the samples alone: a sign
        change, or a minimum of |f| whose parabola comes near zero, with the arm within
        CANDIDATE_DEG of its limits there. ``near`` collects (|f|, joints) of in-limit
        samples (starts for a numerical finish). In C where built (native_candidate)."""
        if self.native_candidate is not None:
            found, more = self.native_candidate(
                X, Y, Z, k, q4, float(near is not None), EDGE_NEAR_MM, CANDIDATE_DEG
            )
            if near is not None:
                near += more
            return found
        return self.has_candidate_py(X, Y, Z, k, q4, near)

    def has_candidate_py(self, X, Y, Z, k, q4, near=None) -> bool:
        """has_candidate in Python (the reference)."""
        taus = self.sides(X, Y, Z, q4)
        fs = [[None if v != v else v for v in row] for row in self.samples(X, Y, Z, k, q4).tolist()]
        n, xs = GRID, self.x5
        found = False
        for ci in range(4):
            if ci // 2 not in taus:
                continue
            fl = fs[ci]
            jc = None
            for i in range(n):
                v = fl[i]
                if v is None:
                    continue
                w = fl[i + 1] if i + 1 < n else None
                hit = w is not None and (v > 0.0) != (w > 0.0)
                if not hit and abs(v) < EDGE_NEAR_MM:
                    # next to an edge f can dip through zero between the sample and the edge
                    # (a window of one sample at the top of the reach)
                    u = fl[i - 1] if i > 0 else None
                    hit = (u is None and i > 0) or (w is None and i < n - 1)
                if not hit and abs(v) < FOLD_MM and 0 < i < n - 1:
                    u = fl[i - 1]
                    if u is not None and w is not None and abs(u) > abs(v) < abs(w):
                        sg = 1.0 if v > 0.0 else -1.0
                        vm = parabola_min(xs[i - 1], sg * u, xs[i], sg * v, xs[i + 1], sg * w)
                        hit = vm <= VERTEX_MM
                if hit or (near is not None and abs(v) < FOLD_MM):
                    if jc is None:
                        jc = self.curve(X, Y, Z, k, q4, ci // 2, ci % 2)[1]
                    th = jc(xs[i])
                    e = self.excess(th)
                    if hit and e <= CANDIDATE_DEG:
                        found = True
                        if near is None:
                            return True
                    if near is not None and e <= 0.0:
                        near.append((abs(v), (*th, q4, xs[i])))
        return found


_SIG = np.array((1.0, -1.0)).reshape(2, 1)
_TAU = np.array((1.0, -1.0)).reshape(2, 1, 1)


def _edge_brackets(f, xg: float, xb: float, fg: float, prev=None, lone: bool = False):
    """Brackets between a valid sample xg and the edge of the valid region towards the
    invalid sample xb. Near an edge f turns like a square root (two curves meet there) and
    can swing through zero between the sample and the edge: the interval is resampled, more
    densely towards the edge. ``prev``: the sample before xg (x, f), so that a dip of f
    just before xg (a local minimum of |f| at xg, next to the edge) is searched too;
    ``lone``: that sample is invalid too (xg alone between two edges)."""
    xe, fe = edge_point(f, xg, xb, fg, EDGE_STEPS, EDGE_FINE, FOLD_MM)
    out = [(xe, fe, xe, fe)] if abs(fe) < EDGE_ZERO else []
    pts = [(xg, fg)] if prev is None else [prev, (xg, fg)]
    for u in _EDGE_FRACTIONS:
        x = xg + (xe - xg) * u
        v = f(x)
        if v is not None:
            pts.append((x, v))
    pts.append((xe, fe))
    for (x0, f0), (x1, f1) in itertools.pairwise(pts):
        if (f0 > 0.0) != (f1 > 0.0):
            out.append((x0, f0, x1, f1))
    for i in range(1, len(pts) - 1):  # a tangent root or a close pair near the edge
        (x0, f0), (x1, f1), (x2, f2) = pts[i - 1 : i + 2]
        small = abs(f1) < FOLD_MM and abs(f1) < abs(f0) and abs(f1) < abs(f2)
        if small and (f0 > 0.0) == (f1 > 0.0) == (f2 > 0.0):
            out += _fold(f, (x0, x1, x2), (f0, f1, f2), vertex=None)
    if lone and len(pts) > 2:
        # xg alone between two edges (a window narrower than two sample spacings, seen at
        # the top of the reach): a dip of f just beside it, towards this edge
        (x0, f0), (x1, f1), (x2, f2) = pts[:3]
        if abs(f0) < FOLD_MM and abs(f0) < abs(f1) and (f0 > 0.0) == (f1 > 0.0):
            out += _fold(f, (x0, x1, x2), (f0, f1, f2), end=0, vertex=None)
    return out


_EDGE_FRACTIONS = (0.2, 0.4, 0.55, 0.7, 0.8, 0.88, 0.94, 0.97, 0.99, 0.997, 0.999)


def _spread(x0: float, x1: float) -> list[float]:
    """Points across a narrow window, dense towards both edges (f turns like a square root
    there)."""
    return [x0 + (x1 - x0) * u for u in _WINDOW_FRACTIONS]


_WINDOW_FRACTIONS = (0.0, 1e-4, 1e-3, 0.01, 0.05, 0.15, 0.3, 0.5, 0.7, 0.85, 0.95, 0.99)
_WINDOW_FRACTIONS += (0.999, 0.9999, 1.0)


def _dense_brackets(f, x0: float, x1: float, f0: float, f1: float, n: int = 8):
    """Sign changes and folds among n + 1 points from x0 to x1 (a steep interval)."""
    pts = [(x0, f0)]
    for i in range(1, n):
        x = x0 + (x1 - x0) * i / n
        v = f(x)
        if v is not None:
            pts.append((x, v))
    pts.append((x1, f1))
    return _point_brackets(f, pts)


def _point_brackets(f, pts) -> list[tuple[float, float, float, float]]:
    """Sign changes and folds (golden section) among points (x, f), x monotonic."""
    out = []
    for (xa, fa), (xb, fb) in itertools.pairwise(pts):
        if (fa > 0.0) != (fb > 0.0):
            out.append((xa, fa, xb, fb))
    for i in range(1, len(pts) - 1):
        (xa, fa), (xm, fm), (xb, fb) = pts[i - 1 : i + 2]
        small = abs(fm) < FOLD_MM and abs(fm) < abs(fa) and abs(fm) < abs(fb)
        if small and (fa > 0.0) == (fm > 0.0) == (fb > 0.0):
            out += _fold(f, (xa, xm, xb), (fa, fm, fb), vertex=None)
    return out


def _fold(f, x3, f3, end: int | None = None, vertex: float | None = VERTEX_MM):
    """Brackets of the pair of roots at a fold: |f| has a small local minimum at the middle
    of three samples (or, ``end`` 0 or 2, at that end sample: the minimum lies between it
    and its neighbour); searched (golden section) when the parabola through the three comes
    within ``vertex`` of zero (always when None)."""
    m = 1 if end is None else end
    sign = 1.0 if f3[m] > 0.0 else -1.0
    if vertex is not None and (
        parabola_min(x3[0], sign * f3[0], x3[1], sign * f3[1], x3[2], sign * f3[2]) > vertex
    ):
        return []
    i, j = (0, 2) if end is None else (0, 1) if end == 0 else (1, 2)
    xm, fm = golden_min(signed(f, sign), min(x3[i], x3[j]), max(x3[i], x3[j]))
    if xm is None or fm >= TANGENT_MM:
        return []
    fm *= sign
    if abs(fm) < TANGENT_MM:
        return [(xm, fm, xm, fm)]
    return [(x3[i], f3[i], xm, fm), (xm, fm, x3[j], f3[j])]
