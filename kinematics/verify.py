"""Model-versus-measurement verification: the paper's Table 2 and Fig. 8 as a function.

Given joint rows and measured TCP positions this computes the model position, the per-axis
deviation, the percentage error (deviation relative to the magnitude of the coordinate),
its distribution over the 0-1 / 1-2 / 2-3 / >3 % buckets, and summary statistics.

Two conventions are provided. ``EXACT`` uses the model as computed. ``PAPER`` reproduces how
the paper evaluated its own table: model positions printed truncated to whole millimetres,
percentages quoted to one decimal, and buckets closed on their upper edge (a 2.0 % error counts
as 1-2 %). The percentage reference is the model coordinate in both: it is what reproduces the
paper's quoted maxima (Y 3.2 %, Z 2.4 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

AXES = ("x", "y", "z")
BUCKET_EDGES = (1.0, 2.0, 3.0)
BUCKET_LABELS = ("0-1 %", "1-2 %", "2-3 %", ">3 %")

# Paper Fig. 8: share of the 24 rows per bucket, percent, for X, Y, Z.
PAPER_FIG8 = {
    "x": (38.0, 38.0, 21.0, 4.0),
    "y": (38.0, 33.0, 25.0, 4.0),
    "z": (58.0, 25.0, 17.0, 0.0),
}


class BatchFK(Protocol):
    def fk_batch(self, q: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Convention:
    """How deviations are turned into percentages and buckets."""

    name: str
    reference: Literal["model", "measured"] = "model"
    model_rounding: Literal["none", "truncate", "round"] = "none"
    percent_decimals: int | None = None
    upper_inclusive: bool = False
    # Below this coordinate magnitude a percentage is meaningless: it is reported as undefined
    # (NaN) unless the deviation is exactly zero, which is 0 %.
    min_magnitude_mm: float = 1.0


EXACT = Convention("exact")
PAPER = Convention("paper", model_rounding="truncate", percent_decimals=1, upper_inclusive=True)
CONVENTIONS = {c.name: c for c in (EXACT, PAPER)}


@dataclass(frozen=True)
class Stats:
    """Statistics of a signed quantity (mm)."""

    mean: float
    mean_abs: float
    rms: float
    max_abs: float

    @classmethod
    def of(cls, values: np.ndarray) -> Stats:
        v = np.asarray(values, dtype=float)
        return cls(
            mean=float(v.mean()),
            mean_abs=float(np.abs(v).mean()),
            rms=float(np.sqrt(np.mean(v**2))),
            max_abs=float(np.abs(v).max()),
        )


@dataclass(frozen=True)
class VerificationReport:
    convention: Convention
    joints: np.ndarray  # (N, 5) deg, or empty (0, 5) when only positions were compared
    measured: np.ndarray  # (N, 3) mm
    model: np.ndarray  # (N, 3) mm, after the convention's rounding
    deviation: np.ndarray  # (N, 3) measured - model, mm
    percent: np.ndarray  # (N, 3) |deviation| / |reference| * 100, NaN where undefined
    buckets: np.ndarray  # (3, 4) row counts per axis and bucket
    undefined: np.ndarray  # (3,) rows per axis whose percentage is undefined
    axis_stats: tuple[Stats, Stats, Stats]
    distance: np.ndarray  # (N,) 3-D distance |measured - model|, mm
    distance_stats: Stats

    @property
    def n(self) -> int:
        return int(self.measured.shape[0])

    def bucket_shares(self) -> np.ndarray:
        """(3, 4) bucket shares in percent of all rows."""
        return 100.0 * self.buckets / max(self.n, 1)


def _as_rows(a: np.ndarray, width: int, what: str) -> np.ndarray:
    arr = np.array(a, dtype=float)  # a copy: the report must not alias caller arrays
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{what} must have shape (N, {width}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains non-finite values")
    return arr


def _round_model(model: np.ndarray, how: str) -> np.ndarray:
    if how == "truncate":
        return np.trunc(model)
    if how == "round":
        return np.round(model)
    return model


def percent_errors(deviation: np.ndarray, reference: np.ndarray, conv: Convention) -> np.ndarray:
    mag = np.abs(reference)
    dev = np.abs(deviation)
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = np.where(mag >= conv.min_magnitude_mm, 100.0 * dev / mag, np.nan)
    pct = np.where(dev == 0.0, 0.0, pct)
    if conv.percent_decimals is not None:
        pct = np.round(pct, conv.percent_decimals)
    return pct


def bucket_counts(
    percent: np.ndarray, upper_inclusive: bool, edges: tuple[float, ...] = BUCKET_EDGES
) -> np.ndarray:
    """(axes, len(edges)+1) counts; NaN entries are not counted."""
    side = "left" if upper_inclusive else "right"
    out = np.zeros((percent.shape[1], len(edges) + 1), dtype=int)
    for k in range(percent.shape[1]):
        col = percent[:, k]
        col = col[np.isfinite(col)]
        idx = np.searchsorted(np.asarray(edges), col, side=side)
        out[k] = np.bincount(idx, minlength=len(edges) + 1)
    return out


def compare_positions(
    measured: np.ndarray,
    model: np.ndarray,
    convention: Convention = EXACT,
    joints: np.ndarray | None = None,
) -> VerificationReport:
    """Compare measured against model TCP positions (both (N, 3), mm)."""
    meas = _as_rows(measured, 3, "measured")
    mod = _round_model(_as_rows(model, 3, "model"), convention.model_rounding)
    if meas.shape != mod.shape:
        raise ValueError(f"measured {meas.shape} and model {mod.shape} differ in length")
    if meas.shape[0] == 0:
        raise ValueError("no rows to compare")
    q = np.zeros((0, 5)) if joints is None else _as_rows(joints, 5, "joints")
    dev = meas - mod
    ref = mod if convention.reference == "model" else meas
    pct = percent_errors(dev, ref, convention)
    dist = np.linalg.norm(dev, axis=1)
    return VerificationReport(
        convention=convention,
        joints=q,
        measured=meas,
        model=mod,
        deviation=dev,
        percent=pct,
        buckets=bucket_counts(pct, convention.upper_inclusive),
        undefined=np.sum(~np.isfinite(pct), axis=0),
        axis_stats=tuple(Stats.of(dev[:, k]) for k in range(3)),  # type: ignore[arg-type]
        distance=dist,
        distance_stats=Stats.of(dist),
    )


def verify(
    robot: BatchFK, joints: np.ndarray, measured: np.ndarray, convention: Convention = EXACT
) -> VerificationReport:
    """Run the robot's forward kinematics on ``joints`` (N, 5 deg) and compare to ``measured``."""
    q = _as_rows(joints, 5, "joints")
    model = np.asarray(robot.fk_batch(q.copy()))[:, :3, 3]  # the report keeps q itself
    return compare_positions(measured, model, convention, joints=q)


def expected_rows(shares: tuple[float, ...], n: int) -> np.ndarray:
    """Bucket shares in percent (as the paper quotes them) as row counts out of ``n``."""
    return np.rint(np.asarray(shares, dtype=float) * n / 100.0).astype(int)


def row_differences(
    report: VerificationReport, reference: dict[str, tuple[float, ...]] = PAPER_FIG8
) -> np.ndarray:
    """(3, 4) bucket count minus the reference distribution's count, per axis and bucket."""
    ref = np.array([expected_rows(reference[a], report.n) for a in AXES])
    return report.buckets - ref
