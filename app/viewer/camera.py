"""Where the 3D view's camera goes: the arm as it stands, filling the view, at any canvas size.

``pose_points``: points (metres, world frame) around the arm as drawn at one pose (from the
kinematics: link frames and fingertips, plus the drawn radius and the plinth). The view is
framed on them when it opens and when a view button (Reset, Front, Side, Top) is pressed, not
on the whole reach: framed on the reach, the arm filled a small part of a phone's view. In
between, the person's own orbit and zoom stand. ``fit`` places a
perspective camera looking along a given direction at their centre, at the shortest distance
from which all of them project inside the canvas with a margin, for the canvas's vertical
field of view and aspect. ``PRESETS`` are the named view directions (from the arm towards the
camera).
"""

from __future__ import annotations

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
CENTRING_STEPS = 4  # of fit's look-at point: each leaves a few % of the last offset


@dataclass(frozen=True)
class View:
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


def pose_points(robot, q) -> np.ndarray:
    """(N, 3) points, metres, around the arm as drawn at joint angles ``q`` (degrees): its
    link frames and the fingers' tips (either way along the tool's z axis), pushed out from
    their centre by the drawn radius, and the plinth's rim on the floor."""
    F = robot.link_frames(np.asarray(q, dtype=float))
    tcp = F[-1]
    tips = tcp[:3, 3] + np.outer((FINGER_MM, -FINGER_MM), tcp[:3, 2])
    P = np.concatenate([F[:, :3, 3], tips])
    centre = P.mean(axis=0)
    out = P - centre
    out *= 1 + PAD_MM / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1.0)
    t = np.radians(np.arange(0, 360, 30))
    rim = np.stack([PLINTH_MM * np.cos(t), PLINTH_MM * np.sin(t), np.zeros_like(t)], axis=1)
    return np.concatenate([centre + out, rim]) * MM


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


def _distance(points, centre, d, basis, tan_h: float, tan_v: float) -> float:
    """The nearest distance from ``centre`` along ``d`` with every point inside the margin."""
    near, far = 0.0, 1.0
    while not fits(points, centre + d * far, basis, tan_h, tan_v):
        far *= 2
        if far > 1e4:
            break
    for _ in range(40):  # bisection: the fit is monotonic in the distance
        mid = (near + far) / 2
        if fits(points, centre + d * mid, basis, tan_h, tan_v):
            far = mid
        else:
            near = mid
    return far


def fit(
    points: np.ndarray,
    direction,
    fov_v: float,
    aspect: float,
    up=(0.0, 0.0, 1.0),
) -> View:
    """The camera looking along ``-direction`` at the points, as near as it can be with every
    point on the canvas (``fov_v``: vertical field of view, radians; ``aspect``: width /
    height). The look-at point starts at the centre of the points' box and is moved across
    the view until their picture is centred on the canvas (in perspective the box's centre
    is not the picture's), so the nearer side does not hold the camera back alone."""
    P = np.asarray(points, dtype=float)
    centre = (P.min(axis=0) + P.max(axis=0)) / 2
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    upv = np.asarray(up, dtype=float)
    basis = _basis(d, upv)
    forward, right, upc = basis
    tan_v = float(np.tan(fov_v / 2))
    tan_h = tan_v * max(aspect, 1e-3)
    dist = _distance(P, centre, d, basis, tan_h, tan_v)
    for _ in range(CENTRING_STEPS):
        v = P - (centre + d * dist)
        z = v @ forward
        x, y = (v @ right) / z, (v @ upc) / z
        centre = centre + dist * ((x.max() + x.min()) / 2 * right + (y.max() + y.min()) / 2 * upc)
        dist = _distance(P, centre, d, basis, tan_h, tan_v)
    return View(_triple(centre + d * dist), _triple(centre), _triple(upv))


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
