"""Kinematics subcommands: fk, ik, verify, calibrate, urdf (file reading and printing only).

Exit codes: 0 success, 1 a well-formed question with a negative answer (ik: unreachable),
2 bad input (wrong count, not a number, out of limits, unreadable or malformed file).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import kinematics
from app.server.served import served_keepout, served_robot
from kinematics import calibrate as cal
from kinematics import verify as ver
from kinematics.model import parse_robot
from kinematics.robot_toml import robot_toml
from kinematics.urdf import to_urdf

JOINT_COLUMNS = tuple(f"q{i}_deg" for i in range(1, 6))
MEASURED_COLUMNS = ("actual_x_mm", "actual_y_mm", "actual_z_mm")
MODEL_COLUMNS = ("model_x_mm", "model_y_mm", "model_z_mm")


class InputError(Exception):
    """Bad user input: printed on stderr, exit code 2."""


# ---------------------------------------------------------------- input


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


@dataclass(frozen=True)
class Table:
    joints: np.ndarray  # (N, 5)
    measured: np.ndarray  # (N, 3)
    model: np.ndarray | None  # (N, 3) from the file's model_* columns, if present


def read_table(path: str) -> Table:
    """Read a Table-2 style CSV (columns q1_deg..q5_deg, actual_*_mm, optional model_*_mm)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in reader.fieldnames or []]
            missing = [c for c in (*JOINT_COLUMNS, *MEASURED_COLUMNS) if c not in header]
            if missing:
                raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
            has_model = all(c in header for c in MODEL_COLUMNS)
            wanted = JOINT_COLUMNS + MEASURED_COLUMNS + (MODEL_COLUMNS if has_model else ())
            rows = []
            for line_no, raw in enumerate(reader, start=2):
                row = {(k or "").strip(): v for k, v in raw.items()}
                if not any((v or "").strip() for v in row.values() if isinstance(v, str)):
                    continue
                rows.append([_cell(path, line_no, c, row.get(c)) for c in wanted])
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a readable CSV file ({exc})") from None
    if not rows:
        raise InputError(f"{path}: no data rows")
    a = np.array(rows)
    return Table(a[:, :5], a[:, 5:8], a[:, 8:11] if has_model else None)


def _cell(path: str, line_no: int, column: str, text: str | None) -> float:
    try:
        v = float((text or "").strip())
    except ValueError:
        raise InputError(
            f"{path} line {line_no}, column {column}: {text!r} is not a number"
        ) from None
    if not math.isfinite(v):
        raise InputError(f"{path} line {line_no}, column {column}: {text!r} is not finite")
    return v


def _robot(args):
    if not args.robot:
        return kinematics.default_robot()
    try:
        return kinematics.load_robot(args.robot)
    except FileNotFoundError:
        raise InputError(f"robot file not found: {args.robot}") from None
    except (ValueError, OSError) as exc:
        raise InputError(f"robot file {args.robot}: {exc}") from None


def _check_limits(robot, table: Table, path: str) -> None:
    for i, q in enumerate(table.joints):
        problems = robot.limit_violations(q)
        if problems:
            raise InputError(f"{path} data row {i + 1}: {'; '.join(problems)}")


def _json(obj) -> str:
    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, float | np.floating):
            return float(v) if math.isfinite(v) else None
        if isinstance(v, np.integer):
            return int(v)
        return v

    return json.dumps(clean(obj))


# ---------------------------------------------------------------- fk / ik


def _count(values: list[float], n: int, what: str) -> list[float]:
    if len(values) != n:
        raise InputError(f"expected {n} numbers ({what}), got {len(values)}")
    return values


def cmd_fk(args) -> int:
    _count(args.q, 5, "joint angles Q1 Q2 Q3 Q4 Q5, degrees")
    robot = _robot(args)
    problems = robot.limit_violations(args.q)
    if problems:
        raise InputError("; ".join(problems))
    position, ypr = robot.pose(args.q)
    if args.json:
        print(_json({"position": position, "ypr": ypr}))
    else:
        print("position  x {:9.3f}  y {:9.3f}  z {:9.3f}  mm".format(*position))
        print("ypr     yaw {:9.3f}  pitch {:9.3f}  roll {:9.3f}  deg".format(*ypr))
    return 0


def cmd_ik(args) -> int:
    """Solved with the robot and zones ``serve`` would use (app.server.served)."""
    _count(args.xyz, 3, "TCP position X Y Z, mm")
    _robot(args)  # the robot file's errors, worded as for the other commands
    robot = served_robot(args.robot, args.data)
    approach = None
    if args.approach is not None:
        approach = np.array(args.approach)
        norm = float(np.linalg.norm(approach))
        if norm < 1e-9:
            raise InputError("--approach must be a non-zero vector")
        approach = approach / norm
    if args.near is not None and robot.limit_violations(args.near):
        raise InputError("--near: " + "; ".join(robot.limit_violations(args.near)))
    try:
        zones = served_keepout(robot, args.keepout)
    except (OSError, ValueError) as exc:  # a bad --keepout file: which field, what is allowed
        raise InputError(f"--keepout {args.keepout}: {exc}") from None
    result = robot.solve(
        np.array(args.xyz), pitch=args.pitch, approach=approach, q_near=args.near, zones=zones
    )
    solutions = [list(map(float, q)) for q in result.solutions]
    if args.json:
        print(_json({"reachable": bool(result.reachable), "solutions": solutions}))
    elif result.reachable:
        print(f"reachable: {len(solutions)} solution(s), nearest first")
        for q in solutions:
            err = float(np.linalg.norm(robot.position(q) - np.array(args.xyz)))
            print(
                "  q = ["
                + ", ".join(f"{v:8.3f}" for v in q)
                + f"] deg   |FK - target| {err:.2g} mm"
            )
    else:
        print(f"unreachable: {result.message}")
        if result.nearest_position is not None:
            print(
                "nearest reachable position: [{:.2f}, {:.2f}, {:.2f}] mm".format(
                    *result.nearest_position
                )
            )
    return 0 if result.reachable else 1


# ---------------------------------------------------------------- verify


def _fmt_row(values, fmt: str) -> str:
    return " ".join(
        fmt.format(v) if math.isfinite(v) else " " * (len(fmt.format(0.0)) - 3) + "n/a"
        for v in values
    )


def render_verification(rep: ver.VerificationReport, other: ver.VerificationReport) -> str:
    """The per-row table (paper Table 2 layout plus % error), Fig. 8 buckets and statistics."""
    conv = rep.convention
    rounded = conv.model_rounding != "none"
    model_fmt, dev_fmt = ("{:7.0f}", "{:6.0f}") if rounded else ("{:7.2f}", "{:6.2f}")
    pct_fmt = f"{{:6.{2 if conv.percent_decimals is None else conv.percent_decimals}f}}"
    lines = [
        f"{rep.n} rows, convention '{conv.name}' (model {conv.model_rounding}, "
        f"% relative to the {conv.reference} coordinate"
        + (f", rounded to {conv.percent_decimals} dp" if conv.percent_decimals is not None else "")
        + (", buckets closed above)" if conv.upper_inclusive else ", buckets closed below)"),
        "",
        f"{'#':>3} {'joint angles q1..q5 (deg)':>29} | {'actual x, y, z (mm)':>23} | "
        f"{'model x, y, z (mm)':>23} | {'|deviation| (mm)':>20} | {'error x, y, z (%)':>20}",
    ]
    for i in range(rep.n):
        cells = (
            _fmt_row(rep.joints[i], "{:5.0f}"),
            _fmt_row(rep.measured[i], "{:7.0f}"),
            _fmt_row(rep.model[i], model_fmt),
            _fmt_row(np.abs(rep.deviation[i]), dev_fmt),
            _fmt_row(rep.percent[i], pct_fmt),
        )
        lines.append(f"{i + 1:>3} " + " | ".join(cells))
    lines += [
        "",
        "Error distribution (paper Fig. 8): rows per bucket out of "
        f"{rep.n}; 'paper' = Fig. 8 shares as rows; diff = rows over/under the paper",
    ]
    lines.append(
        f"{'axis':<5} {'convention':<10} "
        + " ".join(f"{b:>7}" for b in ver.BUCKET_LABELS)
        + f"  {'n/a':>4}   {'paper':>13}   {'diff':>13}"
    )
    for r in (rep, other):
        diff = ver.row_differences(r)
        for k, axis in enumerate(ver.AXES):
            paper = ver.expected_rows(ver.PAPER_FIG8[axis], r.n)
            lines.append(
                f"{axis.upper():<5} {r.convention.name:<10} "
                + " ".join(f"{c:>7d}" for c in r.buckets[k])
                + f"  {int(r.undefined[k]):>4}   {'/'.join(map(str, paper)):>13}"
                f"   {'/'.join(f'{d:+d}' for d in diff[k]):>13}"
            )
        lines.append(
            f"      {r.convention.name}: worst bucket difference {np.abs(diff).max()} row(s)"
        )
    lines += [
        "",
        f"Deviation measured - model (mm), convention '{conv.name}':",
        f"{'axis':<6} {'mean':>8} {'mean|.|':>8} {'RMS':>8} {'max|.|':>8}",
    ]
    named = [(a.upper(), s) for a, s in zip(ver.AXES, rep.axis_stats, strict=True)]
    for name, s in [*named, ("3-D", rep.distance_stats)]:
        lines.append(f"{name:<6} {s.mean:8.2f} {s.mean_abs:8.2f} {s.rms:8.2f} {s.max_abs:8.2f}")
    return "\n".join(lines)


def _report_dict(rep: ver.VerificationReport) -> dict:
    stats = {a: vars(s) for a, s in zip(ver.AXES, rep.axis_stats, strict=True)}
    return {
        "convention": rep.convention.name,
        "rows": [
            {
                "joints": rep.joints[i],
                "measured": rep.measured[i],
                "model": rep.model[i],
                "deviation": rep.deviation[i],
                "percent": rep.percent[i],
            }
            for i in range(rep.n)
        ],
        "buckets": {a: rep.buckets[k] for k, a in enumerate(ver.AXES)},
        "undefined": {a: rep.undefined[k] for k, a in enumerate(ver.AXES)},
        "paper_rows": {a: ver.expected_rows(ver.PAPER_FIG8[a], rep.n) for a in ver.AXES},
        "row_differences": {a: ver.row_differences(rep)[k] for k, a in enumerate(ver.AXES)},
        "stats": stats,
        "distance": vars(rep.distance_stats),
    }


def cmd_verify(args) -> int:
    if args.plot and Path(args.plot).suffix.lower() != ".svg":
        raise InputError(f"--plot writes SVG: give a file name ending in .svg (got {args.plot})")
    robot = _robot(args)
    table = read_table(args.file)
    if args.source == "file":
        if table.model is None:
            raise InputError(f"{args.file}: --source file needs model_x_mm, model_y_mm, model_z_mm")
        model = table.model
    else:
        _check_limits(robot, table, args.file)
        model = robot.fk_batch(table.joints.copy())[:, :3, 3]
    convs = {
        name: ver.compare_positions(table.measured, model, c, table.joints)
        for name, c in ver.CONVENTIONS.items()
    }
    rep = convs[args.convention]
    other = next(r for n, r in convs.items() if n != args.convention)
    file_gap = None
    if table.model is not None and args.source == "model":
        file_gap = np.abs(model - table.model).max(axis=0)
    if args.plot:
        from app.kin_plot import verification_svg

        try:
            Path(args.plot).write_text(verification_svg(rep), encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write {args.plot}: {exc.strerror or exc}") from None
    if args.json:
        out = {"source": args.source, **_report_dict(rep)}
        out["other"] = _report_dict(other)
        if file_gap is not None:
            out["file_model_max_difference"] = file_gap
        print(_json(out))
        return 0
    src = f"robot '{robot.name}' FK" if args.source == "model" else "the file's model columns"
    print(f"Verification of {args.file}: measured vs {src}")
    print(render_verification(rep, other))
    if file_gap is not None:
        print(
            "\nthis FK vs the file's model columns: max |difference| x {:.2f}, y {:.2f}, "
            "z {:.2f} mm".format(*file_gap)
        )
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


# ---------------------------------------------------------------- calibrate


def parse_params(text: str) -> list[str]:
    """'offsets,lengths,base' or single names ('offsets,a2,tx') -> validated parameter names."""
    try:
        return [n for n, _ in cal.parameter_names([t.strip() for t in text.split(",")])]
    except ValueError as exc:
        raise InputError(f"--params: {exc}") from None


def render_calibration(res: cal.CalibrationResult, n_rows: int) -> str:
    ident = res.identifiability
    cv = "leave-one-out" if res.cv_folds == n_rows else f"{res.cv_folds}-fold"
    lines = [
        f"Calibration of {len(res.names)} parameter(s) on {n_rows} rows "
        f"({ident.n_observations} coordinates), {cv} cross-validation",
        f"identifiability: rank {ident.rank} of {ident.n_params}, condition number "
        f"{ident.condition:.3g} (column-scaled Jacobian)",
    ]
    lines += [f"  not identifiable (combination): {c}" for c in ident.unidentifiable]
    lines += ["", f"{'param':<7} {'unit':<4} {'delta':>9} {'std':>8} {'95% CI':>20}"]
    for name, unit, v, s in zip(res.names, res.units, res.values, res.std, strict=True):
        ci = f"[{v - cal.Z95 * s:+.3f}, {v + cal.Z95 * s:+.3f}]" if math.isfinite(s) else "n/a"
        std = f"{s:8.3f}" if math.isfinite(s) else f"{'n/a':>8}"
        lines.append(f"{name:<7} {unit:<4} {v:+9.3f} {std} {ci:>20}")
    lines += [
        "",
        "3-D RMS error (mm):",
        f"  nominal model, all rows        {res.rms_before:7.3f}",
        f"  fitted, on the rows it fitted  {res.rms_fit:7.3f}",
        f"  fitted, cross-validated        {res.rms_cv:7.3f}   <- the number to trust",
        f"residual sigma per coordinate {res.residual_sigma:.3f} mm, "
        f"{res.iterations} Gauss-Newton iteration(s)",
    ]
    gain = res.rms_before - res.rms_cv
    if gain > 0:
        lines.append(
            f"verdict: held-out error improves by {gain:.2f} mm "
            f"({100 * gain / res.rms_before:.0f} %)"
        )
    else:
        lines.append(
            f"verdict: no held-out improvement ({-gain:.2f} mm worse): "
            "the fit explains noise, not the arm"
        )
    return "\n".join(lines)


def cmd_calibrate(args) -> int:
    robot = _robot(args)
    table = read_table(args.file)
    _check_limits(robot, table, args.file)
    names = parse_params(args.params)
    if args.folds is not None and not 2 <= args.folds <= len(table.joints):
        raise InputError(f"--folds must be between 2 and the number of rows ({len(table.joints)})")
    try:
        res = cal.calibrate(robot, table.joints, table.measured, names, folds=args.folds)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    written = write_calibrated(args, robot, res, table) if args.write else None
    if args.json:
        ident = res.identifiability
        print(
            _json(
                {
                    **({"written": str(written)} if written else {}),
                    "params": [
                        {"name": n, "unit": u, "value": v, "std": s}
                        for n, u, v, s in zip(
                            res.names, res.units, res.values, res.std, strict=True
                        )
                    ],
                    "rank": ident.rank,
                    "n_params": ident.n_params,
                    "condition": ident.condition,
                    "unidentifiable": list(ident.unidentifiable),
                    "rms_before": res.rms_before,
                    "rms_fit": res.rms_fit,
                    "rms_cv": res.rms_cv,
                    "cv_folds": res.cv_folds,
                    "residual_sigma": res.residual_sigma,
                }
            )
        )
    else:
        print(render_calibration(res, len(table.joints)))
        if written:
            print(f"calibrated robot file written to {written}")
    return 0


def write_calibrated(args, robot, res: cal.CalibrationResult, table: Table) -> Path:
    """--write: the calibrated robot file (text from kinematics.robot_toml), written through a
    temporary file so that a failure leaves no half-written one. The robot file the model
    came from is overwritten only with --force."""
    out = Path(args.write)
    source = Path(args.robot) if args.robot else kinematics.DEFAULT_ROBOT_FILE
    if out.exists() and out.resolve() == source.resolve() and not args.force:
        raise InputError(
            f"--write {args.write} is the input robot file; not overwritten without --force"
        )
    if all(n in cal.BASE_NAMES for n in res.names):
        raise InputError("--write: only the base placement was fitted, which a robot file lacks")
    try:
        header = cal.calibration_header(
            robot, res, robot_source=str(source), data_source=args.file,
            n_rows=len(table.joints),
        )  # fmt: skip
        text = robot_toml(cal.calibrated_robot(robot, res.as_dict()), header)
        parse_robot(tomllib.loads(text))  # what is written must load
    except ValueError as exc:
        raise InputError(f"--write: {exc}") from None
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write {args.write}: {exc.strerror or exc}") from None
    return out


# ---------------------------------------------------------------- urdf


def cmd_urdf(args) -> int:
    text = to_urdf(_robot(args))
    if args.output in (None, "-"):
        sys.stdout.write(text)
        return 0
    try:
        Path(args.output).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    print(f"URDF written to {args.output}")
    return 0


# ---------------------------------------------------------------- registration


def _guard(handler):
    def run(args) -> int:
        try:
            return handler(args)
        except InputError as exc:
            print(f"armpendant {args.command}: error: {exc}", file=sys.stderr)
            return 2

    return run


def register(subparsers) -> None:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--robot", metavar="FILE", help="robot file (default: the shipped arm)")

    p = subparsers.add_parser(
        "fk",
        parents=[common],
        help="forward kinematics: TCP pose of q",
        usage="armpendant fk [-h] [--robot FILE] [--json] Q1 Q2 Q3 Q4 Q5",
    )
    p.add_argument("q", nargs="*", type=_finite, metavar="Q", help="joint angles q1..q5, degrees")
    p.add_argument("--json", action="store_true", help='print {"position": [...], "ypr": [...]}')
    p.set_defaults(func=_guard(cmd_fk))

    p = subparsers.add_parser(
        "ik",
        parents=[common],
        help="inverse kinematics for a position",
        usage="armpendant ik [-h] [--robot FILE] [--data DIR] [--keepout FILE] "
        "[--pitch P | --approach AX AY AZ] [--near Q1 Q2 Q3 Q4 Q5] [--json] X Y Z",
    )
    p.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="data directory as for serve: its bring-up limits apply (default: serve's)",
    )
    p.add_argument(
        "--keepout",
        default=None,
        metavar="FILE",
        help="keep-out zones from this TOML file, as serve --keepout (default: the robot file's)",
    )
    p.add_argument("xyz", nargs="*", type=_finite, metavar="X", help="TCP position X Y Z, mm")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--pitch", type=_finite, metavar="P", help="tool pitch, degrees")
    g.add_argument(
        "--approach",
        nargs=3,
        type=_finite,
        metavar=("AX", "AY", "AZ"),
        help="tool approach (z) direction",
    )
    p.add_argument("--near", nargs=5, type=_finite, metavar="Q", help="prefer solutions near q")
    p.add_argument(
        "--json", action="store_true", help='print {"reachable": ..., "solutions": [[q1..q5], ...]}'
    )
    p.set_defaults(func=_guard(cmd_ik))

    p = subparsers.add_parser(
        "verify", parents=[common], help="compare measured TCP positions with the model (Table 2)"
    )
    p.add_argument("file", metavar="FILE.csv", help="q1_deg..q5_deg, actual_x_mm.., [model_x_mm..]")
    p.add_argument(
        "--convention",
        choices=sorted(ver.CONVENTIONS),
        default="paper",
        help="paper: model truncated to mm, %% to 0.1, as the paper did (default); "
        "exact: unrounded",
    )
    p.add_argument(
        "--source",
        choices=("model", "file"),
        default="model",
        help="model positions from this FK (default) or the file's model columns",
    )
    p.add_argument("--plot", metavar="OUT.svg", help="write a Fig. 8 style SVG chart")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_guard(cmd_verify))

    p = subparsers.add_parser(
        "calibrate", parents=[common], help="least-squares calibration from measured rows"
    )
    p.add_argument("file", metavar="FILE.csv")
    p.add_argument(
        "--params",
        default="offsets",
        help="comma list of groups (offsets, lengths, base) and/or parameter names "
        "(dq1..dq5, a1..a5, d1, d3, d4, d5, tool_d, tx, ty, tz, rx, ry, rz); "
        "default offsets",
    )
    p.add_argument("--folds", type=int, help="k-fold cross-validation (default leave-one-out)")
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--write",
        metavar="OUT.toml",
        help="write the calibrated robot file (joint offsets and DH lengths; not the base "
        "placement), a comment header saying what was fitted",
    )
    p.add_argument(
        "--force", action="store_true", help="let --write overwrite the input robot file"
    )
    p.set_defaults(func=_guard(cmd_calibrate))

    p = subparsers.add_parser("urdf", parents=[common], help="export the arm as URDF")
    p.add_argument("-o", "--output", metavar="FILE", help="output file (default stdout)")
    p.set_defaults(func=_guard(cmd_urdf))
