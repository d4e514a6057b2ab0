"""SVG charts of a verification report (hand-written SVG, no plotting dependency)."""

from __future__ import annotations

from xml.sax.saxutils import escape

import numpy as np

from kinematics.verify import AXES, BUCKET_LABELS, PAPER_FIG8, VerificationReport

OURS, PAPER, AXIS_COLOURS = "#d9822b", "#4a6fa5", ("#c0392b", "#27ae60", "#2c6fbb")
FONT = 'font-family="sans-serif"'


def _text(
    x: float, y: float, s: str, anchor: str = "middle", size: int = 12, extra: str = ""
) -> str:
    return (
        f'<text x="{x:.1f}" y="{y:.1f}" text-anchor="{anchor}" {FONT} font-size="{size}" '
        f"{extra}>{escape(s)}</text>"
    )


def _rect(x: float, y: float, w: float, h: float, fill: str, title: str) -> str:
    return (
        f'<rect x="{x:.1f}" y="{y:.1f}" width="{w:.1f}" height="{max(h, 0):.1f}" fill="{fill}">'
        f"<title>{escape(title)}</title></rect>"
    )


def _axes(x0: float, y0: float, w: float, h: float, top: float, unit: str, step: float) -> list:
    out = [f'<line x1="{x0}" y1="{y0}" x2="{x0 + w}" y2="{y0}" stroke="#333"/>']
    v = 0.0
    while v <= top + 1e-9:
        y = y0 - h * v / top
        out.append(f'<line x1="{x0}" y1="{y:.1f}" x2="{x0 + w}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(_text(x0 - 6, y + 4, f"{v:g}{unit}", "end"))
        v += step
    return out


def _bucket_panel(report: VerificationReport, ref: dict, x0: float, y0: float) -> list:
    w, h = 820.0, 220.0
    ours = report.bucket_shares()
    out = [_text(x0 + w / 2, y0 - h - 16, "Error distribution per axis (share of rows, %)")]
    out += _axes(x0, y0, w, h, 100.0, "%", 20.0)
    group_w = w / 3
    bar = group_w / 10
    for k, axis in enumerate(AXES):
        gx = x0 + k * group_w + bar
        for b, label in enumerate(BUCKET_LABELS):
            for j, (values, colour, who) in enumerate(
                ((ours[k], OURS, "this model"), (ref[axis], PAPER, "paper Fig. 8"))
            ):
                v = float(values[b])
                bx = gx + b * 2.2 * bar + j * bar
                out.append(_rect(bx, y0 - h * v / 100, bar, h * v / 100, colour, f"{who} {v:.0f}%"))
                out.append(_text(bx + bar / 2, y0 - h * v / 100 - 3, f"{v:.0f}", size=9))
            out.append(_text(gx + b * 2.2 * bar + bar, y0 + 14, label, size=10))
        out.append(
            _text(gx + 4.3 * bar, y0 + 32, f"{axis.upper()} axis", extra='font-weight="bold"')
        )
    legend_y = y0 + 52
    for i, (colour, name) in enumerate(((OURS, "this model"), (PAPER, "paper Fig. 8"))):
        lx = x0 + i * 160
        out.append(_rect(lx, legend_y - 10, 12, 12, colour, name))
        out.append(_text(lx + 18, legend_y, name, "start"))
    return out


def _deviation_panel(report: VerificationReport, x0: float, y0: float) -> list:
    w, h = 820.0, 180.0
    dev = np.abs(report.deviation)
    top = max(1.0, float(np.ceil(dev.max())))
    out = [_text(x0 + w / 2, y0 - h - 16, "|deviation| per row and axis (mm)")]
    out += _axes(x0, y0, w, h, top, "", max(1.0, float(np.ceil(top / 5))))
    n = report.n
    slot = w / n
    bar = slot / 4
    for i in range(n):
        for k in range(3):
            v = float(dev[i, k])
            bx = x0 + i * slot + bar * (k + 0.5)
            title = f"row {i + 1} {AXES[k]}: {report.deviation[i, k]:+.2f} mm"
            out.append(_rect(bx, y0 - h * v / top, bar, h * v / top, AXIS_COLOURS[k], title))
        out.append(_text(x0 + (i + 0.5) * slot, y0 + 14, str(i + 1), size=9))
    for k, axis in enumerate(AXES):
        lx = x0 + k * 80
        out.append(_rect(lx, y0 + 24, 12, 12, AXIS_COLOURS[k], axis))
        out.append(_text(lx + 18, y0 + 34, axis.upper(), "start"))
    return out


def verification_svg(report: VerificationReport, reference: dict | None = None) -> str:
    """Fig. 8 style bucket chart (this model next to the paper) and per-row deviations."""
    ref = PAPER_FIG8 if reference is None else reference
    title = (
        f"Model vs measured TCP, {report.n} rows, convention {report.convention.name}: "
        f"3-D RMS {report.distance_stats.rms:.2f} mm, max {report.distance_stats.max_abs:.2f} mm"
    )
    body = [_text(460, 24, title, size=14, extra='font-weight="bold"')]
    body += _bucket_panel(report, ref, 70, 290)
    body += _deviation_panel(report, 70, 600)
    return (
        '<svg xmlns="http://www.w3.org/2000/svg" width="920" height="660" '
        'viewBox="0 0 920 660">\n<rect width="100%" height="100%" fill="white"/>\n'
        + "\n".join(body)
        + "\n</svg>\n"
    )
