"""One photo -> the gripper cube's pose in the base sheet's frame and the TCP in the arm's
base frame: ArUco detection with sub-pixel corners, PnP for the sheet (planar, IPPE) and the
cube (its visible faces together), both refined by Levenberg-Marquardt."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.camera import markers
from app.camera.intrinsics import Camera
from app.camera.photo import SHARP_MIN, PhotoError, decode, sharpness
from kinematics.camera import handeye, poses
from kinematics.camera.targets import Targets

MIN_SHEET_MARKERS = 3
OUTLIER_PX = 0.6  # a sheet marker this far off the others' pose is left out (partly hidden)
MIN_MARKER_PX = 24.0  # a marker's side in the photo below this: too far, too coarse


@dataclass(frozen=True)
class Located:
    T_cam_sheet: np.ndarray
    T_cam_cube: np.ndarray
    T_sheet_cube: np.ndarray
    tcp_base_mm: np.ndarray  # (3,) with the placement given
    quality: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "tcp_mm": [round(float(v), 3) for v in self.tcp_base_mm],
            "cube_in_sheet_mm": [round(float(v), 3) for v in self.T_sheet_cube[:3, 3]],
            "quality": self.quality,
        }


def _side_px(c: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))


def _reprojection(obj: np.ndarray, img: np.ndarray, cam: Camera, T: np.ndarray) -> float:
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    proj, _ = cv2.projectPoints(obj, rvec, T[:3, 3], cam.K, cam.dist)
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))


def _marker_errors(obj: np.ndarray, img: np.ndarray, cam: Camera, T: np.ndarray) -> np.ndarray:
    """RMS reprojection error (px) of each marker (4 rows each)."""
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    proj, _ = cv2.projectPoints(obj, rvec, T[:3, 3], cam.K, cam.dist)
    d2 = np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1).reshape(-1, 4)
    return np.sqrt(d2.mean(axis=1))


def _pnp(
    obj: np.ndarray, img: np.ndarray, cam: Camera, planes: list[tuple[np.ndarray, slice]]
) -> tuple[np.ndarray, float]:
    """``T_cam_target`` from all points, started from the best of the candidates that each
    plane alone gives (IPPE: a small square has two; the other planes tell them apart),
    then refined over all points. ``planes``: (T_target_plane, rows of that plane)."""
    best, best_err = None, np.inf
    for T_tp, rows in planes:
        local = poses.apply(poses.invert(T_tp), obj[rows])
        local[:, 2] = 0.0
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            local, img[rows], cam.K, cam.dist, flags=cv2.SOLVEPNP_IPPE
        )
        for r, tv in zip(rvecs[:n], tvecs[:n], strict=True):
            T = poses.transform(r.ravel(), tv.ravel()) @ poses.invert(T_tp)
            err = _reprojection(obj, img, cam, T)
            if err < best_err:
                best, best_err = T, err
    if best is None:
        raise PhotoError("pose_failed", "the markers' pose could not be solved: retake the photo")
    rvec, _ = cv2.Rodrigues(best[:3, :3])
    tvec = best[:3, 3].reshape(3, 1).copy()
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, cam.K, cam.dist, rvec, tvec)
    T = poses.transform(rvec.ravel(), tvec.ravel())
    return T, _reprojection(obj, img, cam, T)


def locate_gray(
    t: Targets,
    cam: Camera,
    gray: np.ndarray,
    T_sheet_base: np.ndarray | None = None,
    T_tcp_cube: np.ndarray | None = None,
) -> Located:
    w, h = gray.shape[1], gray.shape[0]
    if (w, h) != tuple(cam.size):
        raise PhotoError(
            "camera_mismatch",
            f"the photo is {w}x{h} but the camera was calibrated at {cam.size[0]}x{cam.size[1]}: "
            "take the photos with the calibrated camera at that size, or calibrate this one "
            "(photograph the ChArUco board about 10 times)",
        )
    corners, ids, _rej = markers.detector(t).detectMarkers(gray)
    found = {}
    if ids is not None:
        found = {
            int(i): markers.refine_edges(gray, c) for i, c in zip(ids.ravel(), corners, strict=True)
        }
    sheet_ref, cube_ref = t.sheet_corners(), t.cube_corners()
    sheet = {i: c for i, c in found.items() if i in sheet_ref}
    cube = {i: c for i, c in found.items() if i in cube_ref}
    n_sheet = len(t.sheet.ids)
    if not sheet and not cube:
        if sharpness(gray) < SHARP_MIN:
            raise PhotoError(
                "blurred",
                "the photo is blurred (no marker can be read): hold the phone still, tap the "
                "screen to focus on the sheet, use more light",
            )
        raise PhotoError(
            "no_markers",
            "no markers in the photo: photograph the base sheet and the gripper cube together, "
            "from 0.4-0.6 m, the whole sheet in view",
        )
    sides = [_side_px(c) for c in found.values()]
    if sides and float(np.median(sides)) < MIN_MARKER_PX:
        raise PhotoError(
            "too_far",
            f"the markers are too small in the photo ({np.median(sides):.0f} px across; need "
            f"{MIN_MARKER_PX:.0f}): move the camera to 0.4-0.6 m from the cube",
        )
    if len(sheet) < MIN_SHEET_MARKERS:
        raise PhotoError(
            "no_sheet",
            f"the base sheet is missing: {len(sheet)} of its {n_sheet} markers found (need "
            f"{MIN_SHEET_MARKERS}); get the whole sheet into the photo with the cube",
        )
    if not cube:
        raise PhotoError(
            "no_cube",
            f"the gripper cube is missing (the sheet's {len(sheet)} markers were found): turn "
            "the camera or the arm so that a face of the cube shows, unhidden",
        )
    if len(cube) < 2:
        raise PhotoError(
            "one_face",
            "only one face of the gripper cube shows: one face alone leaves its tilt ambiguous; "
            "move the camera toward the cube's corner so that two or three faces show",
        )
    obj_s = np.vstack([sheet_ref[i] for i in sheet]).astype(np.float64)
    img_s = np.vstack(list(sheet.values())).astype(np.float64)
    obj_c = np.vstack([cube_ref[i] for i in cube]).astype(np.float64)
    img_c = np.vstack(list(cube.values())).astype(np.float64)
    T_cs, rms_s = _pnp(obj_s, img_s, cam, [(np.eye(4), slice(None))])
    per = _marker_errors(obj_s, img_s, cam, T_cs)
    keep = per <= max(OUTLIER_PX, 3 * float(np.median(per)))
    if not keep.all() and keep.sum() >= MIN_SHEET_MARKERS:  # a marker partly hidden (the arm)
        rows = np.repeat(keep, 4)
        obj_s, img_s = obj_s[rows], img_s[rows]
        T_cs, rms_s = _pnp(obj_s, img_s, cam, [(np.eye(4), slice(None))])
    faces = t.cube_faces()
    planes = [(faces[i], slice(4 * k, 4 * k + 4)) for k, i in enumerate(cube)]
    T_cc, rms_c = _pnp(obj_c, img_c, cam, planes)
    T_sc = poses.invert(T_cs) @ T_cc
    T_sb = t.sheet.base() if T_sheet_base is None else T_sheet_base
    T_tc = t.cube.mount() if T_tcp_cube is None else T_tcp_cube
    tcp = handeye.tcp_in_base(T_sc[None], T_sb, T_tc)[0]
    side_sheet = float(np.median([_side_px(c) for c in sheet.values()]))
    side_cube = max(_side_px(c) for c in cube.values())
    quality = {
        "sheet_markers": len(sheet),
        "sheet_markers_of": n_sheet,
        "cube_faces": len(cube),
        "reprojection_px": {"sheet": round(rms_s, 3), "cube": round(rms_c, 3)},
        "marker_px": {"sheet": round(side_sheet, 1), "cube": round(side_cube, 1)},
        "distance_m": round(float(np.linalg.norm(T_cc[:3, 3])) / 1000, 3),
    }
    return Located(T_cs, T_cc, T_sc, tcp, quality)


def locate(t: Targets, cam: Camera | None, data: bytes, **placement) -> Located:
    """Photo bytes -> Located; PhotoError naming what is missing and what to do."""
    if cam is None:
        raise PhotoError(
            "uncalibrated",
            "the camera is not calibrated: photograph the ChArUco board about 10 times (tilted, "
            "all over the view) and calibrate first",
        )
    return locate_gray(t, cam, decode(data), **placement)
