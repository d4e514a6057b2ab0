"""Forward kinematics: scalar (plain ``math``, one ndarray at the end) and batch (NumPy).

Frames are kept as three columns x, y, z and an origin p; a DH row updates them in place:
``x' = c x + s y``, ``u = c y - s x``, ``y' = ca u + sa z``, ``z' = ca z - sa u``,
``p' = p + a x' + d z``. The twists 0 and +-90 degrees skip the multiplications.
"""

from __future__ import annotations

import math

import numpy as np

from kinematics.chain import TWIST_0, TWIST_M90, TWIST_P90, Chain, Link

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


def fk_matrix(chain: Chain, q) -> np.ndarray:
    return frame_to_matrix(tcp_frame(chain, q))


def _step_batch(cols, link: Link, c: np.ndarray, s: np.ndarray):
    x, y, z, p = cols
    nx = c * x + s * y
    u = c * y - s * x
    if link.a:
        p = p + link.a * nx
    if link.d:
        p = p + link.d * z
    kind = link.kind
    if kind == TWIST_P90:
        return nx, z, -u, p
    if kind == TWIST_M90:
        return nx, -z, u, p
    if kind == TWIST_0:
        return nx, u, z, p
    return nx, link.ca * u + link.sa * z, link.ca * z - link.sa * u, p


def _batch_chunk(chain: Chain, Q: np.ndarray, out: np.ndarray) -> None:
    n = Q.shape[0]
    scale = np.array([lk.scale for lk in chain.links])
    offset = np.array([lk.offset for lk in chain.links])
    th = (Q * scale + offset).T  # (5, n)
    cs, sn = np.cos(th), np.sin(th)
    b = chain.base
    ones = np.ones(n)
    cols = tuple(np.outer(np.array(b[i:9:3] if i < 3 else b[9:12]), ones) for i in range(4))
    for j, link in enumerate(chain.links):
        cols = _step_batch(cols, link, cs[j], sn[j])
    tool = chain.tool
    cols = _step_batch(cols, tool, math.cos(tool.offset), math.sin(tool.offset))
    for k in range(4):
        out[:, :3, k] = cols[k].T
    out[:, 3, :3] = 0.0
    out[:, 3, 3] = 1.0


def fk_batch(chain: Chain, Q, chunk: int = 4096) -> np.ndarray:
    """N x 5 joint angles (degrees) -> N x 4 x 4 TCP poses."""
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != len(chain.links):
        raise ValueError(f"fk_batch: expected shape (N, {len(chain.links)}), got {Q.shape}")
    out = np.empty((Q.shape[0], 4, 4))
    for start in range(0, Q.shape[0], chunk):
        _batch_chunk(chain, Q[start : start + chunk], out[start : start + chunk])
    return out
