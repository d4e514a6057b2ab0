"""``armpendant camera``: the targets (geometry as JSON, printables as SVG), camera
calibration from photos of the board, and photo -> TCP, so a lab can batch them.

Exit codes: 0 success, 1 a photo or a calibration refused (the reason on stderr), 2 bad
input (an unreadable file)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from app.camera import intrinsics, locate, printables
from app.camera.photo import PhotoError
from kinematics.camera import targets


def _read(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise SystemExit(f"error: cannot read {path}: {exc.strerror}") from None


def _targets(args) -> int:
    t = targets.load()
    if args.svg:
        text = printables.svg(t, args.svg)
        if args.output:
            Path(args.output).write_text(text)
            print(f"wrote {args.output}: print at 100 % (no fit to page), check the scale bar")
        else:
            sys.stdout.write(text)
        return 0
    if args.json:
        print(json.dumps(t.as_dict(), indent=1))
        return 0
    print(f"dictionary {t.dictionary}")
    c = t.charuco
    print(f"board: {c.squares_x}x{c.squares_y} squares of {c.square_mm:g} mm, markers "
          f"{c.marker_mm:g} mm, ids {c.ids[0]}-{c.ids[-1]}")  # fmt: skip
    s = t.sheet
    print(
        f"sheet: {s.width_mm:g}x{s.height_mm:g} mm, markers {s.marker_mm:g} mm, ids {list(s.ids)}"
    )
    print(f"cube: {t.cube.edge_mm:g} mm, markers {t.cube.marker_mm:g} mm, ids {list(t.cube.ids)}")
    return 0


def _calibrate(args) -> int:
    t = targets.load()
    try:
        cal = intrinsics.calibrate(t, [_read(p) for p in args.photos])
    except PhotoError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        return 1
    intrinsics.save(Path(args.output), cal.camera)
    K = cal.camera.K
    print(f"calibrated from {cal.used} of {len(args.photos)} photos: reprojection "
          f"{cal.camera.rms_px:.3f} px, coverage {cal.coverage:.0%}, focal {K[0, 0]:.1f} px "
          f"(+-{cal.focal_std:.2%}); wrote {args.output}")  # fmt: skip
    for k, why in cal.skipped.items():
        print(f"  skipped {args.photos[k]}: {why}")
    return 0


def _locate(args) -> int:
    t = targets.load()
    try:
        cam = intrinsics.load(Path(args.camera))
    except (OSError, ValueError) as exc:
        print(f"error: {args.camera}: {exc}; run `armpendant camera calibrate`", file=sys.stderr)
        return 2
    try:
        found = locate.locate(t, cam, _read(args.photo))
    except PhotoError as exc:
        if args.json:
            print(json.dumps({"error": {"code": exc.code, "message": exc.message}}))
        print(f"error: {exc.message}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"photo": args.photo, **found.as_dict()}))
    else:
        x, y, z = found.tcp_base_mm
        q = found.quality
        print(f"TCP in the base frame: x {x:.2f} y {y:.2f} z {z:.2f} mm "
              f"({q['sheet_markers']}/{q['sheet_markers_of']} sheet markers, "
              f"{q['cube_faces']} cube faces, reprojection {q['reprojection_px']} px)")  # fmt: skip
    return 0


def register(sub) -> None:
    cam = sub.add_parser("camera", help="printed targets, camera calibration, photo -> TCP")
    csub = cam.add_subparsers(dest="camera_command", metavar="CAMERA_COMMAND", required=True)
    p = csub.add_parser("targets", help="the targets' geometry, or one as SVG to print")
    p.add_argument("--json", action="store_true", help="print the geometry as JSON")
    p.add_argument("--svg", choices=printables.NAMES, help="print this target as SVG")
    p.add_argument("-o", "--output", help="write the SVG here")
    p.set_defaults(func=_targets)
    p = csub.add_parser("calibrate", help="calibrate the camera from photos of the board")
    p.add_argument("photos", nargs="+", metavar="PHOTO", help="about 10 photos of the board")
    p.add_argument("-o", "--output", required=True, help="camera file to write (camera.json)")
    p.set_defaults(func=_calibrate)
    p = csub.add_parser("locate", help="the TCP in the base frame from one photo")
    p.add_argument("photo", metavar="PHOTO")
    p.add_argument("--camera", required=True, help="camera file from `camera calibrate`")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_locate)
