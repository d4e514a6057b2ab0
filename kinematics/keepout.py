"""Keep-out zones: the table the arm stands on (a plane, z >= z_min) and boxes (a fixture, the
base), checked against the arm's simple geometry (the URDF's cylinders and boxes, each bounded by
a capsule: a segment in one frame of the chain plus a radius).

The box test is exact for the capsule's segment against the box grown by the radius on every
side: slightly conservative at the box's edges and corners (a rounded box would be exact), never
optimistic. Pure: the geometry comes from the chain, the zones are passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kinematics.chain import Chain
from kinematics.fk import frames

LINK_RADIUS_MM = 8.0  # the URDF's link cylinders
# A hobby servo housing (40 x 22 x 42 mm) on each joint axis: a capsule along the axis.
HOUSING_HALF_LEN_MM = 10.0
HOUSING_RADIUS_MM = 22.8  # hypot(20, 11): the housing's footprint
# The gripper in the TCP frame (its z points out of the jaws): palm and two fingers.
GRIPPER = (
    ("palm", (-15.0, 0.0, -30.0), (15.0, 0.0, -30.0), 10.0),
    ("finger", (-18.0, 0.0, -19.0), (-18.0, 0.0, -5.0), 8.0),
    ("finger", (18.0, 0.0, -19.0), (18.0, 0.0, -5.0), 8.0),
)
PALM_BACK_MM = 30.0  # the palm's centre behind the TCP; between the jaws is free (the workpiece)
DEFAULT_TABLE_Z_MM = 0.0  # the top of the base plate; the table is the plate's 10 mm below


@dataclass(frozen=True)
class Capsule:
    """A part of the arm: the segment a-b in ``frame`` (an index into ``fk.frames``: 0 the
    base, i after joint i, 6 the TCP), grown by ``radius`` (mm)."""

    name: str
    frame: int
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the base frame (mm)."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        if any(lo >= hi for lo, hi in zip(self.lo, self.hi, strict=True)):
            raise ValueError(f"keep-out box {self.name!r}: each lo must be below its hi")


@dataclass(frozen=True)
class Zones:
    """The table plane (None: no table check) and boxes."""

    table_z: float | None = DEFAULT_TABLE_Z_MM
    boxes: tuple[Box, ...] = ()

    @property
    def bounds(self) -> tuple[tuple[float, ...], ...]:
        """(lx, ly, lz, hx, hy, hz) per box: flat floats for the per-pose loop."""
        return tuple((*b.lo, *b.hi) for b in self.boxes)


@dataclass(frozen=True)
class Hit:
    part: str
    zone: str
    depth_mm: float  # how far inside (for the table); 0 for a box


def arm_capsules(chain: Chain) -> tuple[Capsule, ...]:
    """The moving parts of the arm. The base column (joint 1's d piece and housing) is fixed to
    the base and never checked: it stands on the plate by definition."""
    out: list[Capsule] = []
    for i, link in enumerate(chain.links, start=1):
        if i > 1:  # joint i's servo sits on its axis, the z of the frame before it
            h = HOUSING_HALF_LEN_MM
            out.append(Capsule(f"joint {i} servo", i - 1, (0, 0, -h), (0, 0, h), HOUSING_RADIUS_MM))
            if abs(link.d) > 1e-9:
                out.append(Capsule(f"link {i}", i - 1, (0, 0, 0), (0, 0, link.d), LINK_RADIUS_MM))
        if abs(link.a) > 1e-9:  # along the new x, ending at the frame after the joint
            out.append(Capsule(f"link {i}", i, (-link.a, 0, 0), (0, 0, 0), LINK_RADIUS_MM))
    tool = chain.tool
    if abs(tool.d) > PALM_BACK_MM:  # the gripper's body, from the wrist to the palm
        end = tool.d - math.copysign(PALM_BACK_MM, tool.d)
        out.append(Capsule("tool", 5, (0, 0, 0), (0, 0, end), LINK_RADIUS_MM))
    out.extend(Capsule(f"gripper {name}", 6, a, b, r) for name, a, b, r in GRIPPER)
    return tuple(out)


def segment_hits_box(a, b, lo, hi) -> bool:
    """Does the segment a-b meet the box [lo, hi]? (slab test)"""
    t0, t1 = 0.0, 1.0
    for k in range(3):
        d = b[k] - a[k]
        if abs(d) < 1e-12:
            if a[k] < lo[k] or a[k] > hi[k]:
                return False
            continue
        ta, tb = (lo[k] - a[k]) / d, (hi[k] - a[k]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def hits(chain: Chain, parts: tuple[Capsule, ...], zones: Zones, q) -> list[Hit]:
    """Every part inside a zone at q (degrees); empty when the pose is clear."""
    out: list[Hit] = []
    fs = frames(chain, q)
    table, boxes = zones.table_z, tuple(zip(zones.boxes, zones.bounds, strict=True))
    for c in parts:  # (the part's own bounding box first: most parts are nowhere near a box)
        _part_hits(fs[c.frame], (c,), table, boxes, out)
    return out


@dataclass(frozen=True)
class _Group:
    """The parts hanging from one frame, and the sphere holding all of them (centre in that
    frame, radius including the parts' own radii): one point to move per frame, and most
    frames are nowhere near a zone."""

    frame: int
    centre: tuple[float, float, float]
    radius: float
    parts: tuple[Capsule, ...]


def _groups(parts: tuple[Capsule, ...]) -> tuple[_Group, ...]:
    out = []
    for f in sorted({p.frame for p in parts}):
        mine = tuple(p for p in parts if p.frame == f)
        ends = [e for p in mine for e in (p.a, p.b)]
        c = tuple((min(e[k] for e in ends) + max(e[k] for e in ends)) / 2 for k in range(3))
        r = max(max(math.dist(p.a, c), math.dist(p.b, c)) + p.radius for p in mine)
        out.append(_Group(f, c, r + 1e-9, mine))
    return tuple(out)


class KeepOut:
    """:func:`hits` for one chain and set of zones, with a cheap reject first: a frame's
    parts are checked one by one only when that frame's bounding sphere (taken as its cube,
    so the reject is never stricter than the box test it skips) reaches a zone. Same answer
    as :func:`hits` (property-tested), about half the cost with boxes."""

    def __init__(self, chain: Chain, zones: Zones, parts: tuple[Capsule, ...] | None = None):
        self.chain, self.zones = chain, zones
        self.parts = arm_capsules(chain) if parts is None else parts
        self._groups = _groups(self.parts)
        self._boxes = tuple(zip(zones.boxes, zones.bounds, strict=True))

    @property
    def active(self) -> bool:
        return self.zones.table_z is not None or bool(self._boxes)

    def hits(self, q) -> list[Hit]:
        """Every part inside a zone at q (degrees); empty when the pose is clear."""
        if not self.active:
            return []
        out: list[Hit] = []
        fs = frames(self.chain, q)
        table = self.zones.table_z
        for g in self._groups:
            f = fs[g.frame]
            cu, cv, cw = g.centre
            R = g.radius
            cz = f[11] + cu * f[2] + cv * f[5] + cw * f[8]
            near_table = table is not None and cz - R < table
            near = []
            if self._boxes:
                cx = f[9] + cu * f[0] + cv * f[3] + cw * f[6]
                cy = f[10] + cu * f[1] + cv * f[4] + cw * f[7]
                for box, (lx, ly, lz, hx, hy, hz) in self._boxes:
                    if lx - R <= cx <= hx + R and ly - R <= cy <= hy + R and lz - R <= cz <= hz + R:
                        near.append((box, (lx, ly, lz, hx, hy, hz)))
            if near_table or near:
                _part_hits(f, g.parts, table if near_table else None, near, out)
        return out


def _part_hits(f, parts, table, boxes, out: list[Hit]) -> None:
    """The per-part test of :func:`hits` for the parts of one frame ``f``."""
    x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = f
    for c in parts:
        au, av, aw = c.a
        bu, bv, bw = c.b
        r = c.radius
        az = p2 + au * x2 + av * y2 + aw * z2
        bz = p2 + bu * x2 + bv * y2 + bw * z2
        if table is not None:
            low = (az if az < bz else bz) - r
            if low < table:
                out.append(Hit(c.name, "table", table - low))
        if not boxes:
            continue
        ax = p0 + au * x0 + av * y0 + aw * z0
        ay = p1 + au * x1 + av * y1 + aw * z1
        bx = p0 + bu * x0 + bv * y0 + bw * z0
        by = p1 + bu * x1 + bv * y1 + bw * z1
        x_lo, x_hi = (ax - r, bx + r) if ax < bx else (bx - r, ax + r)
        y_lo, y_hi = (ay - r, by + r) if ay < by else (by - r, ay + r)
        z_lo, z_hi = (az - r, bz + r) if az < bz else (bz - r, az + r)
        for box, (lx, ly, lz, hx, hy, hz) in boxes:
            if x_lo > hx or x_hi < lx or y_lo > hy or y_hi < ly or z_lo > hz or z_hi < lz:
                continue
            grown_lo = (lx - r, ly - r, lz - r)
            grown_hi = (hx + r, hy + r, hz + r)
            if segment_hits_box((ax, ay, az), (bx, by, bz), grown_lo, grown_hi):
                out.append(Hit(c.name, box.name, 0.0))
