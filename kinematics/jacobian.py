"""Geometric Jacobian (6 x 5) and manipulability / singularity measures.

Column i is ``sense_i * [z x (p_tcp - o); z]`` with z, o the axis and origin of the frame
before joint i: rows vx, vy, vz in mm per radian of joint angle, wx, wy, wz in rad per rad.
"""

from __future__ import annotations

import numpy as np

from kinematics.chain import DEG, Chain
from kinematics.fk import frames


def jacobian(chain: Chain, q) -> np.ndarray:
    fs = frames(chain, q)
    p0, p1, p2 = fs[-1][9:12]
    cols = []
    for f, link in zip(fs[:5], chain.links, strict=True):
        z0, z1, z2 = f[6], f[7], f[8]
        d0, d1, d2 = p0 - f[9], p1 - f[10], p2 - f[11]
        k = link.scale / DEG  # the joint's sense (+1 / -1)
        cols.append(
            (
                k * (z1 * d2 - z2 * d1),
                k * (z2 * d0 - z0 * d2),
                k * (z0 * d1 - z1 * d0),
                k * z0,
                k * z1,
                k * z2,
            )
        )
    return np.array(cols).T


def characteristic_length(chain: Chain) -> float:
    """Sum of the link lengths after joint 1 (mm): scales the linear rows so that the
    manipulability is dimensionless and comparable between arms."""
    return (
        sum(abs(lk.a) + abs(lk.d) for lk in chain.links[1:]) + abs(chain.tool.a) + abs(chain.tool.d)
    )


def manipulability(chain: Chain, q, part: str = "full") -> float:
    """Yoshikawa's measure sqrt(det(J J^T)) generalised to the non-square arm.

    ``full``: product of the 5 singular values of the 6x5 Jacobian with its linear rows divided
    by the characteristic length (dimensionless; 0 at any singularity, the wrist's included).
    ``position``: sqrt(det(Jv Jv^T)) of the 3x5 linear part (mm^3; 0 when the TCP loses a
    direction of motion)."""
    J = jacobian(chain, q)
    if part == "position":
        Jv = J[:3]
        return float(np.sqrt(max(0.0, np.linalg.det(Jv @ Jv.T))))
    if part != "full":
        raise ValueError(f"part must be 'full' or 'position' (got {part!r})")
    Jn = J.copy()
    Jn[:3] /= characteristic_length(chain)
    return float(np.prod(np.linalg.svd(Jn, compute_uv=False)))


def singular_values(chain: Chain, q) -> np.ndarray:
    """Singular values of the normalised 6x5 Jacobian, largest first (the smallest is the
    distance-to-singularity measure)."""
    Jn = jacobian(chain, q)
    Jn[:3] /= characteristic_length(chain)
    return np.linalg.svd(Jn, compute_uv=False)
