"""Synthetic photos of the printed targets, for the tests, the benchmark and the docs' picture.

A photo is ray-traced per pixel through a known camera (pinhole plus OpenCV's lens
distortion): every pixel's ray is intersected with each target's plane and the target's
texture sampled there, at twice the resolution and then averaged down (anti-aliased edges).
Then blur, uneven light, sensor noise and JPEG, as a phone does to a photo.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from app.camera import markers
from kinematics.camera import poses
from kinematics.camera.targets import Targets

PPMM = 6  # texture pixels per mm
INK, PAPER, TABLE = 25, 235, 105


@dataclass(frozen=True)
class CameraModel:
    K: np.ndarray  # (3, 3)
    dist: np.ndarray  # (5,) k1 k2 p1 p2 k3
    size: tuple[int, int]  # width, height


def phone_camera(width: int = 1280, height: int = 720) -> CameraModel:
    """A phone's main camera at 1280x720 (about 70 degrees across), a little barrel."""
    f = 0.72 * width
    K = np.array([[f, 0, width / 2 + 7.5], [0, f * 1.002, height / 2 - 4.0], [0, 0, 1]])
    return CameraModel(K, np.array([0.08, -0.21, 0.0006, -0.0004, 0.12]), (width, height))


@dataclass(frozen=True)
class Texture:
    image: np.ndarray  # uint8 gray
    A: np.ndarray  # (2, 3): plane (u, v, 1) mm -> texture (col, row)
    extent: np.ndarray  # (4, 2) the textured rectangle's corners, plane mm


def _texture(image: np.ndarray, A: np.ndarray) -> Texture:
    h, w = image.shape
    Ainv = cv2.invertAffineTransform(A.astype(np.float64))
    px = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    return Texture(image, A, px @ Ainv[:, :2].T + Ainv[:, 2])


def sheet_texture(t: Targets) -> Texture:
    s = t.sheet
    W, H = round(s.width_mm * PPMM), round(s.height_mm * PPMM)
    img = np.full((H, W), PAPER, np.uint8)
    side = round(s.marker_mm * PPMM)
    for mid, (cx, cy) in zip(s.ids, s.centres, strict=True):
        c0, r0 = (
            round((cx - s.marker_mm / 2) * PPMM),
            round((s.height_mm - cy - s.marker_mm / 2) * PPMM),
        )
        m = markers.marker_image(t, mid, side)
        img[r0 : r0 + side, c0 : c0 + side] = np.where(m == 0, INK, PAPER)
    bx, by, _ = s.base_origin_mm
    centre = (round(bx * PPMM), round((s.height_mm - by) * PPMM))
    cv2.circle(img, centre, round(s.outline_radius_mm * PPMM), INK, 2 * PPMM // 3, cv2.LINE_AA)
    a = np.radians(s.base_yaw_deg)
    tip = (round(centre[0] + np.cos(a) * 40 * PPMM), round(centre[1] - np.sin(a) * 40 * PPMM))
    cv2.arrowedLine(img, centre, tip, INK, PPMM, cv2.LINE_AA, tipLength=0.25)
    A = np.array([[PPMM, 0, -0.5], [0, -PPMM, s.height_mm * PPMM - 0.5]], dtype=float)
    return _texture(img, A)


def face_texture(t: Targets, marker_id: int) -> Texture:
    c = t.cube
    side = round(c.edge_mm * PPMM)
    img = np.full((side, side), PAPER, np.uint8)
    m = round(c.marker_mm * PPMM)
    o = (side - m) // 2
    img[o : o + m, o : o + m] = np.where(markers.marker_image(t, marker_id, m) == 0, INK, PAPER)
    e = c.edge_mm / 2
    A = np.array([[PPMM, 0, e * PPMM - 0.5], [0, -PPMM, e * PPMM - 0.5]], dtype=float)
    return _texture(img, A)


def board_texture(t: Targets) -> Texture:
    c = t.charuco
    W, H = round(c.squares_x * c.square_mm * PPMM), round(c.squares_y * c.square_mm * PPMM)
    img = markers.board(t).generateImage((W, H), marginSize=0, borderBits=1)
    img = np.where(img < 128, INK, PAPER).astype(np.uint8)
    return _texture(img, np.array([[PPMM, 0, -0.5], [0, PPMM, -0.5]], dtype=float))


class Renderer:
    """Draws textured planes into one camera's photos (the per-pixel rays are kept)."""

    def __init__(self, cam: CameraModel, supersample: int = 2) -> None:
        self.cam, self.ss = cam, supersample

    @cached_property
    def rays(self) -> np.ndarray:
        w, h = self.cam.size
        s = self.ss
        xs = (np.arange(w * s) + 0.5) / s - 0.5
        ys = (np.arange(h * s) + 0.5) / s - 0.5
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 1, 2)
        und = cv2.undistortPoints(
            grid, self.cam.K, self.cam.dist, None, None, None,
            (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-6),
        )  # fmt: skip
        return und.reshape(h * s, w * s, 2).astype(np.float32)

    def _box(self, T_cam_plane: np.ndarray, extent: np.ndarray) -> tuple[int, int, int, int] | None:
        corners = poses.apply(T_cam_plane, np.column_stack([extent, np.zeros(4)]))
        if np.any(corners[:, 2] <= 1.0):
            w, h = self.cam.size
            return 0, 0, w * self.ss, h * self.ss
        uv, _ = cv2.projectPoints(corners, np.zeros(3), np.zeros(3), self.cam.K, self.cam.dist)
        uv = (uv.reshape(-1, 2) + 0.5) * self.ss
        w, h = self.cam.size[0] * self.ss, self.cam.size[1] * self.ss
        x0, y0 = np.clip(np.floor(uv.min(0)) - 4 * self.ss, 0, [w, h]).astype(int)
        x1, y1 = np.clip(np.ceil(uv.max(0)) + 4 * self.ss, 0, [w, h]).astype(int)
        return None if x1 <= x0 or y1 <= y0 else (x0, y0, x1, y1)

    def draw(self, canvas: np.ndarray, T_cam_plane: np.ndarray, tex: Texture) -> None:
        """Draw ``tex`` lying on the plane z = 0 of ``T_cam_plane`` (mm) into ``canvas``
        (float32, supersampled)."""
        box = self._box(T_cam_plane, tex.extent)
        if box is None:
            return
        x0, y0, x1, y1 = box
        r = self.rays[y0:y1, x0:x1]
        R, o = T_cam_plane[:3, :3].astype(np.float32), T_cam_plane[:3, 3].astype(np.float32)
        n = R[:, 2]
        denom = r[..., 0] * n[0] + r[..., 1] * n[1] + n[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = float(n @ o) / denom
        px, py, pz = s * r[..., 0] - o[0], s * r[..., 1] - o[1], s - o[2]
        u = px * R[0, 0] + py * R[1, 0] + pz * R[2, 0]
        v = px * R[0, 1] + py * R[1, 1] + pz * R[2, 1]
        A = tex.A.astype(np.float32)
        col = A[0, 0] * u + A[0, 1] * v + A[0, 2]
        row = A[1, 0] * u + A[1, 1] * v + A[1, 2]
        h, w = tex.image.shape
        inside = (s > 0) & (col >= -0.5) & (row >= -0.5) & (col <= w - 0.5) & (row <= h - 0.5)
        sampled = cv2.remap(
            tex.image, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ).astype(np.float32)
        region = canvas[y0:y1, x0:x1]
        region[inside] = sampled[inside]

    def canvas(self, rng: np.random.Generator | None = None) -> np.ndarray:
        w, h = self.cam.size
        c = np.full((h * self.ss, w * self.ss), TABLE, np.float32)
        if rng is not None:  # a table with some grain
            grain = cv2.resize(
                rng.normal(0, 12, (h // 16, w // 16)).astype(np.float32), (w * self.ss, h * self.ss)
            )
            c += grain
        return c

    def finish(self, canvas: np.ndarray) -> np.ndarray:
        w, h = self.cam.size
        return cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class Look:
    """How the photo is spoiled: blur (px sigma), light (darkest share), noise, JPEG quality."""

    blur_px: float = 0.8
    light_min: float = 0.6
    noise: float = 3.0
    jpeg_quality: int = 85


def spoil(gray: np.ndarray, look: Look, rng: np.random.Generator) -> bytes:
    """Blur, uneven light, sensor noise, a colour cast, then the photo's JPEG bytes."""
    img = gray.astype(np.float32)
    if look.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), look.blur_px)
    h, w = img.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = rng.uniform(0.2, 0.8) * w, rng.uniform(0.2, 0.8) * h
    spot = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * (0.6 * w) ** 2))
    img *= look.light_min + (1 - look.light_min) * spot
    img += rng.normal(0, look.noise, img.shape).astype(np.float32)
    bgr = np.clip(np.stack([img * 0.93, img, img * 1.04], axis=-1), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, look.jpeg_quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


class Scene:
    """The base sheet and the gripper cube, or the ChArUco board, seen by one camera."""

    def __init__(self, t: Targets, cam: CameraModel) -> None:
        self.t, self.cam = t, cam
        self.renderer = Renderer(cam)
        self.sheet = sheet_texture(t)
        self.faces = {i: face_texture(t, i) for i in t.cube.ids}
        self.board = board_texture(t)

    def arm_photo(
        self,
        T_cam_sheet: np.ndarray,
        T_cam_cube: np.ndarray | None,
        look: Look,
        rng: np.random.Generator,
        *,
        sheet: bool = True,
    ) -> bytes:
        """A photo of the sheet (unless ``sheet`` is False) and the cube (unless None)."""
        rd = self.renderer
        canvas = rd.canvas(rng)
        if sheet:
            rd.draw(canvas, T_cam_sheet, self.sheet)
        if T_cam_cube is not None:
            for mid, T_cube_face in self.t.cube_faces().items():
                T = T_cam_cube @ T_cube_face
                if T[:3, 3] @ T[:3, 2] < 0:  # the face looks at the camera (convex: no other test)
                    rd.draw(canvas, T, self.faces[mid])
        return spoil(rd.finish(canvas), look, rng)

    def board_photo(self, T_cam_board: np.ndarray, look: Look, rng: np.random.Generator) -> bytes:
        rd = self.renderer
        canvas = rd.canvas(rng)
        rd.draw(canvas, T_cam_board, self.board)
        return spoil(rd.finish(canvas), look, rng)


def arm_view(t: Targets, robot, q, T_sheet_base, T_tcp_cube, rng: np.random.Generator, dq=None):
    """(``T_cam_sheet``, ``T_cam_cube``) of a photo of the arm at joints ``q`` (the horns off
    by ``dq``): the camera 0.4-0.6 m from the cube, above it, on the side its most upward
    marked face looks to, aimed between the cube and the arm's base."""
    q_real = np.asarray(q, dtype=float) + (0.0 if dq is None else np.asarray(dq, dtype=float))
    T_sheet_cube = T_sheet_base @ robot.fk(q_real) @ T_tcp_cube
    normals = T_sheet_cube[:3, :3] @ np.array([t.cube.face_frame(f)[:3, 2] for f in t.cube.faces]).T
    two = np.argsort(-normals[2])[:2]  # the two most upward faces, both in view
    d = normals[:, two].sum(axis=1) + np.array([0.0, 0.0, 0.6])
    az = np.radians(np.degrees(np.arctan2(d[1], d[0])) + rng.uniform(-10, 10))
    el = np.radians(float(np.clip(np.degrees(np.arcsin(d[2] / np.linalg.norm(d))), 35, 75)))
    u = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    cube = T_sheet_cube[:3, 3]
    aim = 0.6 * cube + 0.4 * T_sheet_base[:3, 3]
    T_sheet_cam = poses.look_at(cube + rng.uniform(420, 580) * u, aim)
    T_cam_sheet = poses.invert(T_sheet_cam)
    return T_cam_sheet, T_cam_sheet @ T_sheet_cube


def doc_picture(path: str) -> None:
    """docs/camera.md's picture: a good photo (rendered, as the tests make them), with what
    the detection found drawn on it: the markers, the sheet's and the cube's axes."""
    from app.camera import locate
    from app.camera.intrinsics import Camera
    from kinematics.camera import plan
    from kinematics.camera.targets import load
    from kinematics.robot import default_robot

    t, robot, cam = load(), default_robot(), phone_camera()
    q = plan.measuring_poses(robot, 6, face_normals=t.cube.face_normals_tcp())[3]
    rng = np.random.default_rng(3)
    T_cs, T_cc = arm_view(t, robot, q, t.sheet.base(), t.cube.mount(), rng)
    jpeg = Scene(t, cam).arm_photo(T_cs, T_cc, Look(), rng)
    found = locate.locate(t, Camera(cam.K, cam.dist, cam.size), jpeg)
    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    corners, ids, _ = markers.detector(t).detectMarkers(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    cv2.aruco.drawDetectedMarkers(img, corners, ids)
    for T, length in ((found.T_cam_sheet, 60.0), (found.T_cam_cube, 30.0)):
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        cv2.drawFrameAxes(img, cam.K, cam.dist, rvec, T[:3, 3], length, 2)
    x, y, z = found.tcp_base_mm
    cv2.putText(img, f"TCP in base frame: {x:.1f} {y:.1f} {z:.1f} mm", (20, 40),
                cv2.FONT_HERSHEY_SIMPLEX, 0.9, (0, 0, 255), 2, cv2.LINE_AA)  # fmt: skip
    cv2.imwrite(path, img, [cv2.IMWRITE_JPEG_QUALITY, 80])


if __name__ == "__main__":
    import sys

    doc_picture(sys.argv[1] if len(sys.argv) > 1 else "docs/img/camera-good-photo.jpg")
