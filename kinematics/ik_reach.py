"""Cheap reach tests before solving, and starts for the numerical solvers.

``ReachBound``: with the closed-form arm of ik_geometry, a TCP at (X, Y, Z) needs, for some
wrist, the planar point S = (+-sqrt(X^2 + Y^2 - h^2) - a1, sg (Z - d1)) of frame 1 at a
distance from joint 2's axis between |a2 - L| and a2 + L, where h (the offset along joint 2's
axis) and L (the forearm-plus-wrist length in the arm plane) depend on the wrist only. Their
ranges over every wrist angle (not only the limits: a superset, so the test never refuses a
reachable target) bound the reach; a target outside is refused in microseconds.

``Cloud``: TCP positions of a fixed quasi-random set of in-limit joint vectors (one batch FK,
built on first use): the nearest ones are starts for the nearest reachable point and for the
numerical fall-backs.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from kinematics.ik_pitch import wrist_coefficients

MARGIN_MM = 5.0  # covers the sampling of the wrist ranges (5 degrees, < 150 mm/rad)
CLOUD_SIZE = 4096


class ReachBound:
    def __init__(self, geo):
        self.g = geo
        K = wrist_coefficients(geo)[:3]
        t = np.radians(np.arange(0.0, 360.0, 5.0))
        b = np.stack((np.ones_like(t), np.cos(t), np.sin(t)))
        vx, vy, h = np.einsum("ai,oab,bj->oij", b, K, b)
        L = np.hypot(vx, vy)
        a2 = abs(geo.a2)
        self.h_lo, self.h_hi = float(h.min()) - MARGIN_MM, float(h.max()) + MARGIN_MM
        lmin, lmax = float(L.min()), float(L.max())
        self.d_lo = max(0.0, a2 - lmax, lmin - a2) - MARGIN_MM
        self.d_hi = a2 + lmax + MARGIN_MM

    def pack(self) -> bytes:
        """For kinematics._native.may_reach (the world point, to_base included): the base
        rotation and position, h_lo, h_hi, d_lo, d_hi, a1, d1."""
        g = self.g
        vals = [*g.base_r, *g.base_p, self.h_lo, self.h_hi, self.d_lo, self.d_hi, g.a1, g.d1]
        return struct.pack(f"{len(vals)}d", *vals)

    def may_reach(self, X: float, Y: float, Z: float) -> bool:
        """False only when no wrist can put the TCP at (X, Y, Z) (base frame), whatever the
        arm's limits; True means "solve to find out"."""
        g = self.g
        R2 = X * X + Y * Y
        # |h| over its range: the smallest and largest squares
        hs = (self.h_lo * self.h_lo, self.h_hi * self.h_hi)
        h2_min = 0.0 if self.h_lo <= 0.0 <= self.h_hi else min(hs)
        h2_max = max(hs)
        if h2_min > R2:
            return False
        rho_hi = math.sqrt(R2 - h2_min)
        rho_lo = math.sqrt(max(0.0, R2 - h2_max))
        y1 = Z - g.d1
        a1 = g.a1
        # distance of (r - a1, y1) over r in [rho_lo, rho_hi] and [-rho_hi, -rho_lo]
        d_min2, d_max2 = math.inf, 0.0
        for lo, hi in ((rho_lo, rho_hi), (-rho_hi, -rho_lo)):
            near = min(max(a1, lo), hi)
            far = lo if abs(lo - a1) > abs(hi - a1) else hi
            d_min2 = min(d_min2, (near - a1) ** 2)
            d_max2 = max(d_max2, (far - a1) ** 2)
        d_min = math.sqrt(d_min2 + y1 * y1)
        d_max = math.sqrt(d_max2 + y1 * y1)
        return d_max >= self.d_lo and d_min <= self.d_hi


class Cloud:
    def __init__(self, compiled, lo, hi, size: int = CLOUD_SIZE):
        n = len(lo)
        # a golden-ratio (Kronecker) sequence: fixed, evenly spread over the joint box
        g = np.array([math.sqrt(p) % 1.0 for p in (2.0, 3.0, 5.0, 7.0, 11.0)][:n])
        u = (0.5 + np.arange(1, size + 1)[:, None] * g[None, :]) % 1.0
        self.Q = np.asarray(lo) + u * (np.asarray(hi) - np.asarray(lo))
        self.P = compiled.fk_batch(self.Q)[:, :3, 3].copy()

    def nearest(self, P, count: int) -> list[list[float]]:
        """Joint vectors of the ``count`` cloud points nearest to P, nearest first."""
        d = self.P - np.asarray(P, dtype=float)
        d2 = np.einsum("ij,ij->i", d, d)
        idx = np.argpartition(d2, count)[:count]
        idx = idx[np.argsort(d2[idx])]
        return self.Q[idx].tolist()

    def distance(self, P) -> float:
        d = self.P - np.asarray(P, dtype=float)
        return float(np.sqrt(np.einsum("ij,ij->i", d, d).min()))
