"""The 3D twin's target tools, driven as a browser drives them (viser's own messages over the
pendant's same-origin WebSocket) against a real ``armpendant serve`` on the simulated arm:
the TCP gizmo previews a target through the IK and moves the arm there only on "Move to
target"; an unreachable target is refused in the panel and nothing moves; the program path's
scrubber puts the ghost arm where the path is at that point.

Expected poses come from the kinematic model here, not from the view's own numbers."""

from __future__ import annotations

import inspect
from collections.abc import Iterator

import numpy as np
import pytest

from app.viewer.geometry import MM, quat_wxyz
from app.viewer.path import Move, plan_path
from kinematics import default_robot
from tests.support.server import wait_for
from tests.support.viser_client import ViserClient

pytestmark = pytest.mark.timeout(120)

ROBOT = default_robot()
TARGET_Q = (25.0, 20.0, 30.0, 0.0, 15.0)  # inside the limits, away from where the arm starts
PANEL = "TCP target"
GO = "Move to target"


def _tcp_node(view: ViserClient, root: str) -> dict:
    """The scene node of the drawing's last kinematic frame (the TCP), e.g. /ghost/f5."""
    frames = [n for n in view.scene if n.startswith(f"{root}/f") and n[len(root) + 2 :].isdigit()]
    return view.scene[max(frames, key=lambda n: int(n[len(root) + 2 :]))]


def _ghost_at(view: ViserClient, point_mm, tol_mm: float) -> bool:
    """The ghost arm is shown with its TCP within ``tol_mm`` of ``point_mm``."""
    if not view.scene.get("/ghost", {}).get("visible"):
        return False
    tcp = np.asarray(_tcp_node(view, "/ghost")["position"]) / MM
    return bool(np.linalg.norm(tcp - np.asarray(point_mm)) < tol_mm)


def _still(pendant, frames: int = 10) -> dict:
    """The state once the arm is idle and has held its joints over ``frames`` state frames.

    A move ends (idle) when the arm reports itself within 0.15 deg of the target, so the last
    tenth of a degree may still arrive after that: the joints must then hold, within 5 s."""
    wait_for(lambda: pendant.state()["mode"] == "idle", timeout=20, what="arm idle")
    first = pendant.state()

    def held():
        nonlocal first
        now = pendant.state()
        if now["seq"] < first["seq"] + frames:
            return None
        if now["mode"] == "idle" and np.allclose(now["joints"], first["joints"], atol=0.05):
            return now
        first = now
        return None

    return wait_for(held, timeout=5, what="the arm idle and holding still")


def _drag_to(view: ViserClient, position_mm, wxyz) -> str:
    """Drag the gizmo to a pose; the panel's text once the view has checked that pose."""
    view.drag("/target", np.asarray(position_mm) * MM, wxyz)
    xyz = ", ".join(f"{v:.0f}" for v in position_mm)
    view.wait(lambda c: f" at {xyz} mm" in c.markdown_in(PANEL), what=f"the check of {xyz}")
    return view.markdown_in(PANEL)


def _move_to_target_arrives(view: ViserClient, pendant, target_mm) -> None:
    """Press "Move to target": the arm moves and its TCP ends within 1 mm of the target."""
    view.click(GO)
    wait_for(lambda: pendant.state()["mode"] == "moving", timeout=5, what="moving to target")
    arrived = np.asarray(_still(pendant)["tcp"]["position"])
    assert np.linalg.norm(arrived - target_mm) < 1.0, f"TCP at {arrived}, target {target_mm}"


@pytest.fixture(scope="module")
def view(pendant) -> Iterator[ViserClient]:
    """A 3D view connected through the relay, holding control of a confirmed, idle arm:
    someone else readies the arm, then the view's own "Take control" button takes it."""
    with pendant.ready_as("someone-else"):
        pass
    with ViserClient(f"ws://127.0.0.1:{pendant.port}/viser") as v:
        _take_control(v, pendant)
        yield v


def _take_control(v: ViserClient, pendant) -> None:
    """The view's own button (its client id is a secret: no request can act as the view)."""
    v.wait(lambda c: c.element("Take control").get("visible"), what="Take control offered")
    v.click("Take control")
    wait_for(lambda: pendant.state()["control"]["owner_name"] == "3D view", what="view in control")


def test_gizmo_previews_a_reachable_target_and_moves_there_on_demand(view, pendant):
    before = _still(pendant)
    T = ROBOT.fk(np.asarray(TARGET_Q))
    target_mm = T[:3, 3]
    info = _drag_to(view, target_mm, quat_wxyz(T[:3, :3]))
    assert info.startswith("**reachable**"), info
    view.wait(lambda c: not c.element(GO).get("disabled"), what="Move to target enabled")
    # previewed on the ghost through the IK: its TCP is on the target; the arm has not moved
    view.wait(lambda c: _ghost_at(c, target_mm, 1.0), what="ghost TCP on the target")
    assert np.allclose(_still(pendant)["joints"], before["joints"], atol=0.05)

    _move_to_target_arrives(view, pendant, target_mm)


def test_a_fast_drag_ends_previewed_and_executed_where_the_gizmo_stopped(view, pendant):
    """viser runs the gizmo's callbacks in a thread pool, not in order: a burst of drag
    updates must still leave the preview on the last pose, and "Move to target" go there."""
    before = _still(pendant)
    poses = [ROBOT.fk(np.asarray(TARGET_Q) + k) for k in np.linspace(0.0, -10.0, 40)]
    for T in poses:  # one drag gesture: 40 updates back to back, ending at TARGET_Q - 10
        view.drag("/target", T[:3, 3] * MM, quat_wxyz(T[:3, :3]))
    target_mm = poses[-1][:3, 3]
    xyz = ", ".join(f"{v:.0f}" for v in target_mm)
    view.wait(lambda c: f" at {xyz} mm" in c.markdown_in(PANEL), what="the last pose checked")
    view.wait(lambda c: _ghost_at(c, target_mm, 1.0), what="ghost TCP on the last pose")
    assert np.allclose(_still(pendant)["joints"], before["joints"], atol=0.05)
    _move_to_target_arrives(view, pendant, target_mm)


def test_gizmo_refuses_an_unreachable_target_and_nothing_moves(view, pendant):
    before = _still(pendant)
    # first a reachable preview elsewhere (not executed), so a stale solution would show
    T = ROBOT.fk(np.asarray(TARGET_Q) - 15.0)
    assert _drag_to(view, T[:3, 3], quat_wxyz(T[:3, :3])).startswith("**reachable**")
    far_mm = (900.0, 0.0, 300.0)  # ~0.9 m out: the arm reaches about 0.45 m
    info = _drag_to(view, far_mm, (1.0, 0.0, 0.0, 0.0))
    assert info.startswith("**unreachable**") and "nearest reachable" in info, info
    assert view.element(GO).get("disabled") is True
    view.click(GO)  # a press that raced the refusal: still nothing may move
    after = _still(pendant, frames=25)
    assert np.allclose(after["joints"], before["joints"], atol=0.05)
    assert after["target"] is None or np.allclose(after["target"], before["joints"], atol=0.5)


def test_gizmo_says_a_target_in_the_table_would_enter_it_and_nothing_moves(view, pendant):
    """The shipped robot file keeps every part above the base plate's top (z 0): a target
    the IK reaches with the palm below it is shown as in a keep-out zone, not offered."""
    before = _still(pendant)
    T = ROBOT.fk(np.asarray((0.0, -40.0, -20.0, 0.0, 0.0)))  # the palm 7 mm below z 0
    info = _drag_to(view, T[:3, 3], quat_wxyz(T[:3, :3]))
    assert info.startswith("**in a keep-out zone**"), info
    assert "would go below the table (no part below z = 0 mm" in info
    assert view.element(GO).get("disabled") is True
    view.click(GO)
    assert np.allclose(_still(pendant, frames=25)["joints"], before["joints"], atol=0.05)


def test_scrubber_puts_the_ghost_where_the_path_is(view, pendant):
    start = np.asarray(_still(pendant)["joints"])
    a, b = (10.0, 0.0, 20.0, 0.0, 0.0), (-20.0, 15.0, 10.0, 0.0, 20.0)
    with pendant.api("teacher") as api:  # teaches the program, then the view takes control back
        api.post("/control", json={"action": "takeover"}).raise_for_status()
        ids = [
            api.post("/positions", json={"name": n, "joints": list(q)}).json()["id"]
            for n, q in (("scrub-a", a), ("scrub-b", b))
        ]
        steps = [
            {"type": "move", "position_id": ids[0], "kind": "joint"},
            {"type": "move", "position_id": ids[1], "kind": "linear"},
        ]
        prog = api.post("/programs", json={"name": "scrub", "loops": 1, "steps": steps})
        prog.raise_for_status()
    _take_control(view, pendant)
    option = f"{prog.json()['id']}: scrub"
    view.wait(lambda c: option in c.element("Program").get("options", ()), what="program listed")
    view.set_value("Program", option)
    view.wait(
        lambda c: "2 moves, all reachable" in c.markdown_in("Program path"), what="path drawn"
    )
    n = int(view.element("Preview").get("max")) + 1
    # the start, the joint move's samples, then the line as the controller samples it
    per_joint = inspect.signature(plan_path).parameters["samples_per_move"].default
    per_line = n - 1 - per_joint
    assert n == len(plan_path(ROBOT, start, [Move("joint", a), Move("linear", b)]).q)

    # halfway through the joint move, in joint space
    i = per_joint // 2
    q = start + (np.asarray(a) - start) * (i / per_joint)
    view.set_value("Preview", i)
    view.wait(lambda c: _ghost_at(c, ROBOT.position(q), 0.5), what="ghost halfway to A")

    # halfway along the straight line from A to B
    i = per_joint + per_line // 2
    t = (i - per_joint) / per_line
    p = ROBOT.position(a) + (ROBOT.position(b) - ROBOT.position(a)) * t
    view.set_value("Preview", i)
    view.wait(lambda c: _ghost_at(c, p, 1.0), what="ghost halfway along the line")
    assert np.allclose(_still(pendant)["joints"], start, atol=0.05), "a preview moved the arm"


def _status_text(view: ViserClient) -> str:
    """The view's status line (mode, E-stop, who holds control)."""
    return next((t for t in view.markdown_texts() if "control:" in t), "")


def test_panel_shows_an_estop_at_once_and_its_reset(view, pendant):
    """The status text is throttled to 4 Hz, but an E-stop (a change of mode) shows at once."""
    _still(pendant)
    with pendant.api("someone-else") as other:
        other.post("/estop", json={}).raise_for_status()
    view.wait(lambda c: "E-STOP latched" in _status_text(c), timeout=2, what="E-stop in the panel")
    with pendant.api("resetter") as holder:  # takes control to reset; the view takes it back
        holder.post("/control", json={"action": "takeover"}).raise_for_status()
        holder.post("/reset", json={}).raise_for_status()
    _take_control(view, pendant)
    view.wait(
        lambda c: "E-STOP" not in _status_text(c) and "**idle**" in _status_text(c),
        timeout=2,
        what="the reset in the panel",
    )
