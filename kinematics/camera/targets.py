"""The printed targets' geometry (targets.toml) and the 3-D corners of every marker.

Corner order is OpenCV's for a marker seen from the front: top-left, top-right, bottom-right,
bottom-left, where "up" is the marker's +v axis in its face frame.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path

import numpy as np

from kinematics.camera import poses

TARGETS_FILE = Path(__file__).resolve().parent / "targets.toml"

# Outward normal, in-plane right (u) and up (v) axes of each cube face, cube frame.
_FACES = {
    "+z": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "+x": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "-x": ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    "+y": ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    "-y": ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
}


@dataclass(frozen=True)
class Charuco:
    squares_x: int
    squares_y: int
    square_mm: float
    marker_mm: float
    first_id: int

    @property
    def n_markers(self) -> int:
        return (self.squares_x * self.squares_y) // 2

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(range(self.first_id, self.first_id + self.n_markers))


@dataclass(frozen=True)
class Sheet:
    width_mm: float
    height_mm: float
    marker_mm: float
    ids: tuple[int, ...]
    centres: tuple[tuple[float, float], ...]
    outline_radius_mm: float
    base_origin_mm: tuple[float, float, float]
    base_yaw_deg: float
    base_yaw_sigma_deg: float
    scale_bar_mm: float

    def base(self) -> np.ndarray:
        """Nominal ``T_sheet_base``: the arm's base frame as the outline places it."""
        return poses.transform(poses.yaw(self.base_yaw_deg), self.base_origin_mm)


@dataclass(frozen=True)
class Cube:
    edge_mm: float
    marker_mm: float
    faces: tuple[str, ...]
    ids: tuple[int, ...]
    mount_mm: tuple[float, float, float]
    mount_rotvec_deg: tuple[float, float, float]
    mount_roll_sigma_deg: float

    def mount(self) -> np.ndarray:
        """Nominal ``T_tcp_cube``."""
        return poses.transform(np.radians(self.mount_rotvec_deg), self.mount_mm)

    def face_normals_tcp(self) -> np.ndarray:
        """(M, 3) outward normals of the marked faces in the TCP frame (nominal mount)."""
        R = self.mount()[:3, :3]
        return np.array([R @ np.asarray(_FACES[f][0], dtype=float) for f in self.faces])

    def face_frame(self, face: str) -> np.ndarray:
        """``T_cube_face``: the face's centre, u right, v up, z out of the cube."""
        n, u, v = (np.asarray(a, dtype=float) for a in _FACES[face])
        T = np.eye(4)
        T[:3, :3] = np.column_stack([u, v, n])
        T[:3, 3] = n * self.edge_mm / 2
        return T


@dataclass(frozen=True)
class Targets:
    dictionary: str
    charuco: Charuco
    sheet: Sheet
    cube: Cube

    def as_dict(self) -> dict:
        return asdict(self)

    def sheet_corners(self) -> dict[int, np.ndarray]:
        """Marker id -> (4, 3) corners in the sheet frame."""
        s = self.sheet
        return {
            i: _square(np.eye(4), s.marker_mm, (cx, cy))
            for i, (cx, cy) in zip(s.ids, s.centres, strict=True)
        }

    def cube_corners(self) -> dict[int, np.ndarray]:
        """Marker id -> (4, 3) corners in the cube frame."""
        c = self.cube
        return {
            i: _square(c.face_frame(f), c.marker_mm, (0.0, 0.0))
            for i, f in zip(c.ids, c.faces, strict=True)
        }

    def cube_faces(self) -> dict[int, np.ndarray]:
        """Marker id -> ``T_cube_face``."""
        return {
            i: self.cube.face_frame(f) for i, f in zip(self.cube.ids, self.cube.faces, strict=True)
        }


def _square(T_target_face: np.ndarray, size: float, centre: tuple[float, float]) -> np.ndarray:
    h = size / 2
    cx, cy = centre
    local = np.array(
        [[cx - h, cy + h, 0], [cx + h, cy + h, 0], [cx + h, cy - h, 0], [cx - h, cy - h, 0]]
    )
    return poses.apply(T_target_face, local)


def parse(data: dict) -> Targets:
    """Targets from the TOML's tables; a missing or mistyped field raises ValueError naming it."""
    try:
        sheet = dict(data["sheet"])
        sheet["ids"] = tuple(int(i) for i in sheet["ids"])
        sheet["centres"] = tuple((float(x), float(y)) for x, y in sheet["centres"])
        sheet["base_origin_mm"] = tuple(float(v) for v in sheet["base_origin_mm"])
        cube = dict(data["cube"])
        cube["faces"] = tuple(cube["faces"])
        cube["ids"] = tuple(int(i) for i in cube["ids"])
        cube["mount_mm"] = tuple(float(v) for v in cube["mount_mm"])
        cube["mount_rotvec_deg"] = tuple(float(v) for v in cube["mount_rotvec_deg"])
        t = Targets(
            str(data["dictionary"]), Charuco(**data["charuco"]), Sheet(**sheet), Cube(**cube)
        )
    except (KeyError, TypeError) as exc:
        raise ValueError(f"targets file: missing or invalid field {exc}") from None
    if len(t.sheet.ids) != len(t.sheet.centres) or len(t.cube.ids) != len(t.cube.faces):
        raise ValueError("targets file: each marker needs one id")
    if any(f not in _FACES for f in t.cube.faces):
        raise ValueError(f"targets file: cube faces are {', '.join(_FACES)}")
    used = [*t.charuco.ids, *t.sheet.ids, *t.cube.ids]
    if len(set(used)) != len(used):
        raise ValueError("targets file: board, sheet and cube must not share marker ids")
    return t


@cache
def load(path: Path = TARGETS_FILE) -> Targets:
    return parse(tomllib.loads(Path(path).read_text()))
