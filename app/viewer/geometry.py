"""Small pure helpers for drawing the arm: where each link's solid sits, quaternions, units.

The scene is in metres (viser's camera defaults suit a 1 m scene); the model is in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MM = 0.001  # metres per mm


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a 3x3 rotation matrix."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion turning +z onto ``direction`` (viser cylinders run along their z axis)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s = np.linalg.norm(axis)
    c = float(d[2])
    if s < 1e-9:
        return np.array([1.0, 0, 0, 0]) if c > 0 else np.array([0.0, 1.0, 0, 0])
    angle = np.arctan2(s, c)
    axis = axis / s
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


@dataclass(frozen=True)
class LinkSolid:
    """A link drawn as a cylinder fixed in the frame of the node it hangs from."""

    frame: int  # index into link_frames(q) of the node that carries it
    start: np.ndarray  # (3,) mm, in that frame
    end: np.ndarray  # (3,) mm, in that frame

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))


def _local(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.linalg.solve(T, np.append(p, 1.0))[:3]


def link_solids(frames_of, q_samples: list[np.ndarray], min_len_mm: float = 1.0):
    """For each pair of consecutive frame origins, a solid rigidly attached to one of the
    two frames (whichever sees the segment as constant over ``q_samples``), so that a redraw
    only moves the frames. Works for standard and modified DH alike.

    Returns (solids, world_segments): the latter lists segment indices that no single frame
    carries rigidly (drawn in world coordinates every update; none for a serial DH chain).
    """
    F = [np.asarray(frames_of(q)) for q in q_samples]
    solids: list[LinkSolid] = []
    loose: list[int] = []
    for i in range(F[0].shape[0] - 1):
        if np.linalg.norm(F[0][i + 1][:3, 3] - F[0][i][:3, 3]) < min_len_mm:
            continue
        placed = False
        for carrier, other in ((i + 1, i), (i, i + 1)):
            pts = [_local(f[carrier], f[other][:3, 3]) for f in F]
            if all(np.allclose(p, pts[0], atol=1e-6) for p in pts):
                a, b = (pts[0], np.zeros(3)) if other == i else (np.zeros(3), pts[0])
                solids.append(LinkSolid(carrier, a, b))
                placed = True
                break
        if not placed:
            loose.append(i)
    return solids, loose


def finger_gap_mm(angle: float, closed_deg: float, open_deg: float, stroke_mm: float) -> float:
    """Jaw opening for a gripper servo angle (linear between closed and open)."""
    span = open_deg - closed_deg
    frac = 0.0 if span == 0 else (angle - closed_deg) / span
    return float(np.clip(frac, 0.0, 1.0) * stroke_mm)
