"""URDF export of the arm with simple geometry (boxes and cylinders).

The export walks the robot's normalised chain (fixed base, five standard-DH rows
``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with ``theta = sense * q + offset``, fixed tool row), so both
DH conventions export the same way. URDF joint ``jN`` turns about the z axis of the DH frame
before it, by the user's joint angle q in radians (axis ``0 0 -1`` when the sense is -1);
each row's fixed part ``Rz(offset) Tz(d) Tx(a) Rx(alpha)`` becomes the origin of the next
joint. The ``tcp`` link is the tool frame, so ``tcp`` in the URDF equals ``robot.fk(q)``.
Lengths are written in metres (URDF units); everything else in this package is in mm.
"""

from __future__ import annotations

import math
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

MM = 1e-3  # metres per millimetre
HOUSING = (0.040, 0.022, 0.042)  # hobby-servo housing box at each joint, m
LINK_RADIUS = 0.008
EFFORT_NM = 1.5  # a hobby servo's stall torque, order of magnitude


def _dh(a: float, d: float, ca: float, sa: float, theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array(
        [[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def _fixed_part(link: Any) -> np.ndarray:
    return _dh(link.a, link.d, link.ca, link.sa, link.offset)


def _rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (fixed X, Y, Z) of a rotation matrix: R = Rz(y) Ry(p) Rx(r)."""
    c = math.hypot(r[0, 0], r[1, 0])
    pitch = math.atan2(-r[2, 0], c)
    if c < 1e-12:  # gimbal lock: put everything in yaw
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def _origin(t: np.ndarray, scale: float = MM) -> str:
    xyz = " ".join(repr(float(v) * scale) for v in t[:3, 3])
    rpy = " ".join(repr(v) for v in _rpy(t[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _visual(geometry: str, origin: str, material: str) -> str:
    return (
        f'    <visual>{origin}<geometry>{geometry}</geometry><material name="{material}"/></visual>'
    )


def _box(x: float, y: float, z: float) -> str:
    return f'<box size="{x!r} {y!r} {z!r}"/>'


def _cylinder(radius: float, length: float) -> str:
    return f'<cylinder radius="{radius!r}" length="{length!r}"/>'


def _segments(link: Any) -> list[str]:
    """Cylinders along the row's d (z) and a (rotated x) pieces, in the joint's child frame."""
    out = []
    if abs(link.d) > 1e-9:
        origin = f'<origin xyz="0 0 {link.d * MM / 2!r}" rpy="0 0 0"/>'
        out.append(_visual(_cylinder(LINK_RADIUS, abs(link.d) * MM), origin, "link"))
    if abs(link.a) > 1e-9:
        c, s = math.cos(link.offset), math.sin(link.offset)
        mid = (link.a * c * MM / 2, link.a * s * MM / 2, link.d * MM)
        origin = (
            f'<origin xyz="{mid[0]!r} {mid[1]!r} {mid[2]!r}" '
            f'rpy="0 {math.pi / 2!r} {link.offset!r}"/>'
        )
        out.append(_visual(_cylinder(LINK_RADIUS, abs(link.a) * MM), origin, "link"))
    return out


def _link(name: str, visuals: list[str]) -> str:
    return "\n".join([f"  <link name={quoteattr(name)}>", *visuals, "  </link>"])


def _gripper_visuals() -> list[str]:
    palm = _visual(_box(0.050, 0.020, 0.012), '<origin xyz="0 0 -0.030" rpy="0 0 0"/>', "tool")
    fingers = [
        _visual(_box(0.006, 0.016, 0.030), f'<origin xyz="{x!r} 0 -0.012" rpy="0 0 0"/>', "tool")
        for x in (-0.018, 0.018)
    ]
    return [palm, *fingers]


def to_urdf(robot: Any) -> str:
    """The URDF document (a string) of ``robot`` (a RobotModel)."""
    chain = robot.chain
    b = chain.base
    base = np.eye(4)
    base[:3, :3] = np.array(b[:9]).reshape(3, 3)
    base[:3, 3] = b[9:12]
    housing = _visual(_box(*HOUSING), '<origin xyz="0 0 0" rpy="0 0 0"/>', "servo")
    plate = _visual(_cylinder(0.060, 0.010), '<origin xyz="0 0 -0.005" rpy="0 0 0"/>', "servo")
    parts = [
        f'<?xml version="1.0"?>\n<robot name={quoteattr(robot.name)}>',
        '  <material name="servo"><color rgba="0.15 0.15 0.15 1"/></material>',
        '  <material name="link"><color rgba="0.9 0.5 0.1 1"/></material>',
        '  <material name="tool"><color rgba="0.3 0.5 0.9 1"/></material>',
        _link("base_link", [plate]),
    ]
    parent, origin = "base_link", base
    for i, (link, joint) in enumerate(zip(chain.links, robot.joints, strict=True)):
        child = f"link{i + 1}"
        axis = "0 0 1" if link.scale > 0 else "0 0 -1"
        lo, hi = math.radians(joint.min_deg), math.radians(joint.max_deg)
        parts.append(
            f'  <joint name="j{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/>{_origin(origin)}<axis xyz="{axis}"/>'
            f'<limit lower="{lo!r}" upper="{hi!r}" effort="{EFFORT_NM}" '
            f'velocity="{math.radians(joint.max_speed_dps)!r}"/></joint>'
        )
        parts.append(_link(child, [housing, *_segments(link)]))
        parent, origin = child, _fixed_part(link)
    parts.append(
        f'  <joint name="tool" type="fixed"><parent link="{parent}"/><child link="tcp"/>'
        f"{_origin(origin @ _fixed_part(chain.tool))}</joint>"
    )
    tool_visuals = _gripper_visuals()
    if abs(chain.tool.a) < 1e-9 and abs(chain.tool.d) > 1e-9:
        origin_t = f'<origin xyz="0 0 {-chain.tool.d * MM / 2!r}" rpy="0 0 0"/>'
        length = abs(chain.tool.d) * MM
        tool_visuals.append(_visual(_cylinder(LINK_RADIUS, length), origin_t, "link"))
    parts.append(_link("tcp", tool_visuals))
    parts.append("</robot>\n")
    return "\n".join(parts)


def joint_names() -> tuple[str, ...]:
    return tuple(f"j{i}" for i in range(1, 6))
