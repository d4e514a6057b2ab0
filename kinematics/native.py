"""Which kinematics implementation runs: the compiled ``kinematics._native`` or pure Python.

``kinematics/_native.c`` (built by setup.py at install when a C compiler and the Python
headers are there; optional, so an install without them still works) carries the hot paths:
single FK, the TCP frame, the Jacobian, batch FK, the reach bound, the nearest mode's Newton
(kinematics.ik_numeric.newton_near), its geometric starts, (b) sequence and (c) scan, and the
(c) root search and roll test (kinematics.ik_pitch.PitchRoots.roots, has_candidate, with the
solver's data from PitchRoots.pack). The pure-Python path stays the fallback and the
reference; both give the same results to rounding (tests/kinematics/test_native.py).
``ARMPENDANT_PURE_KINEMATICS=1`` in the environment forces pure Python (read once, here).

The arm stays data: the C code takes the chain packed by ``pack_chain`` on every call.
"""

from __future__ import annotations

import math
import os
import struct
from functools import partial

import numpy as np

from kinematics.chain import Chain

try:
    from kinematics import _native
except ImportError:  # not built (no compiler at install): pure Python
    _native = None

FORCED_PURE = os.environ.get("ARMPENDANT_PURE_KINEMATICS", "") == "1"
JOINTS = 5  # the C code's joint count (NJ in _native.c)


def available() -> bool:
    """True when the compiled part is built and importable."""
    return _native is not None


def enabled() -> bool:
    """True when new models use the compiled part (built, not forced off)."""
    return _native is not None and not FORCED_PURE


def pack_chain(chain: Chain) -> bytes:
    """The chain as _native.c's ``Chain``: base (12), then (scale, offset, d, a, cos twist,
    sin twist) per joint and for the tool row, then cos and sin of the tool's theta; 50
    doubles."""
    vals = list(chain.base)
    for lk in (*chain.links, chain.tool):
        vals += [lk.scale, lk.offset, lk.d, lk.a, lk.ca, lk.sa]
    vals += [math.cos(chain.tool.offset), math.sin(chain.tool.offset)]
    return struct.pack(f"{len(vals)}d", *vals)


class NativeFK:
    """The compiled calls bound to one chain, with kinematics.fk.CompiledFK's signatures."""

    def __init__(self, chain: Chain):
        if _native is None:
            raise RuntimeError("kinematics._native is not built (see setup.py)")
        if len(chain.links) != JOINTS:
            raise ValueError(f"the compiled kinematics need {JOINTS} joints")
        self.params = p = pack_chain(chain)
        self.matrix = partial(_native.fk, p)
        self.frame = partial(_native.frame, p)
        self.jacobian = partial(_native.jacobian, p)
        self._batch = partial(_native.fk_batch, p)
        self._newton = partial(_native.newton_near, p)

    def fk_batch(self, Q) -> np.ndarray:
        """N x 5 joint angles (degrees) -> N x 4 x 4 TCP poses, in C in one call (the GIL
        released): eight poses at a time, sin and cos of each joint's theta by a polynomial
        the compiler vectorises (_native.c sincos_lanes; NumPy's tan of the half angles
        before it cost as much as the products)."""
        Q = np.ascontiguousarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != JOINTS:
            raise ValueError(f"fk_batch: expected shape (N, {JOINTS}), got {Q.shape}")
        out = np.empty((Q.shape[0], 4, 4))
        self._batch(Q, out)
        return out

    def geometry(self, geo, wide) -> bytes | None:
        """kinematics.ik_geometry.ArmGeometry (its simple-wrist constants, conversions and
        the widened arm limits ``wide``) packed for approach_start / pitch_start; None when
        the arm lacks the simple wrist (the Python starts then run)."""
        if geo is None or not geo.simple_wrist:
            return None
        vals = [*geo._fast, *geo.offset, *geo.scale, *geo.centre]
        vals += [v for lo_hi in wide[:3] for v in lo_hi]
        vals += [*geo.base_r, *geo.base_p, math.nan if geo.tool_length is None else geo.tool_length]
        return struct.pack(f"{len(vals)}d", *vals)

    def approach_start(self, geo: bytes, P, a, q0):
        """kinematics.ik_near._approach_start's candidates for the world target P and
        approach a, nearest q0 first, unclipped (the base transform done in C)."""
        return _native.approach_start(geo, P, a, q0)

    def may_reach(self, reach):
        """kinematics.ik_reach.ReachBound.may_reach(*to_base(x, y, z)) as f(x, y, z)."""
        return partial(_native.may_reach, reach.pack())

    def pitch_roots(self, data: bytes):
        """kinematics.ik_pitch.PitchRoots.roots(X, Y, Z, k, q4) for the solver packed as
        ``data`` (PitchRoots.pack)."""
        return partial(_native.pitch_roots, data)

    def pitch_candidate(self, data: bytes):
        """kinematics.ik_pitch.PitchRoots.has_candidate(X, Y, Z, k, q4, want_near,
        edge_near_mm, candidate_deg) -> (found, near or None) for ``data``."""
        return partial(_native.pitch_candidate, data)

    def approach_near(self, geo: bytes, P, a, rows, q0, lo, hi, consts, max_iter, far_mm):
        """kinematics.ik_near.nearest_approach's Newton sequence in C: (q tuple or None,
        whether the geometric starts came before q0, q0's TCP being far)."""
        return _native.approach_near(
            self.params, geo, P, a, rows, q0, lo, hi, consts, max_iter, far_mm
        )

    def pitch_start(self, geo: bytes, target, q0):
        """kinematics.ik_near._pitch_start's arm (q1, q2, q3) nearest q0's, or None."""
        return _native.pitch_start(self.params, geo, target, q0)

    def scan_starts(self, geo: bytes, target, sin_e, q0, q4, n5, lo, hi, margin, edge):
        """kinematics.ik_near.pitch_scan_starts' starts at roll q4, nearest q0 first."""
        return _native.scan_starts(
            self.params, geo, target, float(sin_e), q0, float(q4), n5, lo, hi, margin, edge
        )

    def scan_solve(self, geo: bytes, P, target, sin_e, q0, rolls, n5, lo, hi, margin, edge,
                   tries, consts, max_iter):  # fmt: skip
        """kinematics.ik_near.pitch_scan's loop over ``rolls`` (scan_starts, then Newton
        with the roll held from the ``tries`` nearest starts): the first solution or None."""
        return _native.scan_solve(
            self.params, geo, P, target, float(sin_e), q0, rolls, n5, lo, hi, margin, edge,
            tries, consts, max_iter,
        )  # fmt: skip

    def newton_near(self, kind: str, hold, q0, P, g, lo, hi, consts, max_iter: int):
        """kinematics.ik_numeric.newton_near's loop (kind "b" / "c", g as it builds it)."""
        return self._newton(kind, hold, q0, P, g, lo, hi, consts, max_iter)
