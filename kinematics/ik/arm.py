"""Closed forms of the arm's shape: joint 1 a vertical yaw, joints 2 and 3 parallel pitches
perpendicular to it (twists +-90 and 0), then any two-joint wrist (roll, pitch) and tool.

In frame 1 (after the yaw) the TCP is ``R(t2) (a2, 0) + R(t2 + t3) v`` in the arm's plane
plus a constant lateral part ``d2 + v_z``, where v (and the approach u) are where the wrist
puts the TCP in frame 2 turned by t3: for a held roll both are linear in cos and sin of the
wrist pitch t5. So:

- position, wrist held: base yaw from atan2 (the plane offset laterally, the yaw also turned
  by 180 degrees), the elbow by the law of cosines: up to 4 solutions;
- position + pitch at a planar roll (the wrist pitch axis parallel to the shoulder's): the
  pitch fixes the in-plane direction of the tool, so the wrist's pitch axis point is known and
  the elbow is again the law of cosines: up to 8 (2 yaws x 2 tool directions x 2 elbows);
- position + pitch at another held roll: the pitch gives t2 + t3 in closed form for each t5
  and the shoulder closes the loop: a 1-D root in t5 on four curves.

Angles here are DH thetas in radians (``theta = scale * q + offset``).
"""

from __future__ import annotations

import math
from dataclasses import replace

from kinematics.chain import TWIST_0, TWIST_M90, TWIST_P90, Chain, Link, twist_kind
from kinematics.fk import step

IDENT = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
SNAP_DEG = 5.0  # a twist this close to a multiple of 90 degrees is ideal after calibration
PITCH_STEP = math.radians(7.5)  # wrist-pitch sample spacing bracketing the held-roll roots
EDGE_SAMPLES = 8  # between the last sample and an edge of the lateral reach
FOLD_NEAR = 0.5  # a fold is searched when the parabola's extremum is this near zero (of f)
ROOT_TOL = 1e-13  # rad: regula falsi stops


def _snap(lk: Link) -> Link | None:
    al = math.degrees(math.atan2(lk.sa, lk.ca))
    k = 90.0 * round(al / 90.0)
    if abs(al - k) > SNAP_DEG:
        return None
    ca, sa = round(math.cos(math.radians(k))), round(math.sin(math.radians(k)))
    return replace(lk, ca=float(ca), sa=float(sa), kind=twist_kind(k))


def ideal_chain(chain: Chain) -> Chain | None:
    """The chain with its twists snapped to multiples of 90 degrees and its base turned about
    z only, or None when it is not of this shape (5 joints, yaw then two parallel pitches)."""
    if len(chain.links) != 5:
        return None
    links = [_snap(lk) or lk for lk in chain.links]
    if links[0].kind not in (TWIST_P90, TWIST_M90) or links[1].kind != TWIST_0:
        return None
    b = chain.base
    yaw = math.atan2(b[3], b[0])
    if abs(b[8]) < math.cos(math.radians(SNAP_DEG)):
        return None
    c, s = math.cos(yaw), math.sin(yaw)
    base = (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, *b[9:12])
    tool = _snap(chain.tool) or chain.tool
    return Chain(base, tuple(links), tool)


def two_link(Dx: float, Dy: float, a: float, wx: float, wy: float, both: bool = False):
    """(t2, t3) with R(t2) ((a, 0) + R(t3) w) = D: the law of cosines, both elbows.
    ``both``: always two, out of reach the stretched or folded arm nearest D (twice)."""
    wn = math.hypot(wx, wy)
    if wn < 1e-12 or a == 0.0:
        return ()
    c = (Dx * Dx + Dy * Dy - a * a - wn * wn) / (2.0 * a * wn)
    if c > 1.0 or c < -1.0:
        if abs(c) > 1.0 + 1e-9 and not both:
            return ()
        c = max(-1.0, min(1.0, c))
    b = math.acos(c)
    g = math.atan2(wy, wx)
    base = math.atan2(Dy, Dx)
    out = []
    for e in (b, -b) if b > 0.0 or both else (b,):
        out.append((base - math.atan2(wn * math.sin(e), a + wn * c), e - g))
    return out


class Arm:
    """The closed forms for one ideal chain (see ideal_chain)."""

    def __init__(self, chain: Chain, keep=None):
        """``keep(t1, t2, t3, t5)``: False when a root there is not worth refining (the
        joints well outside their limits)."""
        self.keep = keep
        b = chain.base
        self.cb, self.sb, self.bp = b[0], b[3], b[9:12]
        l1, l2, l3, l4, l5 = chain.links
        self.links = chain.links
        self._wrists: dict = {}
        self.sigma = 1.0 if l1.kind == TWIST_P90 else -1.0
        self.a1, self.d1, self.a2, self.d2 = l1.a, l1.d, l2.a, l2.d
        self.m3 = step(IDENT, l3, 0.0)
        tail = step(step(IDENT, l5, 0.0), chain.tool, chain.tool.offset)
        self.t, self.zeta = tail[9:12], tail[6:9]
        # planar rolls: theta4 where the wrist pitch axis is +-z (the shoulder axis)
        f0, f1, f2 = (step(self.m3, l4, t)[8] for t in (0.0, math.pi / 2, math.pi))
        k0, kc = 0.5 * (f0 + f2), 0.5 * (f0 - f2)
        ks = f1 - k0
        self.planar = ()
        if abs(k0) < 1e-12 and abs(math.hypot(kc, ks) - 1.0) < 1e-12:
            t = math.atan2(ks, kc)
            self.planar = ((t, 1.0), (t + math.pi, -1.0))
        self.reach = (
            math.hypot(l2.a, l2.d)
            + math.dist(self.m3[9:12], (0, 0, 0))
            + sum(abs(lk.a) + abs(lk.d) for lk in (l4, l5, chain.tool))
        )

    # -------------------------------------------------------------- frames

    def to_local(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A base-frame point in the frame joint 1 turns in."""
        dx, dy = x - self.bp[0], y - self.bp[1]
        return self.cb * dx + self.sb * dy, self.cb * dy - self.sb * dx, z - self.bp[2]

    def may_reach(self, X: float, Y: float, Z: float) -> bool:
        """False when the point is farther from the circle of joint 2's origins than the
        longest the rest of the chain can stretch: out of reach, nothing to solve."""
        r = math.hypot(X, Y) - abs(self.a1)
        return r * r + (Z - self.d1) ** 2 <= (self.reach + 1e-6) ** 2

    def wrist(self, th4: float):
        """(v0, vc, vs, u0, uc, us): v = v0 + cos t5 vc + sin t5 vs, likewise u (the last
        rolls' kept: a jog or a line holds the roll)."""
        w = self._wrists.get(th4)
        if w is None:
            if len(self._wrists) > 64:
                self._wrists.clear()
            w = self._wrists[th4] = self._wrist(th4)
        return w

    def _wrist(self, th4: float):
        A = step(self.m3, self.links[3], th4)
        X, Y, Z, p = A[0:3], A[3:6], A[6:9], A[9:12]
        t0, t1, t2 = self.t
        z0, z1, z2 = self.zeta
        return (
            tuple(p[i] + t2 * Z[i] for i in range(3)),
            tuple(t0 * X[i] + t1 * Y[i] for i in range(3)),
            tuple(t0 * Y[i] - t1 * X[i] for i in range(3)),
            tuple(z2 * Z[i] for i in range(3)),
            tuple(z0 * X[i] + z1 * Y[i] for i in range(3)),
            tuple(z0 * Y[i] - z1 * X[i] for i in range(3)),
        )

    def _yaws(self, X, Y, lat, th1_near):
        """(t1, rho): the yaws putting the arm's plane (offset ``lat``) through (X, Y)."""
        h = X * X + Y * Y - lat * lat
        if h < 0.0:
            if h < -1e-9:
                return ()
            h = 0.0
        if X * X + Y * Y < 1e-18:  # on the yaw axis: any yaw, keep the one given
            return ((th1_near, 0.0),)
        rho = math.sqrt(h)
        at = math.atan2(Y, X)
        if rho == 0.0:
            return ((at - math.atan2(lat, 0.0), 0.0),)
        return ((at - math.atan2(lat, rho), rho), (at - math.atan2(lat, -rho), -rho))

    # -------------------------------------------------------------- position

    def position(self, X, Y, Z, th4, th5, th1_near=0.0, both: bool = False):
        """Thetas (t1, t2, t3) reaching the local point with the wrist at (t4, t5).
        ``both``: always 4 (2 yaws x 2 elbows), the nearest where out of reach."""
        v0, vc, vs = self.wrist(th4)[:3]
        c, s = math.cos(th5), math.sin(th5)
        vx, vy, vz = (v0[i] + c * vc[i] + s * vs[i] for i in range(3))
        sg = self.sigma
        Dy = sg * (Z - self.d1)
        out = []
        lat = -sg * (self.d2 + vz)
        yaws = self._yaws(X, Y, lat, th1_near)
        if both and len(yaws) < 2:  # the plane cannot pass through the point: nearest yaws
            at = math.atan2(Y, X)
            yaws = ((at - math.copysign(math.pi / 2, lat), 0.0),) * 2
        for th1, rho in yaws:
            for th2, th3 in two_link(rho - self.a1, Dy, self.a2, vx, vy, both):
                out.append((th1, th2, th3, th4, th5))
        return out

    # -------------------------------------------------------------- position + approach

    def dir_local(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        return self.cb * x + self.sb * y, self.cb * y - self.sb * x, z

    def wrist_for(self, th1, th2, th3, a):
        """(t4, t5) pairs turning the tool's z onto the local direction a with the arm at
        (t1, t2, t3): the pitch axis must make the tool's constant angle with a (two rolls),
        then the pitch turns the tool onto it."""
        l1, l2, l3, l4, _l5 = self.links
        f = step(step(step(IDENT, l1, th1), l2, th2), l3, th3)
        a3 = (f[0] * a[0] + f[1] * a[1] + f[2] * a[2],
              f[3] * a[0] + f[4] * a[1] + f[5] * a[2],
              f[6] * a[0] + f[7] * a[1] + f[8] * a[2])  # fmt: skip
        wy, wz = -l4.sa, l4.ca  # the pitch axis in frame 3 at theta4 = 0 is (0, wy, wz)
        A, B = a3[1] * wy, -a3[0] * wy  # a3 . Rz(t4) w = A cos t4 + B sin t4 + a3z wz
        h = math.hypot(A, B)
        if h < 1e-12:
            return ()
        c = (self.zeta[2] - a3[2] * wz) / h
        if abs(c) > 1.0:
            if abs(c) > 1.0 + 1e-9:
                return ()
            c = math.copysign(1.0, c)
        g, d = math.atan2(B, A), math.acos(c)
        out = []
        for th4 in (g + d, g - d):
            f4 = step(f, l4, th4)
            x = f4[0] * a[0] + f4[1] * a[1] + f4[2] * a[2]
            y = f4[3] * a[0] + f4[4] * a[1] + f4[5] * a[2]
            out.append((th4, math.atan2(y, x) - math.atan2(self.zeta[1], self.zeta[0])))
        return out

    def approach(self, X, Y, Z, a, wrists, th1_near=0.0, keep=None, iters: int = 4):
        """Approximate thetas for the local point and direction a: tracks alternating the
        arm from the position (closed form, wrist held) and the wrist from the approach
        (closed form, arm held), from the wrist (t4, t5), one per arm branch and wrist
        branch, from each start ``wrists``. The map contracts (the wrist's offsets are short)
        but only linearly, so a few rounds give starts for Newton; ``keep(thetas)`` drops a
        track after its second round."""
        tracks = [(k, j, w) for w in wrists for k in range(4) for j in range(2)]
        out = []
        for n in range(iters):
            nxt, arms_at, wrists_at = [], {}, {}  # tracks on the same wrist / arm share these
            for k, j, w in tracks:
                arms = arms_at.get(w)
                if arms is None:
                    arms = arms_at[w] = self.position(X, Y, Z, w[0], w[1], th1_near, both=True)
                if len(arms) != 4:
                    continue
                th = arms[k]
                ws = wrists_at.get(th)
                if ws is None:
                    ws = wrists_at[th] = self.wrist_for(th[0], th[1], th[2], a)
                if len(ws) != 2:
                    continue
                w = ws[j]
                if n == 1 and keep is not None and not keep(th):
                    continue
                nxt.append((k, j, w))
                if n == iters - 1:
                    out.append((th[0], th[1], th[2], w[0], w[1]))
            tracks = nxt
        return out

    # -------------------------------------------------------------- position + pitch

    def pitch_planar(self, X, Y, Z, se, th4, kappa, th1_near=0.0):
        """Thetas at the planar roll th4 (kappa: the sign of its pitch axis) for pitch sine se."""
        v0, vc, _vs, _u0, uc, _us = self.wrist(th4)
        m = math.hypot(uc[0], uc[1])
        sg = self.sigma
        k = sg * se / m
        if abs(k) > 1.0:
            if abs(k) > 1.0 + 1e-12:
                return []
            k = math.copysign(1.0, k)
        a0, g = math.asin(k), math.atan2(uc[1], uc[0])
        Dy = sg * (Z - self.d1)
        out = []
        for th1, rho in self._yaws(X, Y, -sg * (self.d2 + v0[2]), th1_near):
            for psi in (a0, math.pi - a0):
                big = psi - g  # t2 + t3 + kappa t5
                cb, sb = math.cos(big), math.sin(big)
                Qx = rho - self.a1 - (cb * vc[0] - sb * vc[1])
                Qy = Dy - (sb * vc[0] + cb * vc[1])
                for th2, th3 in two_link(Qx, Qy, self.a2, v0[0], v0[1]):
                    out.append((th1, th2, th3, th4, kappa * (big - th2 - th3)))
        return out

    def _pitch_curves(self, X, Y, Z, se, W, th5, r2, full: bool = False, only: int = -1):
        """The four curves' values at t5 (None where undefined); ``full``: per curve also
        what rebuilds the arm at a root (lat, rho, phi, w); ``only``: curve ``only``'s value
        alone (a float). No trigonometry past t5's: the tool direction's two angles come from
        asin's sine and cosine directly. Curve b: rho = +-sqrt(h) (b // 2), phi (b % 2)."""
        v0, vc, vs, u0, uc, us = W
        c, s = math.cos(th5), math.sin(th5)
        ux, uy = u0[0] + c * uc[0] + s * us[0], u0[1] + c * uc[1] + s * us[1]
        m2 = ux * ux + uy * uy
        sg = self.sigma
        lat = -sg * (self.d2 + v0[2] + c * vc[2] + s * vs[2])
        h = r2 - lat * lat
        if m2 < 1e-24 or h < 0.0:
            if m2 < 1e-24 or h < -1e-9:
                return None
            h = 0.0
        m = math.sqrt(m2)
        k = sg * se / m
        if k > 1.0 or k < -1.0:
            if k > 1.0 + 1e-9 or k < -1.0 - 1e-9:
                return None
            k = 1.0 if k > 0.0 else -1.0  # at an edge of the domain
        ck = math.sqrt(1.0 - k * k)
        ux, uy = ux / m, uy / m
        vx, vy = v0[0] + c * vc[0] + s * vs[0], v0[1] + c * vc[1] + s * vs[1]
        sq = math.sqrt(h)
        Dy = sg * (Z - self.d1)
        a1, a2sq = self.a1, self.a2 * self.a2
        # phi = asin(k) - beta and pi - asin(k) - beta, beta the angle of u: (cos, sin)
        if only >= 0:
            cp, sp = (ck * ux + k * uy, k * ux - ck * uy) if only % 2 == 0 else (
                k * uy - ck * ux, k * ux + ck * uy)  # fmt: skip
            wx = (sq if only < 2 else -sq) - a1 - (cp * vx - sp * vy)
            wy = Dy - (sp * vx + cp * vy)
            return wx * wx + wy * wy - a2sq
        c1, s1 = ck * ux + k * uy, k * ux - ck * uy
        c2, s2 = k * uy - ck * ux, k * ux + ck * uy
        x1, x2 = c1 * vx - s1 * vy, c2 * vx - s2 * vy
        y1, y2 = Dy - (s1 * vx + c1 * vy), Dy - (s2 * vx + c2 * vy)
        yy1, yy2 = y1 * y1 - a2sq, y2 * y2 - a2sq
        xp, xm = sq - a1, -sq - a1
        if not full:
            return ((xp - x1) ** 2 + yy1, (xp - x2) ** 2 + yy2,
                    (xm - x1) ** 2 + yy1, (xm - x2) ** 2 + yy2)  # fmt: skip
        vals = []
        for rho, Dx in ((sq, xp), (-sq, xm)):
            for cp, sp, px, wy in ((c1, s1, x1, y1), (c2, s2, x2, y2)):
                wx = Dx - px
                vals.append((wx * wx + wy * wy - a2sq, lat, rho, math.atan2(sp, cp), wx, wy))
        return vals

    def pitch_held(self, X, Y, Z, se, th4, t5_range, th1_near=0.0):
        """Thetas with the roll held at th4: every sign change of the four curves over the
        part of ``t5_range`` where the pitch can be met (closed form: the tool's lateral
        component within cos(pitch)), sampled every PITCH_STEP with that part's edges (where
        the two tool directions of a yaw meet), refined by regula falsi."""
        W = self.wrist(th4)
        r2 = X * X + Y * Y
        out = []
        for lo, hi in self._pitch_domain(W, se, *t5_range):
            n = max(3, math.ceil((hi - lo) / PITCH_STEP) + 1)
            prev = last = before = None  # the last defined sample; the last sample's t
            for i in range(n):
                t = lo + (hi - lo) * i / (n - 1)
                cur = self._pitch_curves(X, Y, Z, se, W, t, r2)
                if (cur is None) != (prev is None) and last is not None:
                    # the lateral reach (near the yaw axis) ends between: its edge is a sample
                    edge = self._edge(
                        X, Y, Z, se, W, r2, *((last, t) if cur is None else (t, last))
                    )
                    if edge is not None:  # sqrt-like at the edge: samples closing in on it
                        a, e = (prev or edge)[0], edge[0]
                        for k in range(1, EDGE_SAMPLES + 1):
                            te = e - (e - a) * (1.0 - k / EDGE_SAMPLES) ** 2
                            ce = edge[1] if k == EDGE_SAMPLES else self._pitch_curves(
                                X, Y, Z, se, W, te, r2)  # fmt: skip
                            if ce is not None:
                                cur_e = (te, ce)
                                self._bracket(X, Y, Z, se, W, r2, prev, cur_e, out, before)
                                before, prev = prev, cur_e
                if cur is not None:
                    self._bracket(X, Y, Z, se, W, r2, prev, (t, cur), out, before)
                before = prev if cur is not None else None
                prev, last = (None if cur is None else (t, cur)), t
        return [(*self._yaw_of(X, Y, lat, rho, th1_near), th2, th3, th4, t5)
                for t5, lat, rho, th2, th3 in out]  # fmt: skip

    def _bracket(self, X, Y, Z, se, W, r2, prev, cur, out, before=None):
        """Roots between the samples prev and cur (t, curves) on each curve, and where the
        sample before prev, prev and cur show a fold (|f| smallest at prev, the parabola
        through them reaching zero): returns cur."""
        if prev is None:
            return cur
        for b in range(4):
            fa, fb = prev[1][b], cur[1][b]
            if fa == 0.0 or (fa < 0.0) != (fb < 0.0):
                root = self._refine(X, Y, Z, se, W, r2, b, prev[0], fa, cur[0], fb)
                if root is not None:
                    out.append(root)
            elif before is not None:
                f0 = before[1][b]
                if (f0 < 0.0) == (fa < 0.0) and abs(fa) < abs(f0) and abs(fa) < abs(fb):
                    self._fold(X, Y, Z, se, W, r2, b, before[0], f0, prev[0], fa, cur[0], fb, out)
        return cur

    def _fold(self, X, Y, Z, se, W, r2, b, t0, f0, t1, f1, t2, f2, out):
        """Golden-section search for |f|'s minimum on curve b in [t0, t2] when the parabola
        through the three samples reaches zero; its roots (or the touching point) if any."""
        d0, d2 = (f0 - f1) / (t0 - t1), (f2 - f1) / (t2 - t1)
        curv = (d2 - d0) / (t2 - t0)
        if curv == 0.0:
            return
        tv = 0.5 * (t0 + t1) - d0 / (2.0 * curv)
        pred = f1 + d0 * (tv - t1) + curv * (tv - t1) * (tv - t0)
        if (pred < 0.0) == (f1 < 0.0) and abs(pred) > FOLD_NEAR * abs(f1):
            return
        sign = 1.0 if f1 > 0.0 else -1.0
        g = 0.5 * (math.sqrt(5.0) - 1.0)
        a, c = t0, t2
        for _ in range(60):
            x1, x2 = c - g * (c - a), a + g * (c - a)
            v1 = self._pitch_curves(X, Y, Z, se, W, x1, r2)
            v2 = self._pitch_curves(X, Y, Z, se, W, x2, r2)
            if v1 is None or v2 is None:
                return
            if sign * v1[b] < sign * v2[b]:
                c = x2
            else:
                a = x1
            if c - a < 1e-13:
                break
        tm = 0.5 * (a + c)
        vm = self._pitch_curves(X, Y, Z, se, W, tm, r2, True)
        if vm is None:
            return
        fm = vm[b][0]
        if (fm < 0.0) != (f1 < 0.0):
            for ta, fa_, tb, fb_ in ((t0, f0, tm, fm), (tm, fm, t2, f2)):
                root = self._refine(X, Y, Z, se, W, r2, b, ta, fa_, tb, fb_)
                if root is not None:
                    out.append(root)
        elif abs(fm) < 1e-7:  # touching zero (mm^2: ~1e-9 mm off)
            _f, lat, rho, phi, wx, wy = vm[b]
            th2 = math.atan2(wy, wx)
            out.append((tm, lat, rho, th2, phi - th2))

    def _edge(self, X, Y, Z, se, W, r2, t_in, t_out):
        """Bisection to the last defined sample between a defined t_in and an undefined t_out."""
        best = None
        for _ in range(50):
            t = 0.5 * (t_in + t_out)
            cur = self._pitch_curves(X, Y, Z, se, W, t, r2)
            if cur is None:
                t_out = t
            else:
                t_in, best = t, (t, cur)
            if abs(t_out - t_in) < 1e-14:
                break
        return best

    def _pitch_domain(self, W, se, lo, hi):
        """The intervals of [lo, hi] (wrist-pitch thetas) where |u_z| <= cos(pitch)."""
        u0z, ucz, usz = W[3][2], W[4][2], W[5][2]
        ce = math.sqrt(max(0.0, 1.0 - se * se))
        A = math.hypot(ucz, usz)
        if A < 1e-12:
            return [(lo, hi)] if abs(u0z) <= ce + 1e-12 else []
        mu = math.atan2(usz, ucz)
        c_hi, c_lo = (ce - u0z) / A, (-ce - u0z) / A  # cos(t - mu) within [c_lo, c_hi]
        if c_hi < -1.0 or c_lo > 1.0:
            return []
        a1 = math.acos(min(1.0, c_hi))
        a2 = math.acos(max(-1.0, c_lo))
        out = []
        for x0, x1 in ((a1, a2), (-a2, -a1)):
            for k in (-1, 0, 1):
                s0, s1 = x0 + mu + k * math.tau, x1 + mu + k * math.tau
                s0, s1 = max(s0, lo), min(s1, hi)
                if s0 <= s1:
                    out.append((s0, s1))
        out.sort()
        merged = []
        for iv in out:  # the two arcs touch where cos(t - mu) = 1 or -1
            if merged and iv[0] <= merged[-1][1] + 1e-15:
                merged[-1] = (merged[-1][0], max(merged[-1][1], iv[1]))
            else:
                merged.append(iv)
        return merged

    def _yaw_of(self, X, Y, lat, rho, th1_near):
        if X * X + Y * Y < 1e-18:
            return (th1_near,)
        return (math.atan2(Y, X) - math.atan2(lat, rho),)

    def _refine(self, X, Y, Z, se, W, r2, b, ta, fa, tb, fb):
        """Illinois regula falsi on curve b between ta and tb; None when the arm there is
        well outside the limits (``self.keep``) or the curve ends."""
        if self.keep is not None:
            end = self._pitch_curves(X, Y, Z, se, W, tb, r2, True)
            if end is None or not self.keep(self._arm_at(X, Y, end[b], tb)):
                return None
        side = 0
        t = tb
        for _ in range(60):
            t = tb - fb * (tb - ta) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
            f = self._pitch_curves(X, Y, Z, se, W, t, r2, only=b)
            if f is None:
                return None
            if abs(f) < 1e-11 or abs(tb - ta) < ROOT_TOL:
                break
            if (f < 0.0) == (fb < 0.0):
                tb, fb = t, f
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                ta, fa = t, f
                if side == 1:
                    fb *= 0.5
                side = 1
        _f, lat, rho, phi, wx, wy = self._pitch_curves(X, Y, Z, se, W, t, r2, True)[b]
        th2 = math.atan2(wy, wx)
        return t, lat, rho, th2, phi - th2

    def _arm_at(self, X, Y, branch, t5):
        """(t1, t2, t3, t5) from a full curve value."""
        _f, lat, rho, phi, wx, wy = branch
        th2 = math.atan2(wy, wx)
        return (self._yaw_of(X, Y, lat, rho, 0.0)[0], th2, phi - th2, t5)


def q_of(link: Link, theta: float, centre: float) -> float:
    """The joint angle (degrees) for a theta, wrapped to within 180 degrees of ``centre``."""
    q = (theta - link.offset) / link.scale
    return centre + (q - centre + 180.0) % 360.0 - 180.0
