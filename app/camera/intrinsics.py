"""Camera calibration from photos of the ChArUco board (OpenCV's CharucoDetector and
calibrateCamera), with the checks that refuse a poor one, and the camera file (JSON)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from app.camera import markers
from app.camera.photo import PhotoError, decode
from kinematics.camera.targets import Targets

MIN_CORNERS = 8  # of one photo's board corners
MIN_PHOTOS = 6
MAX_RMS_PX = 1.0
MIN_COVERAGE = 0.5  # share of a 4x4 grid of the image the board's corners reached
MIN_TILT_DEG = 15.0
MAX_FOCAL_STD = 0.01


@dataclass(frozen=True)
class Camera:
    K: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]  # width, height the camera was calibrated at
    rms_px: float = math.nan
    photos: int = 0

    def to_json(self) -> dict:
        return {
            "version": 1,
            "image_size": list(self.size),
            "camera_matrix": self.K.tolist(),
            "distortion": self.dist.ravel().tolist(),
            "reprojection_rms_px": self.rms_px,
            "photos": self.photos,
        }

    @classmethod
    def from_json(cls, data: dict) -> Camera:
        try:
            K = np.array(data["camera_matrix"], dtype=float)
            dist = np.array(data["distortion"], dtype=float)
            w, h = (int(v) for v in data["image_size"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a camera file (missing or bad {exc})") from None
        if K.shape != (3, 3) or dist.size not in (4, 5, 8, 12, 14):
            raise ValueError("not a camera file (camera_matrix 3x3, distortion 5 values)")
        return cls(K, dist, (w, h), float(data.get("reprojection_rms_px", math.nan)),
                   int(data.get("photos", 0)))  # fmt: skip


def save(path: Path, cam: Camera) -> None:
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(cam.to_json(), indent=1))
    tmp.replace(path)


def load(path: Path) -> Camera:
    return Camera.from_json(json.loads(Path(path).read_text()))


@dataclass(frozen=True)
class BoardView:
    obj: np.ndarray  # (M, 3) board mm
    img: np.ndarray  # (M, 2) px
    size: tuple[int, int]


def board_view(t: Targets, gray: np.ndarray) -> BoardView | str:
    """The board's corners in one photo, or why the photo does not count."""
    b = markers.board(t)
    det = cv2.aruco.CharucoDetector(b)
    corners, ids, _mc, _mi = det.detectBoard(gray)
    n = 0 if ids is None else len(ids)
    if n < MIN_CORNERS:
        return (
            f"{n} board corners found (need {MIN_CORNERS}): get the whole board in the photo, sharp"
        )
    obj, img = b.matchImagePoints(corners, ids)
    return BoardView(obj.reshape(-1, 3), img.reshape(-1, 2), (gray.shape[1], gray.shape[0]))


@dataclass(frozen=True)
class Calibration:
    camera: Camera
    used: int
    skipped: dict[int, str]  # photo index -> why it did not count
    coverage: float
    tilts_deg: list[float]
    focal_std: float  # relative standard error of fx


def _coverage(views: list[BoardView], size: tuple[int, int]) -> float:
    w, h = size
    cells = set()
    for v in views:
        for x, y in v.img:
            cells.add((min(3, int(4 * x / w)), min(3, int(4 * y / h))))
    return len(cells) / 16


def calibrate(t: Targets, photos: list[bytes]) -> Calibration:
    """A checked calibration; PhotoError naming what to change when it is not good enough."""
    views: list[BoardView] = []
    skipped: dict[int, str] = {}
    for k, data in enumerate(photos):
        try:
            v = board_view(t, decode(data))
        except PhotoError as exc:
            v = exc.message
        if isinstance(v, str):
            skipped[k] = v
        elif views and v.size != views[0].size:
            skipped[k] = (
                f"{v.size[0]}x{v.size[1]}, not {views[0].size[0]}x{views[0].size[1]} as the first"
            )
        else:
            views.append(v)
    if len(views) < MIN_PHOTOS:
        why = "; ".join(f"photo {k + 1}: {m}" for k, m in list(skipped.items())[:4])
        raise PhotoError(
            "too_few_photos",
            f"{len(views)} of {len(photos)} photos showed the board (need {MIN_PHOTOS}, 10 is "
            f"good){': ' + why if why else ''}",
        )
    size = views[0].size
    rms, K, dist, rvecs, _tvecs, std_int, _se, _pe = cv2.calibrateCameraExtended(
        [v.obj.astype(np.float32) for v in views],
        [v.img.astype(np.float32) for v in views],
        size, None, None,
    )  # fmt: skip
    normals = [cv2.Rodrigues(r)[0][:, 2] for r in rvecs]
    tilts = [float(np.degrees(np.arccos(min(1.0, abs(n[2]))))) for n in normals]
    coverage = _coverage(views, size)
    focal_std = float(std_int[0, 0] / K[0, 0])
    if rms > MAX_RMS_PX:
        raise PhotoError(
            "poor_calibration",
            f"reprojection error {rms:.2f} px (allowed {MAX_RMS_PX}): some photos are blurred "
            "or the board is not flat; retake those, the board flat on a table",
        )
    if coverage < MIN_COVERAGE:
        raise PhotoError(
            "poor_coverage",
            f"the board reached only {coverage:.0%} of the image (need {MIN_COVERAGE:.0%}): "
            "photograph it in the corners and edges of the view too",
        )
    tilted = [n[:2] / np.linalg.norm(n[:2]) for n, a in zip(normals, tilts, strict=True)
              if a >= MIN_TILT_DEG]  # fmt: skip
    cosines = [float(a @ b) for a in tilted for b in tilted]
    spread = float(np.degrees(np.arccos(np.clip(min(cosines, default=1.0), -1, 1))))
    if len(tilted) < 3:
        raise PhotoError(
            "poor_tilt",
            f"only {len(tilted)} photos show the board tilted by {MIN_TILT_DEG:g} deg or more "
            "(need 3): tilt the board 20-45 deg, toward and away from the camera and sideways",
        )
    if spread < 60.0:
        raise PhotoError(
            "one_side",
            "all photos from one side: tilt the board the other way too (left, right, toward "
            "and away from the camera)",
        )
    if focal_std > MAX_FOCAL_STD:
        raise PhotoError(
            "poor_calibration",
            f"the focal length is uncertain by {focal_std:.1%} (allowed {MAX_FOCAL_STD:.0%}): add "
            "photos with the board tilted and nearer the camera",
        )
    cam = Camera(K, dist.ravel(), size, float(rms), len(views))
    return Calibration(cam, len(views), skipped, coverage, tilts, focal_std)
