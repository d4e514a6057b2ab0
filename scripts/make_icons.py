"""Draw the pendant's app icon (static/icons/): one SVG and the PNG sizes an installable web
app needs (192 and 512 px), rasterised here with the standard library only (no image tools)."""

from __future__ import annotations

import math
import struct
import sys
import zlib
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "static" / "icons"
BG = (0x1D, 0x23, 0x2B)
ARM = (0xF0, 0x8A, 0x24)
# the arm in a 100 x 100 box: (x0, y0, x1, y1, half width)
SEGMENTS = [
    (30, 80, 70, 80, 7),
    (50, 78, 42, 48, 6),
    (42, 48, 70, 30, 5),
    (70, 30, 78, 40, 3),
    (70, 30, 80, 24, 3),
]
CORNER = 18  # rounded square radius


def _capsule(px: float, py: float, s: tuple) -> float:
    x0, y0, x1, y1, r = s
    dx, dy = x1 - x0, y1 - y0
    t = max(0.0, min(1.0, ((px - x0) * dx + (py - y0) * dy) / (dx * dx + dy * dy)))
    return math.hypot(px - x0 - t * dx, py - y0 - t * dy) - r


def _inside_square(px: float, py: float) -> float:
    qx, qy = abs(px - 50) - (50 - CORNER), abs(py - 50) - (50 - CORNER)
    return math.hypot(max(qx, 0), max(qy, 0)) + min(max(qx, qy), 0) - CORNER


def _pixel(px: float, py: float, aa: float) -> tuple[int, int, int, int]:
    sq = _inside_square(px, py)
    if sq > aa:
        return (0, 0, 0, 0)
    alpha = max(0.0, min(1.0, 0.5 - sq / aa))
    d = min(_capsule(px, py, s) for s in SEGMENTS)
    cover = max(0.0, min(1.0, 0.5 - d / aa))
    rgb = tuple(round(b + (a - b) * cover) for a, b in zip(ARM, BG, strict=True))
    return (*rgb, round(255 * alpha))


def png(size: int) -> bytes:
    scale = 100 / size
    rows = b"".join(
        b"\x00"
        + b"".join(bytes(_pixel((x + 0.5) * scale, (y + 0.5) * scale, scale)) for x in range(size))
        for y in range(size)
    )

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    head = struct.pack(">IIBBBBB", size, size, 8, 6, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", head)
        + chunk(b"IDAT", zlib.compress(rows, 9))
        + chunk(b"IEND", b"")
    )


def svg() -> str:
    hexc = "#%02x%02x%02x"
    lines = "".join(
        f'<line x1="{x0}" y1="{y0}" x2="{x1}" y2="{y1}" stroke-width="{2 * r}"/>'
        for x0, y0, x1, y1, r in SEGMENTS
    )
    return (
        '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">'
        f'<rect width="100" height="100" rx="{CORNER}" fill="{hexc % BG}"/>'
        f'<g stroke="{hexc % ARM}" stroke-linecap="round">{lines}</g></svg>\n'
    )


def main() -> int:
    OUT.mkdir(exist_ok=True)
    (OUT / "icon.svg").write_text(svg())
    for size in (192, 512):
        (OUT / f"icon-{size}.png").write_bytes(png(size))
    return 0


if __name__ == "__main__":
    sys.exit(main())
