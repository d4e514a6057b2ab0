"""The printable SVGs are at true scale and carry the markers the geometry file says: each is
rasterized here from its own paths and detected like a photo."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from app.camera import markers, printables
from tests.camera import scenes

T = scenes.TARGETS
PX = 8  # raster px per mm


def fill(img: np.ndarray, x: float, y: float, w: float, h: float) -> None:
    x0, y0 = round(x * PX), round(y * PX)
    img[y0 : round((y + h) * PX), x0 : round((x + w) * PX)] = 0


def rasterize(svg: str) -> np.ndarray:
    w = float(re.search(r'width="([\d.]+)mm"', svg)[1])
    h = float(re.search(r'height="([\d.]+)mm"', svg)[1])
    img = np.full((round(h * PX), round(w * PX)), 255, np.uint8)
    for x, y, ww, hh in re.findall(r'<rect x="([\d.]+)" y="([\d.]+)" width="([\d.]+)" '
                                   r'height="([\d.]+)" fill="#000"', svg):  # fmt: skip
        fill(img, float(x), float(y), float(ww), float(hh))
    for x, y, a, b in re.findall(r"M([\d.]+) ([\d.]+)h([\d.]+)v([\d.]+)h-[\d.]+z", svg):
        fill(img, float(x), float(y), float(a), float(b))
    return img


def test_the_sheet_prints_its_markers_where_the_geometry_says():
    svg = printables.svg(T, "sheet")
    assert 'width="297mm" height="210mm"' in svg and "100 mm: check with a ruler" in svg
    corners, ids, _ = markers.detector(T).detectMarkers(rasterize(svg))
    found = {int(i): c.reshape(4, 2) / PX for i, c in zip(ids.ravel(), corners, strict=True)}
    assert sorted(found) == sorted(T.sheet.ids)
    for i, ref in T.sheet_corners().items():  # sheet y up, the print's y down
        expect = np.column_stack([ref[:, 0], T.sheet.height_mm - ref[:, 1]])
        assert np.max(np.abs(found[i] - expect)) < 0.2, i


def test_the_board_is_the_one_calibration_detects():
    img = rasterize(printables.svg(T, "board"))
    _corners, ids, _, _ = cv2.aruco.CharucoDetector(markers.board(T)).detectBoard(img)
    c = T.charuco
    assert ids is not None and len(ids) == (c.squares_x - 1) * (c.squares_y - 1)


@pytest.mark.parametrize("name", printables.NAMES)
def test_every_printable_has_a_scale_bar(name):
    assert "mm: check with a ruler (print at 100 %" in printables.svg(T, name)
