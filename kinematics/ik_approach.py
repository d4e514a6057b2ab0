"""Task (b), position + approach, as a sweep over one angle: every solution, not only the one
each wrist-centre track converges to.

Structure required (``ApproachSweep.from_chain``): joints 1, 3, 4, 5 twisted +-90 degrees,
joints 2, 3 parallel, the tool's approach along +-z5 with the TCP on it (the shipped arm).
Then the approach a is z5 and the wrist centre W = P - L z5 is known, and joint 5's axis z4
is perpendicular to a: z4 = cos(psi) e1 + sin(psi) e2. For each psi everything else follows
in closed form (standard DH: x_i = s_i z_{i-1} x z_i for a +-90 twist s_i):
  o4 = W - d5 z4 - a5 x5, x5 = s5 z4 x z5;
  z3 is perpendicular to z4 and to joint 2's axis z1 = s1 (sin th1, -cos th1, 0):
  z3 = tau unit(z1 x z4), tau = +-1;
  along z1 the arm has only its offsets: o4 . z1 = d2 + d3 - a4 s4 tau |z1 x z4|, which fixes
  theta1 (two shoulder sides; the small a4 term by fixed-point steps);
  what is left, p = o4 - (d1 z0 + a1 x1 + (d2 + d3) z1 + a3 x3 + d4 z3 + a4 x4), must be
  link 2: E(psi) = |p| - a2 = 0, and x2 = p / |p|.
So the solutions are the roots of E over one period of psi on the curves (theta1 root x
tau), bracketed like the pitch task's roots (sign changes, folds, edges of the valid region),
the samples refined where E is steep or flat near zero. theta1 is found two ways per shoulder
side (see ``_theta1``), eight curves in all: where o4 passes within a few mm of joint 1's axis
the equation for theta1 can have more than one root per side, and either way may miss one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kinematics.chain import TWIST_0, Chain
from kinematics.ik_numeric import perpendiculars
from kinematics.ik_roots import bracketed_root, brackets

PSI_SAMPLES = 36  # over one turn of psi: 10 degrees apart
REFINE_MM = 40.0  # E change between neighbouring samples above which a midpoint is added
FOLD_MM = 30.0  # |E| below which a local minimum is searched for a pair of roots
REFINE_MIN = 1e-6  # rad: the narrowest interval refined
TH1_FIXED = 8
TH1_STEPS = 30  # Newton steps for theta1 (most take 3-4)
FLAT_MM = 1.0  # |E| at both ends below which an interval is refined ...
FLAT_WIDTH = 0.005  # rad: ... down to this width


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def refined(f, xs, fs, step_mm: float = REFINE_MM, min_width: float = REFINE_MIN):
    """The samples with midpoints added wherever f changes by more than ``step_mm`` between
    neighbours (E is steep where theta1 turns fast with psi, and two roots can hide there
    between samples with the same sign), down to intervals of ``min_width``; and where f stays
    within FLAT_MM of zero (near the wrist singularity E is nearly flat and small, with close
    roots), down to FLAT_WIDTH."""
    ox, of = [xs[0]], [fs[0]]
    stack = [(xs[i + 1], fs[i + 1]) for i in range(len(xs) - 2, -1, -1)]
    while stack:
        x1, f1 = stack[-1]
        x0, f0 = ox[-1], of[-1]
        w = x1 - x0
        if (
            f0 is not None
            and f1 is not None
            and (
                (abs(f1 - f0) > step_mm and w > min_width)
                or (abs(f0) < FLAT_MM and abs(f1) < FLAT_MM and w > FLAT_WIDTH)
            )
        ):
            xm = 0.5 * (x0 + x1)
            stack.append((xm, f(xm)))
            continue
        stack.pop()
        ox.append(x1)
        of.append(f1)
    return ox, of


@dataclass(frozen=True)
class ApproachSweep:
    s1: float
    a1: float
    d1: float
    a2: float
    h: float  # d2 + d3: the arm's offset along joint 2's axis
    a3: float
    s3: float
    d4: float
    a4: float
    s4: float
    d5: float
    a5: float
    s5: float
    tool_d: float
    tool_sign: float  # z5 = tool_sign * approach

    @staticmethod
    def from_chain(chain: Chain) -> ApproachSweep | None:
        l1, l2, l3, l4, l5 = chain.links
        t = chain.tool
        if any(lk.ca != 0.0 for lk in (l1, l3, l4, l5)) or l2.kind != TWIST_0:
            return None
        if t.sa != 0.0 or t.a != 0.0:
            return None
        return ApproachSweep(
            s1=l1.sa, a1=l1.a, d1=l1.d, a2=l2.a, h=l2.d + l3.d, a3=l3.a, s3=l3.sa,
            d4=l4.d, a4=l4.a, s4=l4.sa, d5=l5.d, a5=l5.a, s5=l5.sa,
            tool_d=t.d, tool_sign=t.ca,
        )  # fmt: skip

    def solutions(self, P, a) -> list[tuple[float, ...]]:
        """DH thetas (rad) of every solution for TCP P and approach a (unit), both in the
        frame joint 1 turns in; no limits applied."""
        z5 = (self.tool_sign * a[0], self.tool_sign * a[1], self.tool_sign * a[2])
        L = self.tool_d
        W = (P[0] - L * z5[0], P[1] - L * z5[1], P[2] - L * z5[2])
        e1, e2 = perpendiculars(z5)
        n = PSI_SAMPLES
        xs = [-math.pi + 2.0 * math.pi * k / n for k in range(n + 1)]
        out = []
        for side in (0, 1, 2, 3):
            for tau in (1.0, -1.0):

                def f(psi, side=side, tau=tau):
                    r = self._at(W, z5, e1, e2, side, tau, psi, False)
                    return None if r is None else r[0]

                gx, gf = refined(f, xs, [f(x) for x in xs])
                for x0, f0, x1, f1 in brackets(f, gx, gf, 1e-13, FOLD_MM):
                    root = bracketed_root(f, x0, f0, x1, f1)
                    r = None if root is None else self._at(W, z5, e1, e2, side, tau, root)
                    if r is not None:
                        out.append(r[1])
        return out

    def _at(self, W, z5, e1, e2, side: int, tau: float, psi: float, full: bool = True):
        """(E(psi), thetas or None unless ``full``) on curve (side, tau), or None where
        theta1 has no solution."""
        c, s = math.cos(psi), math.sin(psi)
        z4 = (c * e1[0] + s * e2[0], c * e1[1] + s * e2[1], c * e1[2] + s * e2[2])
        x5 = _cross(z4, z5)
        x5 = (self.s5 * x5[0], self.s5 * x5[1], self.s5 * x5[2])
        d5, a5 = self.d5, self.a5
        o4 = tuple(W[i] - d5 * z4[i] - a5 * x5[i] for i in range(3))
        R = math.hypot(o4[0], o4[1])
        if R < 1e-12:
            return None
        beta = math.atan2(o4[1], o4[0])
        th1 = self._theta1(side, tau, R, beta, z4)
        if th1 is None:
            return None
        c1, sn1 = math.cos(th1), math.sin(th1)
        s1, h = self.s1, self.h
        dot = s1 * (z4[0] * sn1 - z4[1] * c1)
        nz = math.sqrt(max(0.0, 1.0 - dot * dot))
        if nz < 1e-9:
            return None
        x1 = (c1, sn1, 0.0)
        z1 = (s1 * sn1, -s1 * c1, 0.0)
        z3 = _cross(z1, z4)
        z3 = (tau * z3[0] / nz, tau * z3[1] / nz, tau * z3[2] / nz)
        x3 = _cross(z1, z3)
        x3 = (self.s3 * x3[0], self.s3 * x3[1], self.s3 * x3[2])
        x4 = _cross(z3, z4)
        x4 = (self.s4 * x4[0], self.s4 * x4[1], self.s4 * x4[2])
        a1, h, a3, d4, a4 = self.a1, self.h, self.a3, self.d4, self.a4
        p = (
            o4[0] - a1 * x1[0] - h * z1[0] - a3 * x3[0] - d4 * z3[0] - a4 * x4[0],
            o4[1] - a1 * x1[1] - h * z1[1] - a3 * x3[1] - d4 * z3[1] - a4 * x4[1],
            o4[2] - self.d1 - a3 * x3[2] - d4 * z3[2] - a4 * x4[2],
        )
        norm = math.sqrt(_dot(p, p))
        if norm < 1e-12:
            return None
        if not full:
            return norm - self.a2, None
        x2 = (p[0] / norm, p[1] / norm, p[2] / norm)
        th2 = math.atan2(_dot(x2, _cross(z1, x1)), _dot(x2, x1))
        th3 = math.atan2(_dot(x3, _cross(z1, x2)), _dot(x3, x2))
        th4 = math.atan2(_dot(x4, _cross(z3, x3)), _dot(x4, x3))
        th5 = math.atan2(_dot(x5, _cross(z4, x4)), _dot(x5, x4))
        return norm - self.a2, (th1, th2, th3, th4, th5)

    def _theta1(self, side: int, tau: float, R: float, beta: float, z4) -> float | None:
        """theta1 solving g(t) = s1 R sin(t - beta) - h + k4 n(t) = 0, n = |z1 x z4|, on
        curve ``side``: 0, 1 the two sides' roots by fixed-point steps on n then Newton; 2, 3
        the root on the side's half turn by bracketing (front: |t - beta| <= 90 degrees, where
        the sine is monotonic). They agree unless o4 passes within a few mm of joint 1's axis,
        where the a4 term can fold g and either may miss a root the other finds."""
        s1, h, k4 = self.s1, self.h, self.a4 * self.s4 * tau
        zx, zy = z4[0], z4[1]

        def g(t):
            dot = s1 * (zx * math.sin(t) - zy * math.cos(t))  # z4 . z1
            return s1 * R * math.sin(t - beta) - h + k4 * math.sqrt(max(0.0, 1.0 - dot * dot))

        if side >= 2:
            lo = beta - 0.5 * math.pi if side == 2 else beta + 0.5 * math.pi
            g0, g1 = g(lo), g(lo + math.pi)
            if (g0 > 0.0) == (g1 > 0.0) and g0 != 0.0 and g1 != 0.0:
                return None
            return bracketed_root(g, lo, g0, lo + math.pi, g1, tol=1e-14)
        nz = 1.0
        for _ in range(TH1_FIXED):  # the side's root by fixed-point steps on n, clipped ...
            k = max(-1.0, min(1.0, s1 * (h - k4 * nz) / R))
            t = beta + math.asin(k) if side == 0 else beta + math.pi - math.asin(k)
            dot = s1 * (zx * math.sin(t) - zy * math.cos(t))
            nz = math.sqrt(max(0.0, 1.0 - dot * dot))
        for _ in range(TH1_STEPS):  # ... then Newton (the fixed point converges slowly or not
            # at all where o4 passes close to joint 1's axis)
            c1, sn1 = math.cos(t), math.sin(t)
            dot = s1 * (zx * sn1 - zy * c1)
            nz = math.sqrt(max(0.0, 1.0 - dot * dot))
            dg = s1 * R * math.cos(t - beta)
            if nz > 1e-12:
                dg -= k4 * dot * s1 * (zx * c1 + zy * sn1) / nz
            if dg == 0.0:
                break
            step = g(t) / dg
            t -= step
            if abs(step) < 1e-13:
                break
        return t if abs(g(t)) <= 1e-9 else None
