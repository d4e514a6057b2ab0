"""The N poses the arm visits for "Measure the twin": spread over the workspace (a scrambled
Halton sequence over the middle of each joint's range), inside the limits, clear of the
keep-out zones with a margin, the cube above the table and facing up enough for a camera
above the arm to see it."""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics.keepout import KeepOut

SPAN = 0.6  # share of each joint's range the poses spread over, about its middle
PRIMES = (2, 3, 5, 7, 11)
MIN_TCP_Z_MM = 60.0
MIN_FACE_UP = 0.5  # a marked face of the cube looks up at least this much (cos 60 deg)


def _halton(i: int, base: int) -> float:
    f, r = 1.0, 0.0
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def measuring_poses(
    robot: Any, n: int = 30, *, face_normals: np.ndarray | None = None, seed: int = 7
) -> np.ndarray:
    """``n`` joint rows (deg), reproducible for a robot and seed. ``face_normals`` (M, 3):
    the cube's marked faces in the TCP frame; one must look up (to a camera above)."""
    if not 4 <= n <= 200:
        raise ValueError(f"{n} poses: choose 4..200 (30 is good)")
    lo = np.array([j.min_deg for j in robot.joints], dtype=float)
    hi = np.array([j.max_deg for j in robot.joints], dtype=float)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * SPAN
    guard = KeepOut(robot.chain, robot.keepout)
    shift = np.random.default_rng(seed).uniform(0, 1, 5)
    out: list[np.ndarray] = []
    i = 0
    while len(out) < n and i < 200 * n:
        i += 1
        u = (np.array([_halton(i, b) for b in PRIMES]) + shift) % 1.0
        q = mid + (2 * u - 1) * half
        T = robot.fk(q)
        up = 1.0 if face_normals is None else float(np.max(face_normals @ T[2, :3]))
        if T[2, 3] < MIN_TCP_Z_MM or up < MIN_FACE_UP or guard.hits(q):
            continue
        out.append(np.round(q, 1))
    if len(out) < n:
        raise ValueError(f"only {len(out)} of {n} poses fit the limits and keep-out zones")
    return np.array(out)
