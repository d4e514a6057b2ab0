"""The targets' markers as OpenCV sees them: the dictionary, the ChArUco board, a marker's
cells (for the SVG printables and the rendered photos) and a tuned detector."""

from __future__ import annotations

from functools import cache

import cv2
import numpy as np

from kinematics.camera.targets import Targets


@cache
def dictionary(name: str) -> cv2.aruco.Dictionary:
    code = getattr(cv2.aruco, name, None)
    if not isinstance(code, int):
        raise ValueError(f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50)")
    return cv2.aruco.getPredefinedDictionary(code)


def board(t: Targets) -> cv2.aruco.CharucoBoard:
    c = t.charuco
    ids = np.array(c.ids, dtype=np.int32)
    return cv2.aruco.CharucoBoard(
        (c.squares_x, c.squares_y), c.square_mm, c.marker_mm, dictionary(t.dictionary), ids
    )


def cells(t: Targets, marker_id: int) -> np.ndarray:
    """The marker's cells, border included, True where black ((bits + 2) square)."""
    d = dictionary(t.dictionary)
    n = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, marker_id, n, borderBits=1)
    return img < 128


def marker_image(t: Targets, marker_id: int, side_px: int) -> np.ndarray:
    """The marker drawn ``side_px`` square, 0 black, 255 white (its cells scaled exactly)."""
    c = cells(t, marker_id)
    if side_px % c.shape[0]:
        raise ValueError(f"side_px {side_px} is not a multiple of {c.shape[0]} cells")
    k = side_px // c.shape[0]
    return np.where(np.kron(c, np.ones((k, k), dtype=bool)), 0, 255).astype(np.uint8)


def detector(t: Targets) -> cv2.aruco.ArucoDetector:
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 4
    p.cornerRefinementMaxIterations = 50
    p.cornerRefinementMinAccuracy = 0.01
    return cv2.aruco.ArucoDetector(dictionary(t.dictionary), p)


def refine_edges(gray: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """A marker's four corners (4, 2) moved to where its straight edges meet.

    OpenCV's corner refinements find the corner of a blurred L-shaped step inside the true
    corner (the blur rounds it off: about 0.25 px at a phone's blur), which shrinks a small
    marker and puts it too far away. The middle 70 % of each edge is straight; its points of
    steepest intensity change (sub-pixel, across the edge) are unbiased by a symmetric blur.
    Lines fitted through them meet at the corners."""
    q = np.asarray(quad, dtype=np.float64).reshape(4, 2)
    centre = q.mean(axis=0)
    side = float(np.mean(np.linalg.norm(q - np.roll(q, 1, axis=0), axis=1)))
    half = min(4.0, side / 12)  # within the border cell and the white margin around it
    offsets = np.arange(-half, half + 1e-9, 0.25)
    img = gray.astype(np.float32)
    lines = []
    for k in range(4):
        p0, p1 = q[k], q[(k + 1) % 4]
        L = float(np.linalg.norm(p1 - p0))
        t = (p1 - p0) / L
        n = np.array([t[1], -t[0]])
        if n @ ((p0 + p1) / 2 - centre) < 0:
            n = -n  # outward: dark (the border) to light (the margin)
        s = np.linspace(0.15, 0.85, max(8, int(L / 2)))
        base = p0 + np.outer(s * L, t)  # (m, 2)
        pts = base[:, None, :] + offsets[None, :, None] * n  # (m, k, 2)
        prof = cv2.remap(img, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32),
                         cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        grad = np.gradient(prof.astype(np.float64), axis=1)
        i = np.clip(np.argmax(grad, axis=1), 1, len(offsets) - 2)
        rows = np.arange(len(s))
        g0, g1, g2 = grad[rows, i - 1], grad[rows, i], grad[rows, i + 1]
        den = g0 - 2 * g1 + g2
        frac = np.where(np.abs(den) > 1e-9, 0.5 * (g0 - g2) / np.where(den == 0, 1, den), 0.0)
        edge = base + ((offsets[i] + np.clip(frac, -1, 1) * 0.25)[:, None]) * n
        ok = g1 > 0.25 * np.max(g1)  # a real step, not noise (a covered stretch)
        if ok.sum() < 4:
            return q
        mean = edge[ok].mean(axis=0)
        _, _, vt = np.linalg.svd(edge[ok] - mean)
        lines.append((mean, vt[0]))
    out = np.empty((4, 2))
    for k in range(4):
        (a, da), (b, db) = lines[k - 1], lines[k]
        M = np.column_stack([da, -db])
        if abs(np.linalg.det(M)) < 1e-6:
            return q
        u = np.linalg.solve(M, b - a)
        out[k] = a + u[0] * da
    if np.max(np.linalg.norm(out - q, axis=1)) > 2.0:
        return q  # the fit went astray (an occluded edge): keep the detector's corners
    return out
