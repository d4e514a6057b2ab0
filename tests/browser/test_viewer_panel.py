"""The 3D view full screen (``/viser/`` on the pendant's port) at a laptop viewport: its joint
sliders jog the real arm as client ``3d-view``, a refusal shows as a viser notification with a
"Take control" button, and a program's path is checked and drawn."""

from __future__ import annotations

import re

import pytest

from tests.support.browser import VIEWPORTS, view_context
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


def _row(page, label: str):
    """The viser GUI row whose label reads exactly ``label``."""
    exact = re.compile(f"^{re.escape(label)}$")
    return page.locator("label").filter(has_text=exact).first.locator("xpath=ancestor::div[3]")


def _number_input(page, label: str):
    return _row(page, label).locator("input.mantine-NumberInput-input")


def _set(page, label: str, value: float) -> None:
    box = _number_input(page, label)
    box.click()
    box.press("Control+a")
    box.type(str(value))
    box.press("Enter")
    box.press("Tab")


def test_sliders_jog_the_arm_and_refusals_offer_take_control(browser, pendant):
    with pendant.ready_as("someone-else") as other:
        a = other.post("/positions", json={"name": "view-a", "joints": [0, 0, 0, 0, 0]})
        b = other.post("/positions", json={"name": "view-b", "joints": [30, 10, 20, 0, 0]})
        steps = [
            {"type": "move", "position_id": a.json()["id"], "kind": "joint"},
            {"type": "move", "position_id": b.json()["id"], "kind": "linear"},
        ]
        prog = other.post("/programs", json={"name": "view-path", "loops": 1, "steps": steps})
        prog.raise_for_status()

    ctx = view_context(browser, **VIEWPORTS["laptop"])
    page = ctx.new_page()
    page.goto(pendant.url + "/viser/")
    _number_input(page, "J1 base").wait_for(timeout=30000)

    # someone else holds control: the slider is refused, with the reason and a way out
    _set(page, "J1 base", 20)
    refusal = page.locator(".mantine-Notification-root", has_text="not_in_control")
    refusal.first.wait_for(timeout=10000)
    assert pendant.state()["joints"][0] == pytest.approx(0, abs=0.5)
    take = page.get_by_role("button", name="Take control")
    take.wait_for(timeout=30_000)
    take.click()
    wait_for(
        lambda: pendant.state()["control"]["owner_name"] == "3D view", what="3D view in control"
    )

    # now the slider moves the real arm
    target = pendant.state()["joints"][0] + 15
    _set(page, "J1 base", round(target))
    wait_for(
        lambda: abs(pendant.state()["joints"][0] - round(target)) < 0.5,
        timeout=30,
        what="J1 at the slider's value",
    )

    # the program's path: checked through the IK and drawn
    _row(page, "Program").locator("input.mantine-Select-input").click()
    page.get_by_role("option", name="view-path").click()
    page.get_by_text("2 moves, all reachable and within limits.").wait_for(timeout=10000)
    ctx.close()
