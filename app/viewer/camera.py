"""Where the 3D view's camera goes: the arm's whole reach in view, at any canvas size.

``reach_points``: points (metres, world frame) spanning what the drawn arm can cover inside its
joint limits (from the kinematics: link frames and fingertips over the limit corners and a
fixed sample of in-limit poses, plus the drawn radius and the plinth). ``fit`` places a
perspective camera looking along a given direction at their centre, at the shortest distance
from which all of them project inside the canvas with a margin, for the canvas's vertical
field of view and aspect. ``PRESETS`` are the named view directions (from the arm towards the
camera).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .geometry import MM

# From the look-at point towards the camera; z is up.
PRESETS: dict[str, tuple[float, float, float]] = {
    "default": (0.55, -0.85, 0.45),  # three-quarter view from the front right, a little above
    "front": (1.0, 0.0, 0.3),  # facing the arm along its home reach (+x)
    "side": (0.0, -1.0, 0.3),  # from its right: the reach goes left to right
    "top": (-0.02, 0.0, 1.0),  # from above, the reach (+x) up the screen (a hair off the pole)
}
MARGIN = 0.88  # the box's corners stay within this share of the half-width and half-height
PAD_MM = 25.0  # the drawn link radius, the joint spheres, the fingers' width
FINGER_MM = 40.0  # the fingers hang this far past the TCP along the tool's z axis
PLINTH_MM = 45.0
SAMPLES = 256


@dataclass(frozen=True)
class View:
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


def reach_points(robot) -> np.ndarray:
    """(N, 3) points, metres, spanning what the arm's drawing can cover within its limits: the
    link frames and fingertips over the limit corners and a fixed sample of in-limit poses,
    pushed out from their centre by the drawn radius, and the plinth's rim on the floor."""
    lo = np.array([j.min_deg for j in robot.joints], dtype=float)
    hi = np.array([j.max_deg for j in robot.joints], dtype=float)
    bits = itertools.product((0, 1), repeat=len(lo))
    corners = [np.where(np.array(b, dtype=bool), hi, lo) for b in bits]
    rng = np.random.default_rng(12)
    samples = rng.uniform(lo, hi, (SAMPLES, len(lo)))
    points = []
    for q in [np.asarray(robot.home, dtype=float), *corners, *samples]:
        F = robot.link_frames(q)
        tcp = F[-1]
        points += [F[:, :3, 3], (tcp[:3, 3] + tcp[:3, 2] * FINGER_MM)[None, :]]
    P = np.concatenate(points)
    centre = P.mean(axis=0)
    out = P - centre
    out *= 1 + PAD_MM / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1.0)
    t = np.radians(np.arange(0, 360, 30))
    rim = np.stack([PLINTH_MM * np.cos(t), PLINTH_MM * np.sin(t), np.zeros_like(t)], axis=1)
    return np.concatenate([centre + out, rim]) * MM


def reach_box(robot) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners, metres, of the box around ``reach_points``."""
    P = reach_points(robot)
    return P.min(axis=0), P.max(axis=0)


def _basis(direction: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    forward = -direction / np.linalg.norm(direction)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-6:  # looking straight along "up"
        right = np.cross(forward, np.array([1.0, 0.0, 0.0]))
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def fits(points: np.ndarray, eye: np.ndarray, basis, tan_h: float, tan_v: float) -> bool:
    """Every point in front of the camera and inside ``MARGIN`` of the canvas."""
    forward, right, upv = basis
    v = points - eye
    z = v @ forward
    if np.any(z <= 1e-3):
        return False
    x = np.abs(v @ right) / z
    y = np.abs(v @ upv) / z
    return bool(np.all(x <= tan_h * MARGIN) and np.all(y <= tan_v * MARGIN))


def fit(
    points: np.ndarray,
    direction,
    fov_v: float,
    aspect: float,
    up=(0.0, 0.0, 1.0),
) -> View:
    """The camera looking along ``-direction`` at the centre of the points' box, as near as
    it can be with every point on the canvas (``fov_v``: vertical field of view, radians;
    ``aspect``: width / height)."""
    corners = np.asarray(points, dtype=float)
    centre = (corners.min(axis=0) + corners.max(axis=0)) / 2
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    upv = np.asarray(up, dtype=float)
    basis = _basis(d, upv)
    tan_v = float(np.tan(fov_v / 2))
    tan_h = tan_v * max(aspect, 1e-3)
    near, far = 0.0, 1.0
    while not fits(corners, centre + d * far, basis, tan_h, tan_v):
        far *= 2
        if far > 1e4:
            break
    for _ in range(40):  # bisection: the fit is monotonic in the distance
        mid = (near + far) / 2
        if fits(corners, centre + d * mid, basis, tan_h, tan_v):
            far = mid
        else:
            near = mid
    eye = centre + d * far
    return View(_triple(eye), _triple(centre), _triple(upv))


def _triple(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def apply(client, view: View) -> None:
    """Put a viser client's camera at ``view`` (position first: viser moves the look-at point
    with it, so the look-at is set after)."""
    cam = client.camera
    with client.atomic():
        cam.up_direction = view.up
        cam.position = view.position
        cam.look_at = view.look_at
