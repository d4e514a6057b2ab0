"""The targets as SVG at true scale (mm), each with a scale bar to check the printer did not
resize it: the ChArUco board, the base sheet with the base's outline, the cube's five faces."""

from __future__ import annotations

import numpy as np

from app.camera import markers
from kinematics.camera.targets import Targets

NAMES = ("board", "sheet", "cube")


def _svg(width: float, height: float, body: list[str], title: str) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:g}mm" height="{height:g}mm" '
        f'viewBox="0 0 {width:g} {height:g}"><title>{title}</title>'
        f'<rect width="{width:g}" height="{height:g}" fill="#fff"/>' + "".join(body) + "</svg>\n"
    )


def _marker(t: Targets, marker_id: int, x: float, y: float, size: float) -> str:
    """The marker's black cells as one path, top-left corner at (x, y), y down."""
    c = markers.cells(t, marker_id)
    k = size / c.shape[0]
    runs = []
    for r, row in enumerate(c):
        col = 0
        while col < len(row):
            if row[col]:
                end = col
                while end < len(row) and row[end]:
                    end += 1
                runs.append(f"M{x + col * k:.4f} {y + r * k:.4f}h{(end - col) * k:.4f}v{k:.4f}"
                            f"h{-(end - col) * k:.4f}z")  # fmt: skip
                col = end
            else:
                col += 1
    return f'<path d="{"".join(runs)}" fill="#000"/>'


def _scale_bar(x: float, y: float, length: float) -> str:
    ticks = "".join(
        f'<line x1="{x + i * 10:g}" y1="{y}" x2="{x + i * 10:g}" y2="{y - (3 if i % 5 else 5)}" '
        'stroke="#000" stroke-width="0.3"/>'
        for i in range(int(length // 10) + 1)
    )
    return (
        f'<line x1="{x}" y1="{y}" x2="{x + length}" y2="{y}" stroke="#000" stroke-width="0.5"/>'
        + ticks
        + f'<text x="{x + length + 3}" y="{y}" font-size="3.5" font-family="sans-serif">'
        f"{length:g} mm: check with a ruler (print at 100 %, no fit to page)</text>"
    )


def board_svg(t: Targets) -> str:
    c = t.charuco
    W, H = c.squares_x * c.square_mm, c.squares_y * c.square_mm
    m = 15.0
    b = markers.board(t)
    body = []
    with_marker = set()
    for mid, corners in zip(b.getIds().ravel(), b.getObjPoints(), strict=True):
        tl = np.asarray(corners).reshape(4, 3)[0]
        with_marker.add((int(tl[0] // c.square_mm), int(tl[1] // c.square_mm)))
        body.append(_marker(t, int(mid), m + tl[0], m + tl[1], c.marker_mm))
    for i in range(c.squares_x):
        for j in range(c.squares_y):
            if (i, j) not in with_marker:
                body.append(
                    f'<rect x="{m + i * c.square_mm:g}" y="{m + j * c.square_mm:g}" '
                    f'width="{c.square_mm:g}" height="{c.square_mm:g}" fill="#000"/>'
                )
    body.append(_scale_bar(m, H + m + 10, 100.0))
    return _svg(W + 2 * m, H + 2 * m + 15, body, "armpendant ChArUco board")


def sheet_svg(t: Targets) -> str:
    s = t.sheet
    H = s.height_mm
    body = []
    for mid, (cx, cy) in zip(s.ids, s.centres, strict=True):
        h = s.marker_mm / 2
        body.append(_marker(t, mid, cx - h, H - cy - h, s.marker_mm))
    bx, by, _ = s.base_origin_mm
    a = np.radians(s.base_yaw_deg)
    body.append(f'<circle cx="{bx:g}" cy="{H - by:g}" r="{s.outline_radius_mm:g}" fill="none" '
                'stroke="#000" stroke-width="0.7"/>')  # fmt: skip
    tip = (bx + 40 * np.cos(a), H - by - 40 * np.sin(a))
    body.append(f'<line x1="{bx:g}" y1="{H - by:g}" x2="{tip[0]:.3f}" y2="{tip[1]:.3f}" '
                'stroke="#000" stroke-width="1"/>')  # fmt: skip
    body.append(f'<text x="{bx - 30:g}" y="{H - by + 20:g}" font-size="4" font-family="sans-serif">'
                "arm base here, arrow = x (joint 1 at 0)</text>")  # fmt: skip
    body.append(_scale_bar(60.0, H - 4.0, s.scale_bar_mm))
    return _svg(s.width_mm, H, body, "armpendant base sheet")


def cube_svg(t: Targets) -> str:
    c = t.cube
    gap = 10.0
    body = []
    for k, (mid, face) in enumerate(zip(c.ids, c.faces, strict=True)):
        x = gap + k * (c.edge_mm + gap)
        y = gap + 6
        body.append(
            f'<rect x="{x:g}" y="{y:g}" width="{c.edge_mm:g}" height="{c.edge_mm:g}" '
            'fill="none" stroke="#999" stroke-width="0.2" stroke-dasharray="1 1"/>'
        )
        o = (c.edge_mm - c.marker_mm) / 2
        body.append(_marker(t, mid, x + o, y + o, c.marker_mm))
        body.append(f'<text x="{x:g}" y="{y - 2:g}" font-size="4" font-family="sans-serif">'
                    f"face {face} (id {mid}), this edge up</text>")  # fmt: skip
    width = gap + len(c.ids) * (c.edge_mm + gap)
    body.append(_scale_bar(gap, c.edge_mm + 30, 100.0))
    return _svg(max(width, 180.0), c.edge_mm + 40, body, "armpendant gripper cube faces")


def svg(t: Targets, name: str) -> str:
    if name not in NAMES:
        raise ValueError(f"unknown target {name!r}: {', '.join(NAMES)}")
    return {"board": board_svg, "sheet": sheet_svg, "cube": cube_svg}[name](t)
