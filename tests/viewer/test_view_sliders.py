"""The 3D view's joint sliders against a real ``armpendant serve``, driven as a browser drives
them (viser's messages over the page's own view): a newer slider value replaces the view's
manual move still running, and a slider never stops a running program (it is refused, and
the program goes on to its end).

What the arm is busy with now comes from the controller, not from the view's state
snapshot, which can lag by seconds on a loaded machine. Under two CPU burners a value typed
beside a slider once never arrived (test_viewer_one_client); the suspected cause: the
second keystroke's move, refused "busy" by the first, was dropped because the stale
snapshot said "idle"."""

from __future__ import annotations

import pytest

from kinematics import default_robot
from tests.support.server import joint_settled_at, wait_for
from tests.support.viser_client import page_view

pytestmark = pytest.mark.timeout(180)

J1 = f"J1 {default_robot().joints[0].name}"
PAGE = "web-page-sliders-0001"


def test_a_newer_slider_value_replaces_the_move_still_running(pendant):
    with pendant.ready_as(PAGE) as page, page_view(pendant, PAGE) as view:
        page.put("/speed", json={"percent": 10}).raise_for_status()
        start = pendant.state()["joints"][0]
        far, near = (start - 60.0, start - 10.0) if start > 0 else (start + 60.0, start + 10.0)
        view.set_value(J1, far)
        wait_for(lambda: pendant.state()["mode"] == "moving", timeout=10, what="moving")
        view.set_value(J1, near)
        joint_settled_at(pendant, near, "J1 at the newer value")
        assert not [n for n in view.notifications if "Refused" in str(n.get("title"))]
        page.put("/speed", json={"percent": 50}).raise_for_status()


def test_a_slider_never_stops_a_running_program(pendant):
    with pendant.ready_as(PAGE) as page, page_view(pendant, PAGE) as view:
        start = pendant.state()["joints"][0]
        to = start - 50.0 if start > 0 else start + 50.0
        pos = page.post("/positions", json={"name": "slider-program-to",
                                            "joints": [to, 0, 0, 0, 0]})  # fmt: skip
        pos.raise_for_status()
        prog = page.post("/programs", json={"name": "slider-program", "steps": [
            {"type": "move", "position_id": pos.json()["id"], "kind": "joint",
             "speed_percent": 10}]})  # fmt: skip
        prog.raise_for_status()
        page.post(f"/programs/{prog.json()['id']}/run", json={}).raise_for_status()
        wait_for(lambda: abs(pendant.state()["joints"][0] - start) > 2, timeout=10,
                 what="the program moving J1")  # fmt: skip
        view.set_value(J1, start)
        view.wait(lambda c: any("busy" in str(n.get("title")) for n in c.notifications),
                  timeout=20, what="the slider refused as busy")  # fmt: skip
        assert pendant.state()["program"] is not None, "the slider stopped the program"
        joint_settled_at(pendant, to, "J1 at the program's position")
        wait_for(lambda: pendant.state()["program"] is None, timeout=10, what="program ended")
