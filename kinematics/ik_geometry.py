"""Closed-form pieces of the IK, valid when the chain has the shipped arm's structure.

Structure required (checked by ``ArmGeometry.from_chain``): joint 1 twisted +-90 degrees to
joint 2, joints 2 and 3 parallel (twist 0). Then, for any fixed point ``w`` given in frame 3
(the TCP or the wrist centre for fixed wrist angles), placing it at a target is a planar
two-link problem after one base rotation: up to 4 solutions (shoulder front/back x elbow
up/down). The wrist (joints 4, 5) aims a fixed tool direction: up to 2 solutions.
All angles here are DH thetas in radians; ``ArmGeometry.q_from_theta`` converts to joint
degrees within the limits' turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from math import atan2, cos, hypot, sin, sqrt

from kinematics.chain import TWIST_0, TWIST_M90, TWIST_P90, Chain
from kinematics.codegen import compile_chain

TAU = 2.0 * math.pi


def limit_excess(ths, conv) -> float:
    """Degrees by which joints at DH thetas ``ths`` lie outside their limits: the worst one,
    0 when all are inside. ``conv``: per joint (theta offset, theta per degree, limits'
    centre, lower, upper limit), one entry per theta checked (extra thetas are ignored)."""
    worst = 0.0
    for i, (off, k, c, lo, hi) in enumerate(conv):  # no zip(strict): runs ~10x per solve
        q = (ths[i] - off) / k
        q = c + (q - c + 180.0) % 360.0 - 180.0
        e = lo - q if q < lo else q - hi
        if e > worst:
            worst = e
    return worst


@dataclass(frozen=True)
class ArmGeometry:
    base_r: tuple[float, ...]  # base rotation, row-major
    base_p: tuple[float, float, float]
    sigma1: float  # sin(alpha1): +1 or -1
    a1: float
    d1: float
    a2: float
    d2: float
    a3: float
    d3: float
    ca3: float
    sa3: float
    ca4: float
    sa4: float
    wrist_links: tuple[float, float, float, float]  # a4, d4, a5, d5: the wrist centre offsets
    b: tuple[float, float, float]  # tool approach in the frame after Rz(theta5), before alpha5
    tool_length: float | None  # TCP = wrist centre + tool_length * approach, when so
    scale: tuple[float, ...]
    offset: tuple[float, ...]
    centre: tuple[float, ...]  # middle of each joint's limits (degrees)
    tcp3: object  # (q4, q5) degrees -> TCP position in frame 3
    o5_3: object  # (q4, q5) degrees -> frame-5 origin (wrist centre) in frame 3

    @staticmethod
    def from_chain(chain: Chain, limits) -> ArmGeometry | None:
        """None when the chain lacks the structure (the numerical solver then does it all)."""
        l1, l2, l3, l4, l5 = chain.links
        if l1.kind not in (TWIST_P90, TWIST_M90) or l2.kind != TWIST_0:
            return None
        t = chain.tool
        ct, st = math.cos(t.offset), math.sin(t.offset)
        g = (st * t.sa, -ct * t.sa, t.ca)  # Rz(theta_t) Rx(alpha_t) z
        b = (g[0], l5.ca * g[1] - l5.sa * g[2], l5.sa * g[1] + l5.ca * g[2])
        tp = (t.a * ct, t.a * st, t.d)  # TCP offset in frame 5
        length = tp[0] * g[0] + tp[1] * g[1] + tp[2] * g[2]
        off = math.dist(tp, (length * g[0], length * g[1], length * g[2]))
        return ArmGeometry(
            base_r=chain.base[:9],
            base_p=chain.base[9:12],
            sigma1=l1.sa,
            a1=l1.a,
            d1=l1.d,
            a2=l2.a,
            d2=l2.d,
            a3=l3.a,
            d3=l3.d,
            ca3=l3.ca,
            sa3=l3.sa,
            ca4=l4.ca,
            sa4=l4.sa,
            wrist_links=(l4.a, l4.d, l5.a, l5.d),
            b=b,
            tool_length=length if off < 1e-9 else None,
            scale=tuple(lk.scale for lk in chain.links),
            offset=tuple(lk.offset for lk in chain.links),
            centre=tuple(0.5 * (lo + hi) for lo, hi in limits),
            tcp3=compile_chain(chain, start=3, position_only=True),
            o5_3=compile_chain(chain, start=3, tool=False, position_only=True),
        )

    # ------------------------------------------------------------------ frames

    def to_base(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A world point into the frame joint 1 turns in (undo the fixed base transform)."""
        r, p = self.base_r, self.base_p
        x, y, z = x - p[0], y - p[1], z - p[2]
        return (
            r[0] * x + r[3] * y + r[6] * z,
            r[1] * x + r[4] * y + r[7] * z,
            r[2] * x + r[5] * y + r[8] * z,
        )

    def dir_to_base(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        r = self.base_r
        return (
            r[0] * x + r[3] * y + r[6] * z,
            r[1] * x + r[4] * y + r[7] * z,
            r[2] * x + r[5] * y + r[8] * z,
        )

    def dir_to_frame3(self, v, th1: float, th23: float) -> tuple[float, float, float]:
        """A direction given in the base(joint-1) frame, expressed in frame 3."""
        c, s = math.cos(th1), math.sin(th1)
        x, y, z = c * v[0] + s * v[1], c * v[1] - s * v[0], v[2]
        sg = self.sigma1
        x, y, z = x, sg * z, -sg * y  # Rx(sigma1 * 90)^T
        c, s = math.cos(th23), math.sin(th23)
        x, y = c * x + s * y, c * y - s * x
        return (x, self.ca3 * y + self.sa3 * z, self.ca3 * z - self.sa3 * y)

    # ------------------------------------------------------------------ arm (joints 1-3)

    def link3(self, w) -> tuple[float, float, float]:
        """Point w (frame 3) seen from joint 3's axis: the planar link vector (vx, vy) in the
        arm plane and the height h off that plane (constant: joints 2, 3 are parallel)."""
        wx, wy, wz = w
        return (
            self.a3 + wx,
            self.ca3 * wy - self.sa3 * wz,
            self.d2 + self.d3 + self.sa3 * wy + self.ca3 * wz,
        )

    def arm(self, X: float, Y: float, Z: float, w, branch: int, clamp: bool = False):
        """(theta1, theta2, theta3, |sin elbow|) putting point w (frame 3) at (X, Y, Z) (base
        frame), or None; a small |sin elbow| means a (nearly) stretched or folded arm, where
        rounding costs accuracy (0 when clamped). branch bit 0: shoulder back-reach, bit 1:
        elbow sign. With ``clamp`` an unreachable point gets the nearest stretched/folded arm
        instead of None (iterations use it while the wrist offset is still a guess)."""
        vx, vy, h = self.link3(w)
        rho2 = X * X + Y * Y - h * h
        clamped = rho2 < 0.0
        if clamped:
            if not clamp:
                return None
            rho2 = 0.0
        r = math.sqrt(rho2)
        if branch & 1:
            r = -r
        sg = self.sigma1
        sgh = sg * h
        # differences of angles as one atan2 each: atan2(Y, X) - atan2(-sg h, r), ...
        th1 = math.atan2(Y * r + sgh * X, X * r - sgh * Y)
        x1 = r - self.a1
        y1 = sg * (Z - self.d1)
        a2 = self.a2
        L2 = vx * vx + vy * vy
        L = math.sqrt(L2)
        cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L)
        if cg > 1.0 or cg < -1.0:
            if abs(cg) > 1.0 + 1e-12 and not clamp:
                return None
            cg = 1.0 if cg > 0 else -1.0
        sgm = math.sqrt(1.0 - cg * cg)
        if branch & 2:
            sgm = -sgm
        th3 = math.atan2(sgm * vx - cg * vy, cg * vx + sgm * vy)  # (sgm, cg) minus (vy, vx)
        c2, s2 = a2 + L * cg, L * sgm
        th2 = math.atan2(y1 * c2 - x1 * s2, x1 * c2 + y1 * s2)  # (y1, x1) minus (s2, c2)
        return th1, th2, th3, 0.0 if clamped else abs(sgm)

    def reach_margin(self, X: float, Y: float, Z: float, w, back: int) -> float:
        """How far inside the reach of ``arm`` (shoulder side ``back``, bit 0 of its branch)
        putting w at (X, Y, Z) is: 1 - |cos elbow| when reachable (> 0), negative outside;
        continuous, for searching where the reachable region begins."""
        vx, vy, h = self.link3(w)
        rho2 = X * X + Y * Y - h * h
        r = math.sqrt(max(rho2, 0.0))
        if back:
            r = -r
        x1, y1 = r - self.a1, self.sigma1 * (Z - self.d1)
        L2 = vx * vx + vy * vy
        L = math.sqrt(L2)
        m = 1.0 - abs((x1 * x1 + y1 * y1 - self.a2 * self.a2 - L2) / (2.0 * self.a2 * L))
        return m if rho2 >= 0.0 else min(m, 0.0) - math.sqrt(-rho2) / L

    def arm_all_q(self, X: float, Y: float, Z: float, w, limits):
        """Every branch of ``arm`` as joint degrees (q1, q2, q3, |sin elbow|), only those
        inside ``limits`` (3 (lo, hi) pairs): the shared terms are computed once (fast path of
        the position-only IK)."""
        vx, vy, h = self.link3(w)
        rho2 = X * X + Y * Y - h * h
        if rho2 < 0.0:
            return []
        r0 = math.sqrt(rho2)
        sg = self.sigma1
        base = math.atan2(Y, X)
        y1 = sg * (Z - self.d1)
        a2 = self.a2
        L2 = vx * vx + vy * vy
        L = math.sqrt(L2)
        phi = math.atan2(vy, vx)
        (l1, h1), (l2, h2), (l3, h3) = limits[:3]
        c1, c2, c3 = self.centre[:3]
        (k1, k2, k3), (o1, o2, o3) = self.scale[:3], self.offset[:3]
        out = []
        for r in (r0, -r0) if r0 else (r0,):
            q1 = (base - math.atan2(-sg * h, r) - o1) / k1
            q1 = c1 + (q1 - c1 + 180.0) % 360.0 - 180.0
            if q1 < l1 - 1e-9 or q1 > h1 + 1e-9:
                continue
            x1 = r - self.a1
            cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L)
            if cg > 1.0 or cg < -1.0:
                if abs(cg) > 1.0 + 1e-12:
                    continue
                cg = 1.0 if cg > 0 else -1.0
            s0 = math.sqrt(1.0 - cg * cg)
            e = math.atan2(y1, x1)
            for sgm in (s0, -s0) if s0 else (s0,):
                q3 = (math.atan2(sgm, cg) - phi - o3) / k3
                q3 = c3 + (q3 - c3 + 180.0) % 360.0 - 180.0
                if q3 < l3 - 1e-9 or q3 > h3 + 1e-9:
                    continue
                q2 = (e - math.atan2(L * sgm, a2 + L * cg) - o2) / k2
                q2 = c2 + (q2 - c2 + 180.0) % 360.0 - 180.0
                if q2 < l2 - 1e-9 or q2 > h2 + 1e-9:
                    continue
                out.append((
                    min(h1, max(l1, q1)), min(h2, max(l2, q2)), min(h3, max(l3, q3)), s0
                ))  # fmt: skip
        return out

    # ------------------------------------------------------------------ wrist (joints 4, 5)

    def wrist(self, a3, branch: int, th4_prev: float):
        """(theta4, theta5) aiming the tool along a3 (unit, frame 3), or None.
        Near the wrist singularity theta4 is kept at th4_prev."""
        bx, by, bz = self.b
        ca4, sa4 = self.ca4, self.sa4
        if ca4 == 0.0 and abs(bz) < 1e-15:
            # the shipped arm's structure: joint 5 at 90 degrees to joint 4 and the tool
            # approach at 90 degrees to joint 5. Then a3 = Rz(th4) (u, 0, sa4 v) with
            # (u, v) = Rz(th5) (bx, by): u = +-|a3_xy| and v = a3_z / sa4 are both exact,
            # no acos near the singularity
            u = math.hypot(a3[0], a3[1])
            if branch:
                u = -u
            th5 = math.atan2(a3[2] * sa4, u) - math.atan2(by, bx)
            if abs(u) < 1e-12:
                return th4_prev, th5
            return math.atan2(a3[1], a3[0]) - math.atan2(0.0, u), th5
        k1, k2 = sa4 * bx, sa4 * by
        rr = math.hypot(k1, k2)
        if rr < 1e-12:
            return None
        cc = (a3[2] - ca4 * bz) / rr
        if cc > 1.0 or cc < -1.0:
            if abs(cc) > 1.0 + 1e-12:
                return None
            cc = 1.0 if cc > 0 else -1.0
        psi = math.atan2(k1, k2)
        d = math.acos(cc)
        th5 = psi - d if branch else psi + d
        c5, s5 = math.cos(th5), math.sin(th5)
        u, v = c5 * bx - s5 * by, s5 * bx + c5 * by
        wx, wy = u, ca4 * v - sa4 * bz
        if math.hypot(wx, wy) < 1e-9 or math.hypot(a3[0], a3[1]) < 1e-9:
            return th4_prev, th5
        return math.atan2(a3[1], a3[0]) - math.atan2(wy, wx), th5

    def approach3(self, th4: float, th5: float) -> tuple[float, float, float]:
        """Tool approach direction in frame 3 for wrist thetas."""
        bx, by, bz = self.b
        c5, s5 = math.cos(th5), math.sin(th5)
        u, v = c5 * bx - s5 * by, s5 * bx + c5 * by
        wx, wy, wz = u, self.ca4 * v - self.sa4 * bz, self.sa4 * v + self.ca4 * bz
        c4, s4 = math.cos(th4), math.sin(th4)
        return (c4 * wx - s4 * wy, s4 * wx + c4 * wy, wz)

    def approach_map(self, X, Y, Z, ab, arm_branch: int, wrist_branch: int, th4, th5):
        """One pass of the position + approach iteration: wrist centre for (th4, th5) ->
        arm thetas (clamped) -> wrist thetas aiming the tool along ab. (arm, wrist or None)."""
        w = self.o5_3(
            (th4 - self.offset[3]) / self.scale[3], (th5 - self.offset[4]) / self.scale[4]
        )
        th = self.arm(X, Y, Z, w, arm_branch, True)
        return th, self.wrist(self.dir_to_frame3(ab, th[0], th[1] + th[2]), wrist_branch, th4)

    def approach_map_both(self, X, Y, Z, ab, arm_branch: int, th4, th5):
        """``approach_map`` for both wrist branches: (arm, (wrist 0 or None, wrist 1 or None))."""
        if not self.simple_wrist:
            th = self.arm(X, Y, Z, self.o5_3(
                (th4 - self.offset[3]) / self.scale[3], (th5 - self.offset[4]) / self.scale[4]
            ), arm_branch, True)  # fmt: skip
            a3 = self.dir_to_frame3(ab, th[0], th[1] + th[2])
            return th, (self.wrist(a3, 0, th4), self.wrist(a3, 1, th4))
        th, (t4, t5) = self.approach_map_fast(X, Y, Z, ab, arm_branch, 0, th4, th5)
        # the other branch flips u: theta5 mirrors about the tool's offset angle, theta4 turns
        # half a turn (unless at the singularity, where it is kept)
        phi = self._fast[-1]
        # at the singularity (u = 0: theta5 + phi = +-90 degrees) theta4 was kept; that t4
        # equals th4 alone does not tell (atan2 may return th4 itself, e.g. -0.0)
        singular = t4 == th4 and abs(math.cos(t5 + phi)) < 1e-11
        t4b = t4 if singular else t4 - math.pi
        return th, ((t4, t5), (t4b, math.pi - t5 - 2.0 * phi))

    @cached_property
    def simple_wrist(self) -> bool:
        """Joint 5 at 90 degrees to joint 4 and the approach at 90 degrees to joint 5."""
        return self.ca4 == 0.0 and abs(self.b[2]) < 1e-15

    @cached_property
    def _fast(self) -> tuple:
        """The constants of ``approach_map_fast`` in one tuple (one lookup per call)."""
        return (
            *self.wrist_links, self.ca3, self.sa3, self.sigma1, self.a1, self.d1, self.a2,
            self.a3, self.d2 + self.d3, self.sa4, math.atan2(self.b[1], self.b[0]),
        )  # fmt: skip

    def approach_map_fast(self, X, Y, Z, ab, arm_branch: int, wrist_branch: int, th4, th5):
        """``approach_map`` in one function (the IK's inner loop: calls and tuples cost more
        than the arithmetic), for ``simple_wrist`` structures: the same arm, frame change and
        wrist formulas inlined. Returns ((th1, th2, th3, |sin elbow|), (th4', th5'))."""
        a4, d4, a5, d5, ca3, sa3, sg, a1, d1, a2, a3, d23, sa4, phi = self._fast
        # the wrist centre (``o5_3``) for thetas: o4 + R4 (a5 c5, a5 s5, d5), R4 = Rz Rx(alpha4)
        # with cos(alpha4) = 0 (simple_wrist)
        c4, s4 = cos(th4), sin(th4)
        r5 = a4 + a5 * cos(th5)
        t5 = a5 * sin(th5)
        wx, wy, wz = r5 * c4 + d5 * sa4 * s4, r5 * s4 - d5 * sa4 * c4, d4 + t5 * sa4
        vx, vy = a3 + wx, ca3 * wy - sa3 * wz
        h = d23 + sa3 * wy + ca3 * wz
        rho2 = X * X + Y * Y - h * h
        clamped = rho2 < 0.0
        r = 0.0 if clamped else sqrt(rho2)
        if arm_branch & 1:
            r = -r
        sgh = sg * h
        cx, cy = X * r - sgh * Y, Y * r + sgh * X
        x1, y1 = r - a1, sg * (Z - d1)
        L2 = vx * vx + vy * vy
        L = sqrt(L2)
        cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L)
        if cg > 1.0 or cg < -1.0:
            cg = 1.0 if cg > 0 else -1.0
        sgm = sqrt(1.0 - cg * cg)
        if arm_branch & 2:
            sgm = -sgm
        th3 = atan2(sgm * vx - cg * vy, cg * vx + sgm * vy)
        c2, s2 = a2 + L * cg, L * sgm
        th2 = atan2(y1 * c2 - x1 * s2, x1 * c2 + y1 * s2)
        # dir_to_frame3(ab, th1, th2 + th3), cos/sin th1 straight from its atan2 arguments
        n = hypot(cx, cy)
        if n > 1e-100:
            c, s = cx / n, cy / n
        else:  # (nearly) on joint 1's axis: cx, cy zero or subnormal, their ratios inexact;
            # th1 = atan2(cy, cx) as returned below (atan2(+-0, +-0) is 0 or +-pi)
            t1 = atan2(cy, cx)
            c, s = cos(t1), sin(t1)
        v0, v1, v2 = ab
        x, y = c * v0 + s * v1, c * v1 - s * v0
        y, z = sg * v2, -sg * y
        t23 = th2 + th3
        c, s = cos(t23), sin(t23)
        x, y = c * x + s * y, c * y - s * x
        e1, e2 = ca3 * y + sa3 * z, ca3 * z - sa3 * y
        # wrist (the simple_wrist branch)
        u = hypot(x, e1)
        if wrist_branch:
            u = -u
        th4n = th4 if -1e-12 < u < 1e-12 else atan2(e1, x) - atan2(0.0, u)
        return (atan2(cy, cx), th2, th3, 0.0 if clamped else abs(sgm)), (
            th4n, atan2(e2 * sa4, u) - phi
        )  # fmt: skip

    # ------------------------------------------------------------------ conversions

    def q_from_theta(self, i: int, th: float) -> float:
        """DH theta (rad) -> joint degrees, wrapped into the turn centred on the limits."""
        q = (th - self.offset[i]) / self.scale[i]
        c = self.centre[i]
        return c + (q - c + 180.0) % 360.0 - 180.0

    def theta(self, i: int, q: float) -> float:
        return self.scale[i] * q + self.offset[i]
