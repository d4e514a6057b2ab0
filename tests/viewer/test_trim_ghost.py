"""The trim wizard's ghost (issue 13 item 2): while a servo is trimmed, the 3D view draws the
reference pose as a translucent arm, after the arm has arrived there too (a move's target
ghost would be gone by then), and takes it away when the wizard finishes. Driven through the
REST API, read from viser's own scene messages."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from app.viewer.geometry import MM
from kinematics import default_robot
from tests.support.server import wait_for
from tests.support.viser_client import ViserClient

pytestmark = pytest.mark.timeout(120)

ROBOT = default_robot()


def _ghost_tcp(view: ViserClient):
    if not view.scene.get("/ghost", {}).get("visible"):
        return None
    frames = [n for n in view.scene if n.startswith("/ghost/f") and n[8:].isdigit()]
    if not frames:
        return None
    return np.asarray(view.scene[max(frames, key=lambda n: int(n[8:]))]["position"]) / MM


@pytest.fixture
def view(pendant) -> Iterator[ViserClient]:
    with ViserClient(f"ws://127.0.0.1:{pendant.port}/viser") as v:
        yield v


def test_the_reference_pose_is_a_ghost_while_a_servo_is_trimmed(view, pendant):
    with pendant.ready_as("trimmer") as api:
        api.post("/move", json={"joints": [30, 10, 20, 0, 10]}).raise_for_status()
        wait_for(lambda: pendant.state()["mode"] == "idle", 20, what="idle away from home")
        view.wait(lambda c: _ghost_tcp(c) is None, what="no ghost at rest")
        api.post("/bringup/begin", json={"channel": 2}).raise_for_status()
        wait_for(lambda: pendant.state()["mode"] == "idle", 20, what="at the reference pose")
        ref = np.asarray(ROBOT.position(np.asarray(ROBOT.home, float)))

        def ghost_on_reference(c: ViserClient) -> bool:
            tcp = _ghost_tcp(c)
            return tcp is not None and float(np.linalg.norm(tcp - ref)) < 1.0

        view.wait(ghost_on_reference, what="the ghost at the reference pose")
        api.post("/bringup/trim", json={"channel": 2, "step": 10}).raise_for_status()
        view.wait(ghost_on_reference, what="the ghost still there after a nudge")
        api.post("/bringup/finish", json={}).raise_for_status()
        view.wait(lambda c: _ghost_tcp(c) is None, what="the ghost gone after the wizard")


def test_the_sliders_span_the_captured_limits(view, pendant):
    with pendant.ready_as("limiter") as api:
        api.post("/move", json={"joints": [30, 0, 0, 0, 0]}).raise_for_status()
        wait_for(lambda: pendant.state()["mode"] == "idle", 20, what="idle at J1 = 30")
        api.post("/bringup/limit", json={"joint": 1, "end": "max"}).raise_for_status()
        try:

            def j1_range(c: ViserClient) -> tuple:
                e = c.element("J1 base")
                return (e.get("min"), e.get("max"))

            view.wait(lambda c: j1_range(c) == (-90.0, 30.0), what="J1's slider up to 30 only")
        finally:
            api.post("/bringup/limit/reset", json={"joint": 1}).raise_for_status()
        view.wait(lambda c: j1_range(c) == (-90.0, 90.0), what="J1's slider back to 90")
