"""The numeric chain every kinematics routine runs on.

Both DH conventions are folded into one form: a fixed base transform, five standard-DH joint
rows ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with ``theta = scale * q_deg + offset`` (radians), and
a fixed tool row of the same shape. A modified (Craig) table ``Rx(alpha_{i-1}) Tx(a_{i-1})
Rz(theta_i) Tz(d_i)`` regroups into exactly this form: the first row's ``Rx Tx`` becomes the
base, each joint takes ``a, alpha`` from the row after it and the tool row keeps only its
``Rz Tz``. Everything here is plain floats so the scalar paths can use ``math``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DEG = math.pi / 180.0

# Joint twist kinds: the common twists take a shortcut in the frame update.
TWIST_0, TWIST_P90, TWIST_M90, TWIST_GENERIC = 0, 1, 2, 3


def twist_kind(alpha_deg: float) -> int:
    """Classify a twist so the FK can use a permutation instead of a rotation."""
    a = alpha_deg % 360.0
    if a == 0.0:
        return TWIST_0
    if a == 90.0:
        return TWIST_P90
    if a == 270.0:
        return TWIST_M90
    return TWIST_GENERIC


@dataclass(frozen=True)
class Link:
    """One standard-DH row: theta = scale * q + offset (rad); d, a in mm; twist cos/sin."""

    scale: float
    offset: float
    d: float
    a: float
    ca: float
    sa: float
    kind: int


def make_link(a: float, alpha_deg: float, d: float, theta_offset_deg: float, sense: int) -> Link:
    kind = twist_kind(alpha_deg)
    ca, sa = {
        TWIST_0: (1.0, 0.0),
        TWIST_P90: (0.0, 1.0),
        TWIST_M90: (0.0, -1.0),
    }.get(kind, (math.cos(alpha_deg * DEG), math.sin(alpha_deg * DEG)))
    return Link(sense * DEG, theta_offset_deg * DEG, float(d), float(a), ca, sa, kind)


@dataclass(frozen=True)
class Chain:
    """base: 12 floats (row-major 3x3 rotation, then position); links: 5; tool: fixed row."""

    base: tuple[float, ...]
    links: tuple[Link, ...]
    tool: Link


IDENTITY_BASE = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def chain_from_standard(rows, tool_row) -> Chain:
    """rows: (a, alpha, d, theta_offset, sense) per joint; tool_row: (a, alpha, d, theta)."""
    links = tuple(make_link(a, al, d, th, s) for a, al, d, th, s in rows)
    ta, tal, td, tth = tool_row
    return Chain(IDENTITY_BASE, links, make_link(ta, tal, td, tth, 0))


def chain_from_modified(rows, tool_row) -> Chain:
    """rows: (alpha, a, theta_offset, d, sense) per joint (Craig: alpha, a of the previous link);
    tool_row: (alpha, a, theta, d)."""
    alphas = [r[0] for r in rows] + [tool_row[0]]
    lengths = [r[1] for r in rows] + [tool_row[1]]
    a0, c0, s0 = lengths[0], math.cos(alphas[0] * DEG), math.sin(alphas[0] * DEG)
    if twist_kind(alphas[0]) != TWIST_GENERIC:
        c0, s0 = round(c0), round(s0)
    base = (1.0, 0.0, 0.0, 0.0, c0, -s0, 0.0, s0, c0, a0, 0.0, 0.0)
    links = tuple(
        make_link(lengths[i + 1], alphas[i + 1], d, th, s)
        for i, (_al, _a, th, d, s) in enumerate(rows)
    )
    return Chain(base, links, make_link(0.0, 0.0, tool_row[3], tool_row[2], 0))
