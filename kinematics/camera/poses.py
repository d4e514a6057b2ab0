"""Rigid transforms as 4x4 matrices (mm) and rotation vectors (rad unless named _deg).

The chain of "Measure the twin": a photo gives the sheet and the cube in the camera
(``T_cam_sheet``, ``T_cam_cube``); the sheet carries the arm's base (``T_sheet_base``), the
arm's FK gives the TCP in the base (``T_base_tcp``), the cube sits on the TCP
(``T_tcp_cube``, the mount). Names read left to right: ``T_a_b`` maps b coordinates to a.
"""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(rotvec) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle, rad)."""
    v = np.asarray(rotvec, dtype=float)
    theta = float(np.linalg.norm(v))
    if theta < 1e-12:
        return np.eye(3) + skew(v)
    k = skew(v / theta)
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (through its unit quaternion: stable near 0 and pi)."""
    m = np.asarray(R, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        w, x, y, z = (
            s / 4,
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (
            (m[2, 1] - m[1, 2]) / s,
            s / 4,
            (m[0, 1] + m[1, 0]) / s,
            (m[0, 2] + m[2, 0]) / s,
        )
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (
            (m[0, 2] - m[2, 0]) / s,
            (m[0, 1] + m[1, 0]) / s,
            s / 4,
            (m[1, 2] + m[2, 1]) / s,
        )
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (
            (m[1, 0] - m[0, 1]) / s,
            (m[0, 2] + m[2, 0]) / s,
            (m[1, 2] + m[2, 1]) / s,
            s / 4,
        )
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    vec = np.array([x, y, z])
    n = float(np.linalg.norm(vec))
    if n < 1e-15:
        return np.zeros(3)
    return vec / n * 2.0 * np.arctan2(n, w)


def transform(rotvec_rad=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation(rotvec_rad)
    T[:3, 3] = np.asarray(translation, dtype=float)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of one (4, 4) or a stack (..., 4, 4) of rigid transforms."""
    T = np.asarray(T, dtype=float)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (..., 3) mapped by T (4, 4)."""
    T = np.asarray(T, dtype=float)
    return np.asarray(points, dtype=float) @ T[:3, :3].T + T[:3, 3]


def yaw(deg: float) -> np.ndarray:
    """Rotation about z by ``deg`` as a rotation vector (rad)."""
    return np.array([0.0, 0.0, np.radians(deg)])


def difference(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation distance mm, rotation angle deg) between two transforms."""
    d = invert(T_a) @ T_b
    return float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])), float(
        np.degrees(np.linalg.norm(rotvec(d[:3, :3])))
    )


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` of a camera (OpenCV axes: x right, y down, z forward) at ``eye``
    looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = eye
    return T
