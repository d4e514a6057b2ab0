"""Tool orientation as the paper reports it: XYZ Tait-Bryan yaw-pitch-roll (eqs. 44-48).

R = Rz(yaw) Ry(pitch) Rx(roll). yaw C = atan2(r21, r11), pitch B = -asin(r31),
roll A = atan2(r32, r33). At gimbal lock (B = +-90 degrees) the paper sets A = 0 and solves
for C: B = -90 -> A + C = atan2(-r12, -r13); B = +90 -> A - C = atan2(r12, r13).
Note: the shipped arm is in gimbal lock at home (tool horizontal, tool x pointing down).
"""

from __future__ import annotations

import math

import numpy as np

# cos(pitch) below this counts as gimbal lock (pitch within ~2e-8 degrees of +-90)
GIMBAL_EPS = 1e-9


def rotation_to_ypr(R) -> tuple[float, float, float]:
    """3x3 (or 4x4) rotation -> (yaw, pitch, roll) in degrees."""
    r11, r12, r13 = float(R[0][0]), float(R[0][1]), float(R[0][2])
    r21 = float(R[1][0])
    r31, r32, r33 = float(R[2][0]), float(R[2][1]), float(R[2][2])
    return _ypr(r11, r12, r13, r21, r31, r32, r33)


def _ypr(r11, r12, r13, r21, r31, r32, r33) -> tuple[float, float, float]:
    if math.hypot(r11, r21) < GIMBAL_EPS:
        if r31 < 0.0:  # pitch +90
            return (-math.degrees(math.atan2(r12, r13)), 90.0, 0.0)
        return (math.degrees(math.atan2(-r12, -r13)), -90.0, 0.0)
    yaw = math.atan2(r21, r11)
    pitch = -math.asin(max(-1.0, min(1.0, r31)))
    roll = math.atan2(r32, r33)
    return (math.degrees(yaw), math.degrees(pitch), math.degrees(roll))


def rotation_to_ypr_batch(T) -> np.ndarray:
    """(N, 3) yaw-pitch-roll in degrees of N rotations (N x 3 x 3 or N x 4 x 4): what
    ``rotation_to_ypr`` gives row by row, as arrays (10,000 poses in milliseconds)."""
    T = np.asarray(T, dtype=float)
    r11, r12, r13, r21 = T[:, 0, 0], T[:, 0, 1], T[:, 0, 2], T[:, 1, 0]
    r31, r32, r33 = T[:, 2, 0], T[:, 2, 1], T[:, 2, 2]
    out = np.degrees(
        np.stack(
            [np.arctan2(r21, r11), -np.arcsin(np.clip(r31, -1.0, 1.0)), np.arctan2(r32, r33)], 1
        )
    )
    lock = np.hypot(r11, r21) < GIMBAL_EPS
    if lock.any():
        up = r31 < 0.0
        yaw = np.where(up, -np.arctan2(r12, r13), np.arctan2(-r12, -r13))
        locked = np.stack([np.degrees(yaw), np.where(up, 90.0, -90.0), np.zeros_like(yaw)], 1)
        out[lock] = locked[lock]
    return out


def ypr_to_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(yaw, pitch, roll) in degrees -> 3x3 rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    cp, sp = math.cos(math.radians(pitch)), math.sin(math.radians(pitch))
    cr, sr = math.cos(math.radians(roll)), math.sin(math.radians(roll))
    return np.array(
        (
            (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr),
        )
    )


def approach_pitch(az: float) -> float:
    """Tool pitch as the IK uses it: elevation of the approach (tool z) axis above the
    horizontal, degrees, +90 pointing up, -90 pointing down. ``az``: the approach axis's z
    component (R[2][2] of the tool's rotation). The one tool-pitch function: the robot's
    ``tool_pitch`` (the pitch an IK target or a linear move means) and the 3D view's gizmo
    use it."""
    return math.degrees(math.asin(max(-1.0, min(1.0, az))))
