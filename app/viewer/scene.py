"""The arm drawn in viser from the kinematic model: links, joints, TCP frame and gripper.

One node per kinematic frame; each link's cylinder hangs rigidly from one of them, so a
redraw only moves seven frames (batched in one atomic update).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import viser

from .geometry import MM, finger_gap_mm, link_solids, quat_wxyz, z_to

SOLID = (222, 128, 40)
JOINT = (60, 70, 82)
GHOST = (90, 170, 255)
FINGER_LEN_MM = 40.0


class ArmDrawing:
    """A drawn arm (the live twin or a translucent ghost) under scene node ``root``."""

    def __init__(
        self,
        server: viser.ViserServer,
        root: str,
        robot,
        *,
        color: tuple[int, int, int] = SOLID,
        joint_color: tuple[int, int, int] = JOINT,
        opacity: float | None = None,
        radius_mm: float = 11.0,
        tcp_axes: bool = True,
    ) -> None:
        self.server = server
        self.robot = robot
        self.root = root
        home = np.asarray(robot.home, dtype=float)
        rng = np.random.default_rng(7)
        lo = np.array([j.min_deg for j in robot.joints])
        hi = np.array([j.max_deg for j in robot.joints])
        samples = [home, *(rng.uniform(lo, hi) for _ in range(3))]
        solids, _ = link_solids(robot.link_frames, samples)  # a DH chain: no world segments
        n = robot.link_frames(home).shape[0]
        scene = server.scene
        self.root_node = scene.add_frame(root, show_axes=False)
        self.frames = [
            scene.add_frame(
                f"{root}/f{i}",
                show_axes=tcp_axes and i == n - 1,
                axes_length=50 * MM,
                axes_radius=2.5 * MM,
            )
            for i in range(n)
        ]
        # Base plinth and a sphere at each joint (the origin of frames 0..4).
        scene.add_cylinder(
            f"{root}/f0/plinth",
            radius=45 * MM,
            height=20 * MM,
            color=joint_color,
            opacity=opacity,
            position=(0, 0, 10 * MM),
        )
        for i in range(n - 2):
            scene.add_icosphere(
                f"{root}/f{i}/joint",
                radius=radius_mm * 1.45 * MM,
                color=joint_color,
                opacity=opacity,
            )
        for k, s in enumerate(solids):
            mid = (s.start + s.end) / 2 * MM
            scene.add_cylinder(
                f"{root}/f{s.frame}/link{k}",
                radius=radius_mm * MM,
                height=s.length * MM,
                color=color,
                opacity=opacity,
                position=tuple(mid),
                wxyz=tuple(z_to(s.end - s.start)),
            )
        g = robot.gripper
        self._grip = (g.closed_deg, g.open_deg, getattr(g, "stroke_mm", 0.0) or 40.0)
        tcp = f"{root}/f{n - 1}"
        self.fingers = [
            scene.add_box(
                f"{tcp}/finger{side}",
                dimensions=(8 * MM, 6 * MM, FINGER_LEN_MM * MM),
                color=joint_color,
                opacity=opacity,
                position=(0, 0, -FINGER_LEN_MM / 2 * MM),
            )
            for side in ("L", "R")
        ]
        self._last_gap: float | None = None
        self.update(home, g.open_deg)

    def update(self, q: Sequence[float], gripper: float | None = None) -> None:
        F = self.robot.link_frames(np.asarray(q, dtype=float))
        with self.server.atomic():
            for node, T in zip(self.frames, F, strict=True):
                node.position = tuple(T[:3, 3] * MM)
                node.wxyz = tuple(quat_wxyz(T[:3, :3]))
            if gripper is not None:
                gap = finger_gap_mm(gripper, *self._grip)
                if self._last_gap is None or abs(gap - self._last_gap) > 0.2:
                    self._last_gap = gap
                    half = (gap / 2 + 3) * MM
                    self.fingers[0].position = (0, half, -FINGER_LEN_MM / 2 * MM)
                    self.fingers[1].position = (0, -half, -FINGER_LEN_MM / 2 * MM)

    @property
    def visible(self) -> bool:
        return self.root_node.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root_node.visible = value
