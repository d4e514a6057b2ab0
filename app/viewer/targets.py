"""A transform gizmo to drag a TCP target, previewed through the IK on the ghost arm and
executed only when asked."""

from __future__ import annotations

import numpy as np

from kinematics.orientation import approach_pitch

from .bridge import LatestWins
from .geometry import MM, quat_wxyz


def _rotation(wxyz) -> np.ndarray:
    w, x, y, z = (float(v) for v in wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class TargetGizmo:
    def __init__(self, twin) -> None:
        self.twin = twin
        self.solution: np.ndarray | None = None
        self.solved_for: tuple[np.ndarray, float] | None = None  # the pose `solution` is for
        gui = twin.server.gui
        with gui.add_folder("TCP target", expand_by_default=True):
            self.show = gui.add_checkbox("Show target gizmo", initial_value=True)
            self.info = gui.add_markdown("Drag the gizmo to preview a target.")
            self.go = gui.add_button("Move to target", disabled=True, color="green")
            self.reset = gui.add_button("Target ← current TCP")
        self.handle = twin.server.scene.add_transform_controls(
            "/target", scale=0.12, line_width=2.0, disable_sliders=True
        )
        self._place_at(twin.current_joints())
        self.preview = LatestWins(self._solve, twin.refused)
        self.handle.on_update(self._on_drag)
        self.show.on_update(lambda ev: setattr(self.handle, "visible", self.show.value))
        self.go.on_click(lambda ev: self._execute(ev.client))
        self.reset.on_click(lambda ev: self._reset())

    def follow(self, q) -> None:
        self._place_at(q)

    def _place_at(self, q) -> None:
        T = self.twin.robot.fk(q)
        self.handle.position = tuple(T[:3, 3] * MM)
        self.handle.wxyz = tuple(quat_wxyz(T[:3, :3]))

    def _reset(self) -> None:
        self._place_at(self.twin.current_joints())
        self.solution = None
        self.go.disabled = True
        self.info.content = "Drag the gizmo to preview a target."
        if self.twin.ghost_source == "gizmo":
            self.twin.hide_ghost()

    def _on_drag(self, event) -> None:
        if event.client is None:
            return
        self.twin.ghost_source = "gizmo"  # stop following the TCP while dragged
        # viser runs update callbacks in a thread pool, not necessarily in order: solve for
        # where the gizmo is when the solver gets to it, never for this event's (maybe older)
        # pose
        self.preview.request(None)

    def _target_now(self) -> tuple[np.ndarray, float]:
        """The gizmo's pose now: TCP position (mm) and the IK's pitch (the elevation of the
        tool's approach (z) axis, degrees)."""
        pos = np.asarray(self.handle.position, dtype=float) / MM
        return pos, approach_pitch(float(_rotation(self.handle.wxyz)[2, 2]))

    def _solve(self, target=None) -> None:
        pos, pitch = self._target_now() if target is None else target
        self.solved_for = (pos, pitch)
        robot = self.twin.controller.robot  # the limits the move will be checked against
        q_near = self.twin.current_joints()
        res = robot.solve(pos, pitch=pitch, q_near=q_near)
        note = ""
        if not (res.reachable and res.solutions):
            free = robot.solve(pos, q_near=q_near)
            if free.reachable and free.solutions:
                res, note = free, f" (pitch {pitch:.0f}° not reachable here: free pitch used)"
        xyz = ", ".join(f"{v:.0f}" for v in pos)
        if res.reachable and res.solutions:
            q = np.asarray(res.solutions[0], dtype=float)
            self.solution = q
            self.twin.show_ghost(q, "gizmo")
            self.go.disabled = False
            joints = ", ".join(f"{v:.1f}" for v in q)
            guard = getattr(self.twin.controller, "guard", None)
            hit = guard.entering(q_near, q) if guard is not None else None
            if hit is not None:  # the controller would refuse the move: say why here
                self.go.disabled = True
                self.info.content = (
                    f"**in a keep-out zone** at {xyz} mm: {guard.words(hit)}  \nJ = {joints}"
                )
            else:
                self.info.content = f"**reachable** at {xyz} mm{note}  \nJ = {joints}"
        else:
            self.solution = None
            self.go.disabled = True
            near = ", ".join(f"{v:.0f}" for v in np.asarray(res.nearest_position, dtype=float))
            self.info.content = (
                f"**unreachable** at {xyz} mm: {res.message}  \nnearest reachable: {near} mm"
            )

    def _execute(self, client) -> None:
        pos, pitch = self._target_now()
        done = self.solved_for
        if done is None or np.abs(done[0] - pos).max() > 0.01 or abs(done[1] - pitch) > 0.01:
            self._solve((pos, pitch))  # the preview lags the gizmo: go where it is now
        q = self.solution
        if q is None:
            return
        joints = [float(v) for v in q]
        who = self.twin.who(client)
        self.twin.safe(lambda: self.twin.bridge.move_joints(joints, client_id=who), client)
        self.twin.ghost_source = "target"
