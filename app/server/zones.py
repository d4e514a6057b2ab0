"""Keep-out zones where motion is decided: the rule every motion kind applies, in words.

The rule, the same for a jog tick, a move's samples, a straight line's 2 mm samples and the
IK: a pose may not put a part of the arm into a zone it is not already in, nor deeper below
the table. So an arm that starts inside a zone (powered up there) may move out of it, never
further in; an arm outside never enters. The geometry and the fast check are
:mod:`kinematics.keepout`; the zones are the robot file's ``[keepout]`` section unless the
settings override them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from kinematics.keepout import Hit, KeepOut, Zones

JOINT_SAMPLE_DEG = 0.5  # a joint move's samples: 0.5 deg moves the TCP under 2.5 mm at full reach
DEPTH_TOL_MM = 1e-6


def zones_of(robot, override: Zones | None = None) -> Zones:
    """The zones in force: the settings' override, else the robot file's."""
    if override is not None:
        return override
    return getattr(robot, "keepout", None) or Zones()


def describe(hit: Hit, zones: Zones) -> str:
    """One hit in plain words."""
    if hit.zone == "table":
        return (
            f"the {hit.part} would go below the table (no part below z = {zones.table_z:g} mm, "
            f"{hit.depth_mm:.1f} mm too low)"
        )
    return f"the {hit.part} would enter the keep-out box {hit.zone!r}"


class Guard:
    """The zones of one robot and the checks built on them (pure; about 35 us a pose)."""

    def __init__(self, robot, zones: Zones) -> None:
        self.zones = zones
        self.check = KeepOut(robot.chain, zones)

    @property
    def active(self) -> bool:
        return self.check.active

    def hits(self, q) -> list[Hit]:
        return self.check.hits(_floats(q))

    def entering(self, q_from, q_to, before: list[Hit] | None = None) -> Hit | None:
        """The first hit at ``q_to`` that ``q_from`` does not have already (a part in a new
        zone, or deeper below the table); None when the step is allowed. ``before``: the
        hits at ``q_from`` when known."""
        if not self.active:
            return None
        after = self.hits(q_to)
        if not after:
            return None
        return new_hit(self.hits(q_from) if before is None else before, after)

    def words(self, hit: Hit) -> str:
        return describe(hit, self.zones)

    def reason(self, q_from, q_to) -> str | None:
        """:meth:`entering` in words (the safety core's per-setpoint check)."""
        hit = self.entering(q_from, q_to)
        return None if hit is None else self.words(hit)

    def first_entry(self, qs: Iterable, q_start) -> tuple[int, Hit] | None:
        """The first pose of a sampled path (after ``q_start``) that enters a zone."""
        if not self.active:
            return None
        prev = self.hits(q_start)
        for i, q in enumerate(qs):
            after = self.hits(q)
            hit = new_hit(prev, after) if after else None
            if hit is not None:
                return i, hit
            prev = after
        return None

    def marks(self, qs: Iterable, q_start) -> list[Hit | None]:
        """Per pose of a sampled path, the hit that makes it enter a zone (None: fine),
        against the last fine pose before it: every sample inside a zone it entered is
        marked, until the path leaves it (what the preview draws red)."""
        out: list[Hit | None] = []
        safe = self.hits(q_start) if self.active else []
        for q in qs:
            after = self.hits(q) if self.active else []
            hit = new_hit(safe, after) if after else None
            out.append(hit)
            if hit is None:
                safe = after
        return out

    def hold(self, q_from, q_to, halvings: int = 4) -> np.ndarray:
        """The furthest pose towards ``q_to`` (from a safe ``q_from``) that enters no zone,
        found by halving the step: a jog holds at the boundary, not a whole tick before it."""
        lo, hi = np.asarray(q_from, float), np.asarray(q_to, float)
        start = self.hits(lo)
        for _ in range(halvings):
            mid = (lo + hi) / 2
            if self.entering(q_from, mid, start) is None:
                lo = mid
            else:
                hi = mid
        return lo

    def refusal(self, hit: Hit, where: str = "") -> dict:
        """The ``allowed`` part of a refusal: the zone, the part, all zones."""
        return {"zone": hit.zone, "part": hit.part, "where": where or None, "zones": self.to_dict()}

    def to_dict(self) -> dict:
        z = self.zones
        return {
            "table": None if z.table_z is None else {"z_min": z.table_z},
            "boxes": [{"name": b.name, "min": list(b.lo), "max": list(b.hi)} for b in z.boxes],
        }


def new_hit(before: list[Hit], after: list[Hit]) -> Hit | None:
    """The first hit of ``after`` that ``before`` does not have (same part, same zone, no
    deeper): the rule, on two poses' hits."""
    had = {(h.part, h.zone): h.depth_mm for h in before}
    for h in after:
        depth = had.get((h.part, h.zone))
        if depth is None or h.depth_mm > depth + DEPTH_TOL_MM:
            return h
    return None


def joint_samples(q0, q1, step_deg: float = JOINT_SAMPLE_DEG) -> np.ndarray:
    """A joint-interpolated path's poses every ``step_deg`` on the joint moving most (q0
    excluded, q1 included): what a joint move's keep-out check looks at."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    n = max(1, math.ceil(float(np.abs(q1 - q0).max(initial=0.0)) / step_deg))
    return q0 + np.outer(np.linspace(0.0, 1.0, n + 1)[1:], q1 - q0)


def _floats(q) -> list[float]:
    return q.tolist() if isinstance(q, np.ndarray) else [float(v) for v in q]
