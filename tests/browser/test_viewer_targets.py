"""The TCP target gizmo as the real 3D view page (``/viser/``, laptop viewport) shows it. The
drag comes from a second viewer speaking viser's own protocol (a mouse drag on a software-
rendered gizmo would be guesswork, and viser's page keeps its socket in a worker, out of
Playwright's reach); the panel is shared, so the page shows the verdict, and the page's own
"Move to target" button, disabled or enabled, is what gets clicked."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.viewer.geometry import MM, quat_wxyz
from kinematics import default_robot
from tests.support.browser import VIEWPORTS, view_context
from tests.support.server import wait_for
from tests.support.viser_client import ViserClient

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]

ROBOT = default_robot()


def test_gizmo_target_in_the_page(browser, pendant):
    with pendant.ready_as("someone-else"):
        pass
    ctx = view_context(browser, **VIEWPORTS["laptop"])
    page = ctx.new_page()
    page.goto(pendant.url + "/viser/")
    go = page.get_by_role("button", name="Move to target")
    go.wait_for(timeout=30000)
    page.get_by_role("button", name="Take control").click()
    wait_for(lambda: pendant.state()["control"]["owner_name"] == "3D view", what="view in control")
    # the page has caught up with the view's messages: a software-rendered page that has just
    # loaded can lag its socket by many seconds (measured here: a verdict the second view had
    # in 0.3 s showed in the page after 17 s, the next one after 2 s)
    page.get_by_text("control: this view").wait_for(timeout=60_000)
    other = ViserClient(f"ws://127.0.0.1:{pendant.port}/viser")  # closed with the context
    ctx.on("close", lambda _: other.close())
    # the second view acts only once it has the scene: a drag sent before viser has given it
    # the gizmo is a drag of nothing (and the verdict never comes)
    other.wait(lambda c: "/target" in c.scene, timeout=30, what="the gizmo in the second view")

    def drag(position_mm, wxyz) -> None:
        other.drag("/target", np.asarray(position_mm) * MM, wxyz)
        xyz = ", ".join(f"{v:.0f}" for v in position_mm)
        verdict = page.get_by_text(re.compile(f"reachable at {re.escape(xyz)} mm"))
        verdict.wait_for(timeout=30_000)

    # unreachable: refused in the panel, the button stays disabled, nothing moves
    before = pendant.state()["joints"]
    drag((900.0, 0.0, 300.0), (1.0, 0.0, 0.0, 0.0))
    refusal = page.get_by_text(re.compile(r"unreachable at 900, 0, 300 mm"))
    assert refusal.is_visible()
    assert page.get_by_text(re.compile("nearest reachable")).is_visible()
    assert go.is_disabled()

    # reachable: previewed, then executed on the click
    T = ROBOT.fk(np.array([-20.0, 10.0, 35.0, 10.0, -10.0]))
    drag(T[:3, 3], quat_wxyz(T[:3, :3]))
    page.get_by_text(re.compile(r"^reachable at")).wait_for(timeout=30_000)
    assert np.allclose(pendant.state()["joints"], before, atol=0.05), "moved before the click"
    go.click()

    def arrived():
        s = pendant.state()
        return s["mode"] == "idle" and np.linalg.norm(np.subtract(s["tcp"]["position"],
                                                                  T[:3, 3])) < 1.0  # fmt: skip

    wait_for(arrived, timeout=30, what="the TCP at the gizmo's target")
    ctx.close()
