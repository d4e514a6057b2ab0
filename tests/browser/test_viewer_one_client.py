"""The page and its own embedded 3D view are one client (issue 12 item 6), in real headless
chromium: with the page in control the view's panel says so and offers no "Take control"; a
value typed beside a slider and a fine nudge move the real arm (read from ``GET /state``),
and control stays the page's."""

from __future__ import annotations

import re

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import joint_settled_at

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


def _row(frame, label: str):
    exact = re.compile(f"^{re.escape(label)}$")
    return frame.locator("label").filter(has_text=exact).first.locator("xpath=ancestor::div[3]")


def _j1(pendant) -> float:
    return pendant.state()["joints"][0]


def test_the_embedded_view_acts_with_the_pages_control(browser, pendant, artifacts_dir):
    with open_pendant_page(browser, pendant, "laptop", view3d=True) as page:
        ready(page, pendant)
        owner = pendant.state()["control"]["owner"]
        frame = page.frame_locator("#viewer")
        status = frame.get_by_text("control: this page")
        status.wait_for(timeout=60000)
        assert frame.get_by_role("button", name="Take control").count() == 0 or not (
            frame.get_by_role("button", name="Take control").is_visible()
        )

        # a typed value: the number box beside the J1 slider
        start = round(_j1(pendant))
        box = _row(frame, "J1 base").locator("input.mantine-NumberInput-input")
        box.click(timeout=30000)
        box.press("Control+a")
        box.type(str(start + 12))
        box.press("Enter")
        joint_settled_at(pendant, start + 12, "J1 at the typed value")
        assert pendant.state()["control"]["owner"] == owner

        # fine nudges: J1 (the first joint in the Nudge list) by +1 twice, then -0.5
        for label, to in (("+1°", start + 13), ("+1°", start + 14), ("−0.5°", start + 13.5)):
            frame.get_by_role("button", name=label, exact=True).click(timeout=30000)
            joint_settled_at(pendant, to, f"J1 nudged to {to}")
        assert pendant.state()["control"]["owner"] == owner
        page.wait_for_function(
            "document.getElementById('control-status').textContent === 'control: you'",
            timeout=10000,
        )
        page.screenshot(path=str(artifacts_dir / "viewer-one-client-laptop.png"), timeout=120000)
