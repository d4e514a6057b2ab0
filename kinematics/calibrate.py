"""Least-squares kinematic calibration from measured TCP positions.

Parameters are corrections (deltas) to the nominal model, in three groups:

- ``offsets``: joint zero offsets dq1..dq5 (deg); the arm is at ``q + dq`` when commanded ``q``.
- ``lengths``: DH lengths a1..a5, d1, d3, d4, d5 and the tool length (mm). d2 is left out:
  it lies along the joint-2 axis, parallel to d3, so only their sum is observable.
- ``base``: placement of the arm in the measuring frame, translation tx, ty, tz (mm) and
  rotation rx, ry, rz (deg, applied as Rz Ry Rx).

Some combinations are redundant (base rz with dq1, base tz with d1); the fit does not hide
that: it reports the rank and condition of the column-scaled Jacobian and the parameter
combinations it cannot see, and solves in the identifiable subspace (minimum-norm step).
The fitted error is always reported next to a cross-validated one (leave-one-out or k-fold),
so that fitting measurement noise is not mistaken for improvement.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

GROUPS: dict[str, tuple[tuple[str, str], ...]] = {
    "offsets": tuple((f"dq{i}", "deg") for i in range(1, 6)),
    "lengths": tuple(
        (n, "mm") for n in ("a1", "a2", "a3", "a4", "a5", "d1", "d3", "d4", "d5", "tool_d")
    ),
    "base": (
        ("tx", "mm"),
        ("ty", "mm"),
        ("tz", "mm"),
        ("rx", "deg"),
        ("ry", "deg"),
        ("rz", "deg"),
    ),
}
_LENGTH_ORDER = tuple(n for n, _ in GROUPS["lengths"])
RCOND = 1e-7  # singular values below RCOND * s_max (column-scaled) count as unidentifiable
Z95 = 1.959964  # two-sided 95 % normal quantile


def parameter_names(items: Sequence[str]) -> list[tuple[str, str]]:
    """(name, unit) of the chosen groups and/or single parameters, in GROUPS order."""
    units = {n: u for group in GROUPS.values() for n, u in group}
    chosen: set[str] = set()
    for item in items:
        if item in GROUPS:
            chosen.update(n for n, _ in GROUPS[item])
        elif item in units:
            chosen.add(item)
        else:
            raise ValueError(
                f"unknown parameter {item!r}; choose groups {', '.join(GROUPS)} "
                f"or names {', '.join(units)}"
            )
    if not chosen:
        raise ValueError("choose at least one parameter")
    return [(n, u) for n, u in units.items() if n in chosen]


def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx = np.cos(np.radians(rx)), np.sin(np.radians(rx))
    cy, sy = np.cos(np.radians(ry)), np.sin(np.radians(ry))
    cz, sz = np.cos(np.radians(rz)), np.sin(np.radians(rz))
    rx_m = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry_m = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz_m = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz_m @ ry_m @ rx_m


# Frame whose axis each length runs along (a_i: x of frame i; d_i: z of frame i-1), and which
# axis; frames as robot.link_frames numbers them (0 base, i after joint i). Order: _LENGTH_ORDER.
_LENGTH_FRAMES = np.array([1, 2, 3, 4, 5, 0, 2, 3, 4, 5])
_LENGTH_COLUMNS = np.array([0, 0, 0, 0, 0, 2, 2, 2, 2, 2])  # 0: the x axis, 2: the z axis


def length_axes(robot: Any, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d(TCP position)/d(length) (N, 10, 3) for GROUPS['lengths'], and the joint axes
    z_0..z_4 (N, 5, 3), both from the link frames.

    The TCP position is linear in the DH lengths (they never change a rotation): link i adds
    ``d_i z_{i-1} + a_i x_i``, the tool row ``d_t z_5``. So a length correction is exact as
    a sum of frame axes, and the model never has to be rebuilt during a fit.
    """
    frames = np.stack([robot.link_frames(q) for q in np.asarray(joints, dtype=float)])
    sel = frames[:, _LENGTH_FRAMES, :3, :]  # (N, 10, 3, 4)
    axes = np.where(_LENGTH_COLUMNS[None, :, None] == 0, sel[..., 0], sel[..., 2])
    return axes, frames[:, :5, :3, 2]


def _joint_shift(values: dict[str, float]) -> np.ndarray:
    return np.array([values.get(f"dq{i}", 0.0) for i in range(1, 6)])


def _local(robot: Any, q_eff: np.ndarray, values: dict[str, float]) -> np.ndarray:
    """TCP positions at the (offset-corrected) joints ``q_eff``, with length corrections."""
    p = _nominal(robot, q_eff)
    dl = np.array([values.get(n, 0.0) for n in _LENGTH_ORDER])
    if np.any(dl):
        p = p + np.einsum("nkj,k->nj", length_axes(robot, q_eff)[0], dl)
    return p


def _place(p: np.ndarray, values: dict[str, float]) -> np.ndarray:
    rot = _rot(values.get("rx", 0.0), values.get("ry", 0.0), values.get("rz", 0.0))
    t = np.array([values.get("tx", 0.0), values.get("ty", 0.0), values.get("tz", 0.0)])
    return p @ rot.T + t


def predict(robot: Any, joints: np.ndarray, values: dict[str, float]) -> np.ndarray:
    """TCP positions (N, 3) of the nominal ``robot`` corrected by parameter ``values``."""
    q_eff = np.asarray(joints, dtype=float) + _joint_shift(values)
    return _place(_local(robot, q_eff, values), values)


def with_lengths(robot: Any, deltas: dict[str, float]) -> Any:
    """A standard-convention ``robot`` with DH lengths changed by ``deltas`` (GROUPS names):
    the fitted lengths written back into a model."""
    joints = list(robot.joints)
    for i in range(5):
        changes = {
            f: getattr(joints[i], f) + deltas[f"{f}{i + 1}"]
            for f in ("a", "d")
            if deltas.get(f"{f}{i + 1}")
        }
        if changes:
            joints[i] = dataclasses.replace(joints[i], **changes)
    tool = robot.tool
    if deltas.get("tool_d"):
        tool = dataclasses.replace(tool, d=tool.d + deltas["tool_d"])
    return dataclasses.replace(robot, joints=tuple(joints), tool=tool)


@dataclass(frozen=True)
class Identifiability:
    n_params: int
    n_observations: int
    rank: int
    condition: float  # s_max / s_min of the column-scaled Jacobian (inf when rank-deficient)
    singular_values: np.ndarray
    unidentifiable: tuple[str, ...]  # human descriptions of null-space combinations


@dataclass(frozen=True)
class CalibrationResult:
    names: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray  # fitted deltas
    std: np.ndarray  # standard errors (NaN where not identifiable)
    identifiability: Identifiability
    rms_before: float  # 3-D RMS distance, nominal model, all rows
    rms_fit: float  # 3-D RMS distance after fitting, on the rows fitted
    rms_cv: float  # 3-D RMS distance on held-out rows, cross-validated
    cv_folds: int
    residual_sigma: float  # per-coordinate noise estimate from the fit, mm
    iterations: int

    @property
    def ci95(self) -> np.ndarray:
        return Z95 * self.std

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, (float(v) for v in self.values), strict=True))


def _residuals(robot, joints, measured, names, x) -> np.ndarray:
    return (measured - predict(robot, joints, dict(zip(names, x, strict=True)))).ravel()


def _jacobian(robot, joints, names, x, h: float = 1e-4) -> np.ndarray:
    """d(prediction)/d(parameter), (3N, P). Lengths: the frame axes. Joint offsets: central
    differences of the nominal FK plus, analytically, how the length corrections turn with
    the joint (joint k turns every axis of frames k.. about z_{k-1}). Base: central differences.
    """
    values = dict(zip(names, x, strict=True))
    q_eff = np.asarray(joints, dtype=float) + _joint_shift(values)
    dl = np.array([values.get(n, 0.0) for n in _LENGTH_ORDER])
    axes = joint_z = None
    if any(n in _LENGTH_ORDER for n in names) or np.any(dl):
        axes, joint_z = length_axes(robot, q_eff)
    p_local = _local(robot, q_eff, values)
    rot = _rot(values.get("rx", 0.0), values.get("ry", 0.0), values.get("rz", 0.0))
    cols = []
    for name in names:
        if name in _LENGTH_ORDER:
            col = axes[:, _LENGTH_ORDER.index(name)] @ rot.T
        elif name.startswith("dq"):
            k = int(name[2]) - 1
            dq = np.zeros(5)
            dq[k] = h
            col = (_nominal(robot, q_eff + dq) - _nominal(robot, q_eff - dq)) / (2 * h)
            if np.any(dl):
                moved = k + 1 <= _LENGTH_FRAMES  # frames after joint k + 1 turn with it
                swept = np.einsum("nkj,k->nj", axes[:, moved], dl[moved])
                omega = robot.joints[k].sense * np.pi / 180.0 * joint_z[:, k]
                col = col + np.cross(omega, swept)
            col = col @ rot.T
        else:
            plus = _place(p_local, {**values, name: values[name] + h})
            minus = _place(p_local, {**values, name: values[name] - h})
            col = (plus - minus) / (2 * h)
        cols.append(col.ravel())
    return np.column_stack(cols)


def _nominal(robot, q: np.ndarray) -> np.ndarray:
    # a copy: fk_batch must never get the chance to change the caller's joints
    return np.asarray(robot.fk_batch(np.array(q, dtype=float)))[:, :3, 3]


def _scaled_svd(jac: np.ndarray):
    scale = np.linalg.norm(jac, axis=0)
    scale[scale == 0] = 1.0
    u, s, vt = np.linalg.svd(jac / scale, full_matrices=False)
    return scale, u, s, vt


def _describe_null(vt_row: np.ndarray, names: Sequence[str]) -> str:
    order = np.argsort(-np.abs(vt_row))
    parts = [
        f"{vt_row[i]:+.2f}*{names[i]}"
        for i in order
        if abs(vt_row[i]) >= 0.1 * abs(vt_row[order[0]])
    ]
    return " ".join(parts)


def _fit(robot, joints, measured, names, max_iter: int = 50):
    x = np.zeros(len(names))
    r = _residuals(robot, joints, measured, names, x)
    cost = float(r @ r)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - reported
        jac = _jacobian(robot, joints, names, x)
        scale, u, s, vt = _scaled_svd(jac)
        keep = s > RCOND * s[0]
        step_scaled = vt[keep].T @ ((u[:, keep].T @ r) / s[keep])
        step = step_scaled / scale
        # Gauss-Newton with step halving: the model is nearly linear in these small corrections.
        for _ in range(20):
            r_new = _residuals(robot, joints, measured, names, x + step)
            cost_new = float(r_new @ r_new)
            if cost_new <= cost:
                break
            step = step / 2
        else:
            break
        x, r, done = x + step, r_new, cost - cost_new <= 1e-12 * max(cost, 1.0)
        cost = cost_new
        if done or np.max(np.abs(step)) < 1e-9:
            break
    return x, r, it


def _rms_distance(residual_flat: np.ndarray) -> float:
    d = np.linalg.norm(residual_flat.reshape(-1, 3), axis=1)
    return float(np.sqrt(np.mean(d**2)))


def _folds(n: int, k: int | None) -> list[np.ndarray]:
    k = n if k is None or k >= n else k
    if k < 2:
        raise ValueError("cross-validation needs at least 2 folds")
    return [np.arange(n)[i::k] for i in range(k)]


def calibrate(
    robot: Any,
    joints: np.ndarray,
    measured: np.ndarray,
    params: Sequence[str] = ("offsets",),
    *,
    folds: int | None = None,
) -> CalibrationResult:
    """Fit the chosen parameters (groups and/or single names) to joints (N, 5) and measured (N, 3).

    ``folds=None`` is leave-one-out; otherwise rows are split into ``folds`` interleaved folds.
    """
    q = np.asarray(joints, dtype=float)
    meas = np.asarray(measured, dtype=float)
    if q.ndim != 2 or q.shape[1] != 5 or meas.shape != (q.shape[0], 3):
        raise ValueError(f"need joints (N, 5) and measured (N, 3), got {q.shape}, {meas.shape}")
    spec = parameter_names(params)
    names = tuple(n for n, _ in spec)
    n_obs = meas.size
    if n_obs <= len(names):
        raise ValueError(f"{len(names)} parameters need more than {n_obs // 3} rows")

    x, r, iterations = _fit(robot, q, meas, names)
    jac = _jacobian(robot, q, names, x)
    scale, _, s, vt = _scaled_svd(jac)
    keep = s > RCOND * s[0]
    rank = int(keep.sum())
    dof = max(n_obs - rank, 1)
    sigma = float(np.sqrt(r @ r / dof))
    cov_scaled = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    std = np.sqrt(np.diag(cov_scaled)) / scale * sigma
    null = vt[~keep]
    if null.size:
        # a parameter touched by an unobservable direction has no meaningful standard error
        touched = np.any(np.abs(null) > 1e-3, axis=0)
        std = np.where(touched, np.nan, std)
    ident = Identifiability(
        n_params=len(names),
        n_observations=n_obs,
        rank=rank,
        condition=float(s[0] / s[-1]) if s[-1] > 0 and rank == len(names) else float("inf"),
        singular_values=s,
        unidentifiable=tuple(_describe_null(v, names) for v in null),
    )

    held_out = np.zeros_like(meas)
    fold_list = _folds(q.shape[0], folds)
    for test in fold_list:
        train = np.setdiff1d(np.arange(q.shape[0]), test)
        xf, _, _ = _fit(robot, q[train], meas[train], names)
        held_out[test] = meas[test] - predict(robot, q[test], dict(zip(names, xf, strict=True)))

    r0 = _residuals(robot, q, meas, names, np.zeros(len(names)))
    return CalibrationResult(
        names=names,
        units=tuple(u for _, u in spec),
        values=x,
        std=std,
        identifiability=ident,
        rms_before=_rms_distance(r0),
        rms_fit=_rms_distance(r),
        rms_cv=_rms_distance(held_out.ravel()),
        cv_folds=len(fold_list),
        residual_sigma=sigma,
        iterations=iterations,
    )


def random_joints(robot: Any, n: int, rng: np.random.Generator, margin_deg: float = 0.0):
    """``n`` joint rows drawn uniformly inside the robot's limits."""
    lo = np.array([j.min_deg for j in robot.joints]) + margin_deg
    hi = np.array([j.max_deg for j in robot.joints]) - margin_deg
    return rng.uniform(lo, hi, size=(n, 5))


def simulate_measurements(
    robot: Any,
    joints: np.ndarray,
    true_values: dict[str, float],
    noise_mm: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Positions an arm with corrections ``true_values`` would show, plus Gaussian noise."""
    p = predict(robot, joints, true_values)
    return p + rng.normal(0.0, noise_mm, size=p.shape)


# ---------------------------------------------------------------- write-back

BASE_NAMES = tuple(n for n, _ in GROUPS["base"])


def _field(name: str) -> tuple[str, str, int | None]:
    """The robot-file field a parameter corrects: (display path, attribute, joint index or
    None for the tool)."""
    if name == "tool_d":
        return "tool.d", "d", None
    i = int(name[-1]) - 1
    attr = "theta_offset" if name.startswith("dq") else name[0]
    return f"joints[{i}].{attr}", attr, i


def calibrated_robot(robot: Any, values: dict[str, float]) -> Any:
    """``robot`` with fitted corrections written into its parameters: joint offsets into
    theta_offset (theta = sense * (q + dq) + offset), lengths into the DH rows (standard
    convention only). Base placement values are ignored: where the arm stands in the measuring
    frame is not part of a robot file."""
    lengths = {n: v for n, v in values.items() if n in _LENGTH_ORDER and v}
    if lengths and robot.convention != "standard":
        raise ValueError(
            "fitted DH lengths can be written only into a standard-convention robot file "
            f"(this one is {robot.convention})"
        )
    joints = list(robot.joints)
    for i, j in enumerate(joints):
        dq = values.get(f"dq{i + 1}", 0.0)
        if dq:
            joints[i] = dataclasses.replace(j, theta_offset=j.theta_offset + j.sense * dq)
    out = dataclasses.replace(robot, joints=tuple(joints))
    return with_lengths(out, lengths) if lengths else out


def _value(robot: Any, name: str) -> float:
    _path, attr, i = _field(name)
    return float(getattr(robot.tool if i is None else robot.joints[i], attr))


def calibration_header(
    robot: Any, res: CalibrationResult, *, robot_source: str, data_source: str, n_rows: int
) -> list[str]:
    """Comment lines for a calibrated robot file: what was fitted, from which data, the
    error before and after, and each field's nominal and written value."""
    cal = calibrated_robot(robot, res.as_dict())
    cv = "leave-one-out" if res.cv_folds == n_rows else f"{res.cv_folds}-fold"
    lines = [
        f"{robot.name}: calibrated robot file written by `armpendant calibrate --write`.",
        f"Nominal model: {robot_source}",
        f"Fitted: {', '.join(res.names)} to {n_rows} measured rows of {data_source}",
        f"({cv} cross-validation; rank {res.identifiability.rank} of {len(res.names)}).",
        f"3-D RMS error, mm: nominal {res.rms_before:.3f}, fitted {res.rms_fit:.3f}, "
        f"cross-validated {res.rms_cv:.3f}.",
        "Written (field: nominal -> calibrated; fitted correction +- standard error):",
    ]
    for name, unit, v, s in zip(res.names, res.units, res.values, res.std, strict=True):
        if name in BASE_NAMES:
            continue
        std = f"{s:.4f}" if math.isfinite(s) else "n/a"
        lines.append(
            f"  {_field(name)[0]}: {_value(robot, name):.6g} -> {_value(cal, name):.10g}; "
            f"{name} {v:+.6f} +- {std} {unit}"
        )
    base = [(n, u, v) for n, u, v in zip(res.names, res.units, res.values, strict=True)
            if n in BASE_NAMES]  # fmt: skip
    if base:
        lines.append("Not written (the arm's placement in the measuring frame, not the arm's):")
        lines.append("  " + ", ".join(f"{n} {v:+.6f} {u}" for n, u, v in base))
    if res.rms_cv >= res.rms_before:
        lines.append(
            "Warning: the cross-validated error is not below the nominal one: this fit explains "
            "measurement noise, not the arm."
        )
    for combo in res.identifiability.unidentifiable:
        lines.append(f"Not identifiable from these data (minimum-norm values written): {combo}")
    return lines
