"""The server's "Measure the twin" session: the camera file beside the data, the N poses,
one located photo per pose (the verification table fills row by row), the joint estimate
with calibration's leave-one-out error, and the corrections as servo trims.

Photos are decoded and located in a worker thread, one at a time: the event loop that
answers the E-stop never runs OpenCV. The arm moves only through the controller's public
``move_joints`` (the safety core: control, limits, keep-out), at reduced speed; trims are
applied only through the bring-up wizard's ``set_trim``, as its own trims are."""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.camera import intrinsics, locate
from app.camera.photo import PhotoError
from kinematics import calibrate, verify
from kinematics.camera import handeye, plan
from kinematics.camera.targets import Targets

CAMERA_FILE = "camera.json"
SPEED_PERCENT = 25.0  # the measuring moves' speed: reduced, the user stands beside the arm
AT_POSE_DEG = 0.3


@dataclass
class Row:
    index: int
    q: np.ndarray
    T_sheet_cube: np.ndarray
    quality: dict


@dataclass
class Session:
    poses: np.ndarray  # (N, 5)
    rows: dict[int, Row] = field(default_factory=dict)
    fit: dict | None = None
    applied: dict | None = None


def _r(a, n: int = 3):
    return np.round(np.asarray(a, dtype=float), n).tolist()


class Measure:
    def __init__(self, targets: Targets, data_dir: Path) -> None:
        self.targets, self.path = targets, Path(data_dir) / CAMERA_FILE
        self.camera: intrinsics.Camera | None = None
        with contextlib.suppress(OSError, ValueError):
            self.camera = intrinsics.load(self.path)
        self.session: Session | None = None
        self.work = asyncio.Lock()  # one photo job at a time, in a worker thread

    # --- the camera ----------------------------------------------------------------------

    async def calibrate(self, photos: list[bytes]) -> dict:
        async with self.work:
            cal = await asyncio.to_thread(intrinsics.calibrate, self.targets, photos)
            await asyncio.to_thread(intrinsics.save, self.path, cal.camera)
        self.camera = cal.camera
        return {
            "camera": self.camera_state(),
            "used": cal.used,
            "skipped": {str(k + 1): why for k, why in cal.skipped.items()},
            "coverage": round(cal.coverage, 3),
            "focal_std": round(cal.focal_std, 5),
        }

    def camera_state(self) -> dict | None:
        c = self.camera
        if c is None:
            return None
        return {"image_size": list(c.size), "focal_px": round(float(c.K[0, 0]), 2),
                "reprojection_px": round(c.rms_px, 4), "photos": c.photos}  # fmt: skip

    async def locate(self, data: bytes) -> locate.Located:
        async with self.work:
            return await asyncio.to_thread(locate.locate, self.targets, self.camera, data)

    # --- the session ---------------------------------------------------------------------

    def start(self, robot: Any, n: int) -> dict:
        if self.camera is None:
            raise PhotoError(
                "uncalibrated",
                "calibrate the camera first: photograph the ChArUco board about 10 times",
            )
        poses = plan.measuring_poses(robot, n, face_normals=self.targets.cube.face_normals_tcp())
        self.session = Session(poses)
        return self.state(robot)

    def pose(self, index: int) -> np.ndarray:
        s = self._session()
        if not 0 <= index < len(s.poses):
            raise PhotoError("validation", f"pose {index}: choose 0..{len(s.poses) - 1}")
        return s.poses[index]

    def _session(self) -> Session:
        if self.session is None:
            raise PhotoError("no_session", "start a measurement first (the poses are planned then)")
        return self.session

    async def photo(self, robot: Any, index: int, joints_now, data: bytes) -> dict:
        q = self.pose(index)
        off = float(np.max(np.abs(np.asarray(joints_now, dtype=float) - q)))
        if off > AT_POSE_DEG:
            raise PhotoError(
                "not_at_pose",
                f"the arm is not at pose {index + 1} (off by {off:.1f} deg): move it there and "
                "wait until it stops, then take the photo",
            )
        found = await self.locate(data)
        s = self._session()
        s.rows[index] = Row(index, q.copy(), found.T_sheet_cube, found.quality)
        s.fit = None
        return {"row": index, "quality": found.quality, **self.state(robot)}

    def _table(self, robot: Any, rows: list[Row], tcp: np.ndarray) -> dict:
        q = np.array([r.q for r in rows])
        rep = verify.verify(robot, q, tcp)
        return {
            "rows": [
                {
                    "pose": r.index + 1,
                    "joints": _r(r.q, 1),
                    "model": _r(m, 2),
                    "measured": _r(a, 2),
                    "deviation": _r(d, 2),
                    "error_mm": round(float(e), 3),
                }
                for r, m, a, d, e in zip(
                    rows, rep.model, rep.measured, rep.deviation, rep.distance, strict=True
                )
            ],
            "histogram": {
                "labels": list(verify.BUCKET_LABELS),
                "x": rep.buckets[0].tolist(),
                "y": rep.buckets[1].tolist(),
                "z": rep.buckets[2].tolist(),
            },
            "rms_mm": round(rep.distance_stats.rms, 3),
            "max_mm": round(rep.distance_stats.max_abs, 3),
        }

    def state(self, robot: Any) -> dict:
        out: dict = {"camera": self.camera_state(), "session": None}
        s = self.session
        if s is None:
            return out
        rows = [s.rows[k] for k in sorted(s.rows)]
        table = None
        if rows:  # the nominal placements until the fit estimates them
            T = np.array([r.T_sheet_cube for r in rows])
            tcp = handeye.tcp_in_base(T, self.targets.sheet.base(), self.targets.cube.mount())
            table = self._table(robot, rows, tcp)
        out["session"] = {
            "poses": [_r(p, 1) for p in s.poses], "done": [r.index for r in rows],
            "table": table, "fit": s.fit, "applied": s.applied,
            "speed_percent": SPEED_PERCENT,
        }  # fmt: skip
        return out

    # --- the fit and the corrections -------------------------------------------------------

    def _fit(self, robot: Any, trims_now: list[int]) -> dict:
        s = self._session()
        rows = [s.rows[k] for k in sorted(s.rows)]
        if len(rows) < 8:
            raise PhotoError(
                "too_few_rows", f"{len(rows)} poses photographed: the fit needs 8 (30 is good)"
            )
        q = np.array([r.q for r in rows])
        T = np.array([r.T_sheet_cube for r in rows])
        he = handeye.fit(robot, q, T, handeye.placement_from_targets(self.targets))
        retake = set(he.suspects())  # left out of the calibration: named for a retake
        ok = np.array([i not in retake for i in range(len(rows))])
        cal = calibrate.calibrate(robot, q[ok], he.tcp_measured[ok], ("offsets",))
        dq = np.asarray(cal.values)
        fitted = calibrate.calibrated_robot(robot, cal.as_dict())
        after = verify.verify(fitted, q[ok], he.tcp_measured[ok])
        delta = handeye.trims_us(robot, dq)
        new = [int(a + b) for a, b in zip(trims_now[:5], delta, strict=True)]
        v = he.as_dict()
        return {
            "offsets_deg": _r(dq), "offsets_std_deg": _r(cal.std),
            "trims_now_us": list(trims_now[:5]), "trims_new_us": new,
            "rms_before_mm": round(cal.rms_before, 3), "rms_fit_mm": round(cal.rms_fit, 3),
            "rms_leave_one_out_mm": round(cal.rms_cv, 3),
            "rms_points_mm": round(he.rms_points_mm, 3),
            "sheet": {k[6:]: round(x, 3) for k, x in v.items() if k.startswith("sheet_")},
            "mount": {k[6:]: round(x, 3) for k, x in v.items() if k.startswith("mount_")},
            "table_before": self._table(robot, rows, he.tcp_measured),
            "table_after_rms_mm": round(after.distance_stats.rms, 3),
            "poses": len(rows),
            "retake": [rows[i].index + 1 for i in sorted(retake)],
        }  # fmt: skip

    async def fit(self, robot: Any, trims_now: list[int]) -> dict:
        async with self.work:
            result = await asyncio.to_thread(self._fit, robot, trims_now)
        s = self._session()
        s.fit = result
        return result
