"""The 3D twin: a viser server drawing the live arm, with joint sliders that jog the real arm,
a ghost arm for targets, a TCP gizmo (targets.py) and program path preview (program_view.py).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from dataclasses import dataclass

import numpy as np

from . import camera, gate
from .bridge import CLIENT_ID, CLIENT_NAME, ControllerBridge, LatestWins, ViewRefusal, as_refusal
from .identity import ViewKeys
from .program_view import ProgramView
from .scene import GHOST, ArmDrawing
from .targets import TargetGizmo
from .zones import draw_zones

log = logging.getLogger(__name__)

UPDATE_HZ = 30.0
USER_HOLD_S = 1.0  # after a slider drag, live state does not move the slider for this long
MOVE_ATTEMPTS = 3  # a slider move refused "busy" by a move it may replace: tries in all
PLANNING_WAIT_S = 0.2
NUDGES = {"−5°": -5.0, "−1°": -1.0, "−0.5°": -0.5, "+0.5°": 0.5, "+1°": 1.0, "+5°": 5.0}


@dataclass
class _Panel:
    """What one viser client is told about control: it acts as ``who`` (the page's client id
    for the page's own view, else the 3D view's own)."""

    who: str
    tag: str | None
    key: str | None
    status: object = None
    take: object = None


class Twin:
    def __init__(self, controller, store, robot, *, port: int = 0, host: str = "127.0.0.1"):
        self.robot = robot
        self.store = store
        self.bridge = ControllerBridge(controller)
        self.controller = controller
        self.tag = controller.lock.tag_of(CLIENT_ID)  # the state shows the holder's tag
        controller.remember_name(CLIENT_ID, CLIENT_NAME)
        # port 0: a free one. ``self.port`` is the one viser bound (it moves on when a given
        # port is taken); only the relay, which holds ``relay_secret``, can use it.
        self.server, self.relay_secret = gate.start(
            host=host, port=port, label="armpendant 3D", verbose=False
        )
        self.port = self.server.get_port()
        self.state: dict | None = None
        self.keys = ViewKeys()  # the pages' view keys (identity.py)
        self._panels: dict[int, _Panel] = {}
        self.ghost_source = "none"  # none | target | gizmo | scrub | trim
        self._touched = 0.0
        self._ranges_of = None  # the robot whose limits the sliders span
        self._applied: tuple | None = None
        self._stop = threading.Event()
        self._build_scene()
        self._build_joint_panel()
        self.gizmo = TargetGizmo(self)
        self.program = ProgramView(self)
        self._thread = threading.Thread(target=self._run, name="3d-view-update", daemon=True)
        self._thread.start()

    # ---- scene ----------------------------------------------------------------------------
    def _build_scene(self) -> None:
        s = self.server
        s.scene.set_up_direction("+z")
        s.scene.add_grid("/ground", width=1.0, height=1.0, cell_size=0.05, section_size=0.25)
        # the camera frames the arm as it stands (camera.py): each client's on connect, on a
        # view button and whenever its canvas's aspect changes; the person's orbit and zoom
        # stand in between
        home = camera.pose_points(self.robot, self.robot.home)
        first = camera.fit(home, camera.PRESETS["default"], s.initial_camera.fov, 1.5)
        s.initial_camera.position = first.position
        s.initial_camera.look_at = first.look_at
        self._aspects: dict[int, float] = {}
        s.on_client_connect(self._on_connect)
        s.on_client_disconnect(self._on_disconnect)
        guard = getattr(self.controller, "guard", None)
        if guard is not None:  # the keep-out zones in force (robot file or settings)
            self.zones = draw_zones(s.scene, guard.zones)
        self.arm = ArmDrawing(s, "/arm", self.robot)
        self.ghost = ArmDrawing(
            s, "/ghost", self.robot, color=GHOST, joint_color=GHOST, opacity=0.35, tcp_axes=False
        )
        self.ghost.visible = False

    # ---- camera ---------------------------------------------------------------------------
    def set_view(self, client, preset: str = "default") -> None:
        """Frame the arm where it is, from a named direction (camera.PRESETS), on
        ``client``'s canvas."""
        self._frame(client, camera.PRESETS[preset])

    def _frame(self, client, direction) -> None:
        cam = client.camera
        self._aspects[client.client_id] = cam.aspect
        q = (self.state or {}).get("joints") or self.robot.home
        arm = camera.pose_points(self.robot, q)
        camera.apply(client, camera.fit(arm, direction, cam.fov, cam.aspect))

    async def _on_connect(self, client) -> None:
        """Async, so that it runs in the connection's own task and sees its view key."""
        key = gate.VIEW_KEY.get()
        page = self.keys.resolve(key)
        who = page or CLIENT_ID
        panel = _Panel(who, self.controller.lock.tag_of(who), key if page else None)
        panel.status = client.gui.add_markdown("waiting for the arm…", order=-20.0)
        panel.take = client.gui.add_button(
            "Take control", color="orange", visible=False, order=-19.0
        )
        panel.take.on_click(lambda ev: self._take_control(ev.client))
        self._panels[client.client_id] = panel
        if self.state is not None:
            self._status_of(panel, self.state)
        self.set_view(client)
        client.camera.on_update(lambda cam: self._on_camera(client))

    def _on_disconnect(self, client) -> None:
        self._aspects.pop(client.client_id, None)
        self._panels.pop(client.client_id, None)

    def who(self, client) -> str:
        """The client id a viser client acts as."""
        panel = self._panels.get(client.client_id) if client is not None else None
        return panel.who if panel is not None else CLIENT_ID

    def cameras_of(self, key: str) -> list[dict]:
        """The cameras of the views opened with ``key``: where they are and look."""
        clients = self.server.get_clients()
        out = []
        for cid, panel in list(self._panels.items()):
            if panel.key == key and cid in clients:
                cam = clients[cid].camera
                pos, at = np.asarray(cam.position), np.asarray(cam.look_at)
                d = pos - at
                out.append(
                    {
                        "position": pos.round(4).tolist(),
                        "look_at": at.round(4).tolist(),
                        "direction": (d / max(np.linalg.norm(d), 1e-9)).round(4).tolist(),
                        "canvas": [cam.image_width, cam.image_height],
                        "fov_deg": round(float(np.degrees(cam.fov)), 2),
                    }
                )
        return out

    def frame_key(self, key: str, preset: str) -> int:
        """Frame every view opened with the page's view ``key``; how many there were."""
        clients = self.server.get_clients()
        n = 0
        for cid, panel in list(self._panels.items()):
            if panel.key == key and cid in clients:
                self.set_view(clients[cid], preset)
                n += 1
        return n

    def _on_camera(self, client) -> None:
        """A resized canvas (a phone turned, a window dragged): refit, keeping the direction
        the person chose."""
        cam = client.camera
        was = self._aspects.get(client.client_id)
        if was is not None and abs(cam.aspect - was) < 0.02 * was:
            return
        direction = np.asarray(cam.position) - np.asarray(cam.look_at)
        if np.linalg.norm(direction) < 1e-6:
            direction = np.asarray(camera.PRESETS["default"])
        self._frame(client, direction)

    def show_ghost(self, q, source: str, gripper: float | None = None) -> None:
        self.ghost_source = source
        self.ghost.update(q, gripper)
        self.ghost.visible = True

    def hide_ghost(self) -> None:
        self.ghost_source = "none"
        self.ghost.visible = False

    # ---- joint sliders --------------------------------------------------------------------
    def _build_joint_panel(self) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="small", show_share_button=False)
        gui.main_panel.dock_right()  # beside the arm, not over it
        views = {"Reset": "default", "Front": "front", "Side": "side", "Top": "top"}
        self.view_buttons = gui.add_button_group("View", options=list(views))
        self.view_buttons.on_click(
            lambda ev: ev.client and self.set_view(ev.client, views[ev.target.value])
        )
        with gui.add_folder("Joints (jog the arm)"):
            self.sliders = [
                gui.add_slider(
                    f"J{i + 1} {j.name}",
                    min=j.min_deg,
                    max=j.max_deg,
                    step=0.5,
                    initial_value=float(self.robot.home[i]),
                )
                for i, j in enumerate(self.robot.joints)
            ]
            g = self.robot.gripper
            self.grip_slider = gui.add_slider(
                "Gripper", min=g.min_deg, max=g.max_deg, step=1.0, initial_value=g.open_deg
            )
            # fine moves: a slider is 2-3 degrees a pixel; a nudge moves one joint by a
            # small, exact step (the number box beside each slider takes a typed value)
            self.nudge_joint = gui.add_dropdown(
                "Nudge", options=[sl.label for sl in self.sliders] + ["Gripper"]
            )
            self.nudge = gui.add_button_group("By", options=list(NUDGES))
            self.nudge.on_click(lambda ev: self._on_nudge(ev.client, NUDGES[ev.target.value]))
            stop = gui.add_button("Stop", color="red")
        # a request is (viser client, value): each moves the arm as its own client
        self.mover = LatestWins(lambda r: self.safe(lambda: self._move_to(*r), r[0]), log.error)
        self.gripper_mover = LatestWins(
            lambda r: self.safe(
                lambda: self.bridge.set_gripper(r[1], client_id=self.who(r[0])),
                r[0],
            ),
            log.error,
        )
        for sl in self.sliders:
            sl.on_update(self._on_slider)
        self.grip_slider.on_update(self._on_grip)
        stop.on_click(
            lambda ev: self.safe(lambda: self.bridge.stop(client_id=self.who(ev.client)), ev.client)
        )

    def _move_to(self, client, q) -> None:
        """A slider move; a newer slider value replaces a manual move still running (never a
        program's, a jog or a step). What the arm is busy with is read from the controller:
        the view's snapshot can be seconds old on a loaded machine."""
        who = self.who(client)
        for attempt in range(MOVE_ATTEMPTS):
            try:
                self.bridge.move_joints(q, client_id=who)
                return
            except ViewRefusal as r:
                if r.code != "busy" or attempt == MOVE_ATTEMPTS - 1:
                    raise
                doing = self.bridge.activity()
                if doing == "move":
                    self.bridge.stop(client_id=who)
                    self.bridge.wait_idle(5.0)
                elif doing == "planning":  # a move being planned (the page's): let it start
                    time.sleep(PLANNING_WAIT_S)
                elif doing != "idle":  # a program, a jog, a step: not the slider's to stop
                    raise
                # idle: the arm's report moved while this move was planned; send it again

    def _on_slider(self, event) -> None:
        if event.client is None:  # set by the live update, not a person
            return
        self._touched = time.monotonic()
        self.mover.request((event.client, [float(s.value) for s in self.sliders]))

    def _on_nudge(self, client, delta: float) -> None:
        """Move the chosen joint by ``delta`` degrees from where it is going (within its
        limits), as that slider would."""
        if client is None:
            return
        names = [sl.label for sl in self.sliders]
        self._touched = time.monotonic()
        going = self.safe(self.bridge.target, client)  # not the snapshot: it can lag
        if going is None:
            return
        q, grip = going
        if self.nudge_joint.value == "Gripper":
            g = self.robot.gripper
            value = min(max(grip + delta, g.min_deg), g.max_deg)
            self.grip_slider.value = value
            self.gripper_mover.request((client, value))
            return
        i = names.index(self.nudge_joint.value)
        j = self.robot.joints[i]
        q[i] = min(max(q[i] + delta, j.min_deg), j.max_deg)
        self.sliders[i].value = q[i]
        self.mover.request((client, q))

    def _on_grip(self, event) -> None:
        if event.client is None:
            return
        self._touched = time.monotonic()
        self.gripper_mover.request((event.client, self.grip_slider.value))

    # ---- refusals and the control lock -----------------------------------------------------
    def refused(self, exc: Exception, client=None) -> None:
        r = exc if isinstance(exc, ViewRefusal) else as_refusal(exc)
        log.info("3D view refused %s: %s", r.code, r.message)
        if r.code == "not_in_control":
            for cid, panel in list(self._panels.items()):
                if client is None or cid == client.client_id:
                    panel.take.visible = True
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            c.add_notification(f"Refused: {r.code}", r.message, auto_close_seconds=8.0, color="red")

    def safe(self, fn, client=None):
        try:
            return fn()
        except Exception as exc:
            self.refused(exc, client)
            return None

    def _take_control(self, client) -> None:
        who = self.who(client)
        name = CLIENT_NAME if who == CLIENT_ID else self.controller.names.get(who)
        self.safe(lambda: self.bridge.take_control(client_id=who, name=name), client)

    # ---- live state ---------------------------------------------------------------------------
    def on_state(self, state: dict) -> None:
        """Controller listener (runs in the server loop): keep the latest state only."""
        if self.bridge.loop is None:
            self.bridge.set_loop(asyncio.get_running_loop())
        self.state = state

    def _run(self) -> None:
        last_seq = None
        last_status, last_key = 0.0, None
        while not self._stop.wait(1.0 / UPDATE_HZ):
            s = self.state
            try:
                # an open view keeps its control
                self.bridge.seen([panel.who for panel in list(self._panels.values())])
                self.program.poll()
                if s is None or s.get("seq") == last_seq:
                    continue
                last_seq = s.get("seq")
                self._follow_limits()
                self._apply(s)
                # the text at most 4 times a second, but a change of mode, E-stop or
                # control at once
                key = (s.get("mode"), s.get("estop"), (s.get("control") or {}).get("owner"))
                now = time.monotonic()
                if now - last_status > 0.25 or key != last_key:
                    last_status, last_key = now, key
                    self._status(s)
            except Exception:  # a drawing glitch must not stop the twin
                log.exception("3D view update failed")

    def _follow_limits(self) -> None:
        """The sliders span the limits the server enforces (the bring-up narrows them)."""
        robot = self.controller.robot
        if robot is self._ranges_of:
            return
        self._ranges_of = robot
        for sl, j in zip(self.sliders, robot.joints, strict=True):
            if (sl.min, sl.max) != (j.min_deg, j.max_deg):
                sl.min, sl.max = j.min_deg, j.max_deg

    def _apply(self, s: dict) -> None:
        settled = time.monotonic() - self._touched > USER_HOLD_S
        key = (tuple(s.get("joints") or ()), s.get("gripper"), tuple(s.get("target") or ()))
        trim = s.get("bringup") or {}
        key += (settled, self.ghost_source, trim.get("channel"))
        if key == self._applied:  # the state streams at 50 Hz even when nothing moves
            return
        self._applied = key
        q = np.asarray(s.get("joints") or self.robot.home, dtype=float)
        self.arm.update(q, s.get("gripper"))
        if settled:  # sliders show where the arm is going (its target), else where it is
            shown = np.asarray(s.get("target") or q, dtype=float)
            for sl, v in zip(self.sliders, shown, strict=True):
                if abs(sl.value - v) > 0.25:
                    sl.value = round(float(v) * 2) / 2
            g = s.get("gripper")
            if g is not None and abs(self.grip_slider.value - g) > 0.5:
                self.grip_slider.value = round(float(g))
        if self.ghost_source != "gizmo":  # the gizmo rides on the TCP until someone drags it
            self.gizmo.follow(q)
        # the trim wizard: the reference pose as a ghost, the real arm is nudged onto it
        if trim.get("reference") is not None and self.ghost_source in ("none", "target"):
            self.show_ghost(trim["reference"], "trim", trim.get("reference_gripper"))
        elif trim.get("reference") is None and self.ghost_source == "trim":
            self.hide_ghost()
        target = s.get("target")
        if self.ghost_source in ("none", "target"):
            if target is not None and np.max(np.abs(np.asarray(target) - q)) > 1.5:
                self.show_ghost(target, "target", s.get("target_gripper"))
            elif self.ghost_source == "target":
                self.hide_ghost()

    def _status(self, s: dict) -> None:
        for panel in list(self._panels.values()):
            self._status_of(panel, s)

    def _status_of(self, panel: _Panel, s: dict) -> None:
        owner = (s.get("control") or {}).get("owner")
        name = (s.get("control") or {}).get("owner_name") or owner
        mine = owner is not None and owner == panel.tag
        panel.take.visible = bool(owner) and not mine
        p = (s.get("tcp") or {}).get("position") or [0, 0, 0]
        if mine:
            lock = "this view" if panel.who == CLIENT_ID else "this page"
        else:
            lock = name or "nobody"
        estop = " · **E-STOP latched**" if s.get("estop") else ""
        text = (
            f"**{s.get('mode', '?')}**{estop} · control: {lock}  \n"
            f"TCP {p[0]:.0f}, {p[1]:.0f}, {p[2]:.0f} mm"
        )
        if text != panel.status.content:
            panel.status.content = text

    def current_joints(self) -> np.ndarray:
        s = self.state
        if s and s.get("joints"):
            return np.asarray(s["joints"], dtype=float)
        return np.asarray(self.robot.home, dtype=float)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        gate.stop(self.server)
