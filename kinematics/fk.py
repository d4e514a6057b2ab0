"""Forward kinematics: scalar (plain ``math``, one ndarray at the end) and batch (NumPy).

``CompiledFK`` is the fast path (straight-line code generated per chain); ``tcp_frame`` and
``frames`` are the plain loop over the DH rows, used for drawing and as the reference.

Frames are kept as three columns x, y, z and an origin p; a DH row updates them in place:
``x' = c x + s y``, ``u = c y - s x``, ``y' = ca u + sa z``, ``z' = ca z - sa u``,
``p' = p + a x' + d z``. The twists 0 and +-90 degrees skip the multiplications.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from kinematics.chain import TWIST_0, TWIST_M90, TWIST_P90, Chain, Link
from kinematics.codegen import compile_chain, compile_jacobian

Frame = tuple[float, ...]  # x0 x1 x2 y0 y1 y2 z0 z1 z2 p0 p1 p2 (columns, then origin)


def base_frame(chain: Chain) -> Frame:
    b = chain.base
    return (b[0], b[3], b[6], b[1], b[4], b[7], b[2], b[5], b[8], b[9], b[10], b[11])


def step(f: Frame, link: Link, theta: float) -> Frame:
    """Post-multiply frame f by the link's DH transform at joint angle theta (rad)."""
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = f
    c = math.cos(theta)
    s = math.sin(theta)
    nx0 = c * x0 + s * y0
    nx1 = c * x1 + s * y1
    nx2 = c * x2 + s * y2
    u0 = c * y0 - s * x0
    u1 = c * y1 - s * x1
    u2 = c * y2 - s * x2
    a = link.a
    d = link.d
    p0 += a * nx0 + d * z0
    p1 += a * nx1 + d * z1
    p2 += a * nx2 + d * z2
    kind = link.kind
    if kind == TWIST_P90:
        return (nx0, nx1, nx2, z0, z1, z2, -u0, -u1, -u2, p0, p1, p2)
    if kind == TWIST_M90:
        return (nx0, nx1, nx2, -z0, -z1, -z2, u0, u1, u2, p0, p1, p2)
    if kind == TWIST_0:
        return (nx0, nx1, nx2, u0, u1, u2, z0, z1, z2, p0, p1, p2)
    ca = link.ca
    sa = link.sa
    return (
        nx0, nx1, nx2,
        ca * u0 + sa * z0, ca * u1 + sa * z1, ca * u2 + sa * z2,
        ca * z0 - sa * u0, ca * z1 - sa * u1, ca * z2 - sa * u2,
        p0, p1, p2,
    )  # fmt: skip


def tcp_frame(chain: Chain, q) -> Frame:
    """TCP frame for joint angles q (5 degrees) as a Frame tuple."""
    f = base_frame(chain)
    for link, qi in zip(chain.links, q, strict=True):
        f = step(f, link, link.scale * qi + link.offset)
    tool = chain.tool
    return step(f, tool, tool.offset)


def frames(chain: Chain, q) -> list[Frame]:
    """Base, after each joint, TCP: 7 frames."""
    f = base_frame(chain)
    out = [f]
    for link, qi in zip(chain.links, q, strict=True):
        f = step(f, link, link.scale * qi + link.offset)
        out.append(f)
    out.append(step(f, chain.tool, chain.tool.offset))
    return out


def frame_to_matrix(f: Frame) -> np.ndarray:
    return np.array(
        (
            (f[0], f[3], f[6], f[9]),
            (f[1], f[4], f[7], f[10]),
            (f[2], f[5], f[8], f[11]),
            (0.0, 0.0, 0.0, 1.0),
        )
    )


# 16 / 30 floats -> a writable array: one ndarray over a bytearray (the fastest construction
# measured, ~0.3 us less than frombuffer + reshape)
_PACK16 = struct.Struct("16d").pack
_PACK30 = struct.Struct("30d").pack


_SHAPE44 = (4, 4)
_SHAPE65 = (6, 5)


def _cos_sin_deg(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of angles in degrees (x is overwritten) from one tangent of the half angle:
    t = tan(x/2), cos = 2/(1+t^2) - 1, sin = t * 2/(1+t^2). NumPy's tan is vectorised in
    SIMD where cos and sin are not here, so this is ~2x faster and as accurate (~1 ulp)."""
    np.multiply(x, math.pi / 360.0, out=x)
    t = np.tan(x, out=x)
    d = t * t
    np.add(d, 1.0, out=d)
    np.divide(2.0, d, out=d)
    s = t * d
    np.subtract(d, 1.0, out=d)
    return d, s


class CompiledFK:
    """The chain's FK specialised to straight-line code (see kinematics.codegen): matrix,
    frame, jacobian, frame_jacobian (the TCP frame then the Jacobian per degree, a 42-tuple
    of floats: what the IK's least squares use) and fk_batch."""

    def __init__(self, chain: Chain):
        self.chain = chain
        # the array built inline (one call less than _matrix: ~0.2 us of a ~3 us FK)
        self.matrix = compile_chain(
            chain, _ARRAY_NS, matrix=True, wrap="_nd(_s44, _dt, _ba(_p16({})))"
        )
        self.frame = compile_chain(chain)
        self.batch = compile_chain(chain, {}, trig_args=True)
        self.jacobian = compile_jacobian(chain, _ARRAY_NS, wrap="_nd(_s65, _dt, _ba(_p30({})))")
        self.frame_jacobian = compile_jacobian(chain, _MATH_NS, with_frame=True)
        self.n = len(chain.links)

    def fk_batch(self, Q, chunk: int = 4096) -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.n:
            raise ValueError(f"fk_batch: expected shape (N, {self.n}), got {Q.shape}")
        N = Q.shape[0]
        out = np.empty((N, 4, 4))
        flat = out.reshape(N, 16)
        flat[:, 12:15] = 0.0
        flat[:, 15] = 1.0
        for start in range(0, N, chunk):
            # a copy: _cos_sin_deg works in place, and a one-row block's .T is already contiguous
            x = np.array(Q[start : start + chunk].T, order="C")  # (5, n), rows contiguous
            c, s = _cos_sin_deg(x)
            args = [v for i in range(self.n) for v in (c[i], s[i])]
            vals = self.batch(*args)
            block = flat[start : start + chunk]
            for k, v in enumerate(vals):  # k: column-major index into the 3x4 top
                block[:, (k % 3) * 4 + k // 3] = v
        return out


_MATH_NS = {"cos": math.cos, "sin": math.sin}
_ARRAY_NS = {
    **_MATH_NS,
    "_nd": np.ndarray,
    "_dt": np.dtype(float),
    "_ba": bytearray,
    "_s44": _SHAPE44,
    "_s65": _SHAPE65,
    "_p16": _PACK16,
    "_p30": _PACK30,
}
