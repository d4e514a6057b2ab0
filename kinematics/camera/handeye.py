"""Joint estimate, hand-eye style, of what the photos of N poses tell about the arm: the
servo-horn offsets dq1..dq5 together with the two placements nobody measures well, the base
sheet on the table (``T_sheet_base``) and the cube on the gripper (``T_tcp_cube``), six
parameters each, from the cube's pose in the sheet frame at each pose.

Model: ``T_sheet_cube(q) = T_sheet_base · FK(q + dq) · T_tcp_cube``. Residuals are the cube's
six axis points (its centre +- half an edge on each axis) measured minus modelled, in mm, so
positions and rotations weigh in one unit. Two directions are the same to any camera: the
sheet's yaw about the base z axis and dq1 (both turn about joint 1's axis), and the cube's
roll about joint 5's axis and dq5. The printed outline and the clip's key fix those two within
a stated sigma; they enter as priors, so every other parameter comes from the photos alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from kinematics.camera import poses

NAMES = (
    *(f"dq{i}" for i in range(1, 6)),
    *(f"sheet_{n}" for n in ("tx", "ty", "tz", "rx", "ry", "rz")),
    *(f"mount_{n}" for n in ("tx", "ty", "tz", "rx", "ry", "rz")),
)
PRIOR_WEIGHT_MM = 1.0  # a prior's residual: one sigma off weighs as 1 mm of a point
HUBER_MM = 2.0  # a pose's RMS point error beyond this weighs less (4x the photos' noise)


@dataclass(frozen=True)
class Placement:
    """Nominal placements and how well the print fixes the two blind directions."""

    sheet_base: np.ndarray  # nominal T_sheet_base
    tcp_cube: np.ndarray  # nominal T_tcp_cube
    half_edge_mm: float
    sheet_yaw_sigma_deg: float
    mount_roll_sigma_deg: float


@dataclass(frozen=True)
class HandEyeResult:
    values: np.ndarray  # (17,) in NAMES order: corrections to the nominal placements
    std: np.ndarray  # (17,) standard errors
    sheet_base: np.ndarray  # fitted T_sheet_base
    tcp_cube: np.ndarray  # fitted T_tcp_cube
    rms_points_mm: float  # RMS of the cube's axis points, fitted model vs photos
    tcp_measured: np.ndarray  # (N, 3) TCP in the base frame, from the photos and this fit
    row_error_mm: np.ndarray  # (N,) each pose's TCP, photo vs the fitted model
    iterations: int

    def suspects(self, floor_mm: float = 3.0) -> list[int]:
        """Rows far off the others' fit (a misread photo, the arm bumped): retake them."""
        limit = max(floor_mm, 4.0 * float(np.median(self.row_error_mm)))
        return [int(i) for i in np.flatnonzero(self.row_error_mm > limit)]

    @property
    def offsets_deg(self) -> np.ndarray:
        return self.values[:5].copy()

    def as_dict(self) -> dict[str, float]:
        return dict(zip(NAMES, (float(v) for v in self.values), strict=True))


def placement_from_targets(targets: Any) -> Placement:
    return Placement(
        sheet_base=targets.sheet.base(),
        tcp_cube=targets.cube.mount(),
        half_edge_mm=targets.cube.edge_mm / 2,
        sheet_yaw_sigma_deg=targets.sheet.base_yaw_sigma_deg,
        mount_roll_sigma_deg=targets.cube.mount_roll_sigma_deg,
    )


def sheet_base(place: Placement, x: np.ndarray) -> np.ndarray:
    """Correction in the base frame: its z rotation is the yaw about joint 1's axis."""
    return place.sheet_base @ poses.transform(np.radians(x[8:11]), x[5:8])


def tcp_cube(place: Placement, x: np.ndarray) -> np.ndarray:
    """Correction in the TCP frame, before the nominal mount."""
    return poses.transform(np.radians(x[14:17]), x[11:14]) @ place.tcp_cube


def predict(robot: Any, joints: np.ndarray, place: Placement, x: np.ndarray) -> np.ndarray:
    """Modelled ``T_sheet_cube`` (N, 4, 4) at parameters ``x``."""
    fk = np.asarray(robot.fk_batch(np.array(joints, dtype=float) + x[:5]))
    return sheet_base(place, x) @ fk @ tcp_cube(place, x)


def tcp_in_base(T_sheet_cube: np.ndarray, T_sheet_base: np.ndarray, T_tcp_cube: np.ndarray):
    """TCP positions (N, 3) in the base frame from cube poses in the sheet frame."""
    T = poses.invert(T_sheet_base) @ np.asarray(T_sheet_cube) @ poses.invert(T_tcp_cube)
    return T[..., :3, 3]


def joint5_axis(robot: Any) -> np.ndarray:
    """Joint 5's axis in the TCP frame (the same at every pose: joint 5 is the last joint)."""
    f = robot.link_frames(np.zeros(5))
    return f[6][:3, :3].T @ f[4][:3, 2]


def _axis_points(half: float) -> np.ndarray:
    return np.vstack([np.eye(3) * half, -np.eye(3) * half, np.zeros((1, 3))])


def _residuals(robot, joints, measured_pts, place, axis5, x) -> np.ndarray:
    pts = _axis_points(place.half_edge_mm)
    model = predict(robot, joints, place, x)
    model_pts = np.einsum("nij,kj->nki", model[:, :3, :3], pts) + model[:, None, :3, 3]
    priors = np.array(
        [
            x[10] / place.sheet_yaw_sigma_deg,  # the sheet's yaw about the base z axis
            float(x[14:17] @ axis5) / place.mount_roll_sigma_deg,  # the cube's roll about j5
        ]
    )
    return np.concatenate([(measured_pts - model_pts).ravel(), PRIOR_WEIGHT_MM * priors])


def _jacobian(f, x: np.ndarray, h: float = 1e-4) -> np.ndarray:
    cols = []
    for k in range(x.size):
        d = np.zeros_like(x)
        d[k] = h
        cols.append((f(x + d) - f(x - d)) / (2 * h))
    return np.column_stack(cols)


def fit(
    robot: Any, joints: np.ndarray, T_sheet_cube: np.ndarray, place: Placement, max_iter: int = 30
) -> HandEyeResult:
    """Fit NAMES to joints (N, 5 deg) and measured cube poses in the sheet frame (N, 4, 4)."""
    q = np.asarray(joints, dtype=float)
    meas = np.asarray(T_sheet_cube, dtype=float)
    if q.ndim != 2 or q.shape[1] != 5 or meas.shape != (q.shape[0], 4, 4):
        raise ValueError(
            f"need joints (N, 5) and cube poses (N, 4, 4), got {q.shape}, {meas.shape}"
        )
    if q.shape[0] < 4:
        raise ValueError(f"{q.shape[0]} poses: the joint estimate needs at least 4 (30 is good)")
    pts = _axis_points(place.half_edge_mm)
    measured_pts = np.einsum("nij,kj->nki", meas[:, :3, :3], pts) + meas[:, None, :3, 3]
    axis5 = joint5_axis(robot)

    n_pts = measured_pts.size
    per_row = measured_pts.shape[1] * 3

    def f(x):
        return _residuals(robot, q, measured_pts, place, axis5, x)

    def weights(r: np.ndarray) -> np.ndarray:
        """Huber weights per pose (one misread photo must not bend the fit), as residual
        factors: 1 within HUBER_MM of RMS point error, falling as 1/error beyond."""
        e = np.sqrt(np.mean(r[:n_pts].reshape(-1, per_row) ** 2, axis=1) * 3)
        w = np.sqrt(np.minimum(1.0, HUBER_MM / np.maximum(e, 1e-12)))
        return np.concatenate([np.repeat(w, per_row), np.ones(r.size - n_pts)])

    x = np.zeros(len(NAMES))
    r = f(x)
    lam = 1e-3
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - reported
        w = weights(r)
        rw = w * r
        cost = float(rw @ rw)
        J = _jacobian(f, x) * w[:, None]
        A = J.T @ J
        g = J.T @ rw
        improved = False
        for _ in range(12):  # Levenberg-Marquardt: damping grows until a step lowers the cost
            step = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), g)
            r_new = f(x + step)
            cost_new = float((w * r_new) @ (w * r_new))
            if cost_new < cost:
                improved = True
                break
            lam *= 10
        if not improved:
            break
        x, r, done = x + step, r_new, cost - cost_new <= 1e-10 * max(cost, 1.0)
        lam = max(lam / 10, 1e-9)
        if done:
            break
    w = weights(r)
    J = _jacobian(f, x) * w[:, None]
    rw = r * w
    sigma2 = float(rw[:n_pts] @ rw[:n_pts]) / max(n_pts - len(NAMES), 1)
    cov = np.linalg.pinv(J.T @ J) * sigma2
    T_sb, T_tc = sheet_base(place, x), tcp_cube(place, x)
    tcp = tcp_in_base(meas, T_sb, T_tc)
    model = np.asarray(robot.fk_batch(q + x[:5]))[:, :3, 3]
    return HandEyeResult(
        values=x,
        std=np.sqrt(np.clip(np.diag(cov), 0, None)),
        sheet_base=T_sb,
        tcp_cube=T_tc,
        rms_points_mm=float(np.sqrt(np.mean(r[:n_pts].reshape(-1, 3) ** 2) * 3)),
        tcp_measured=tcp,
        row_error_mm=np.linalg.norm(tcp - model, axis=1),
        iterations=it,
    )


def trims_us(robot: Any, offsets_deg: np.ndarray) -> list[int]:
    """The servo trims (us, joints 1..5) that take horn offsets ``offsets_deg`` out: the arm
    is at q + dq when commanded q, and a trim adds ``sense * us_per_deg`` per degree."""
    return [
        -round(j.servo.sense * float(dq) * j.servo.us_per_deg)
        for j, dq in zip(robot.joints, offsets_deg, strict=True)
    ]
