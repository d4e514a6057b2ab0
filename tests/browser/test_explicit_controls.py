"""Controls that say what they do (issue 27 item 7), on the phone size (touch): "Take control"
is offered while control is free and takes it (the server says who holds it); a jog ended by
the tab being hidden says why once the page is seen again (the server's jog stopped); the icon
buttons of the Positions list show their word on a touch screen."""

from __future__ import annotations

import pytest

from tests.support.browser import Finger, open_pendant_page
from tests.support.server import wait_for

pytestmark = pytest.mark.browser

HIDE = (
    "(h) => { Object.defineProperty(document, 'hidden', {value: h, configurable: true});"
    " document.dispatchEvent(new Event('visibilitychange')); }"
)


def test_take_control_hidden_tab_says_why_touch_labels(browser, pendant):
    with pendant.api("explicit-setup") as c:
        c.post("/control", json={"action": "takeover"}).raise_for_status()
        c.post("/reset")
        if not pendant.state()["confirmed"]:
            c.post("/confirm").raise_for_status()
        c.post("/positions", json={"name": "shelf", "joints": [5, 0, 0, 0, 0]})
        c.post("/control", json={"action": "release"}).raise_for_status()
    with open_pendant_page(browser, pendant, "phone") as page:
        take = page.locator("#btn-take-control")
        take.wait_for(state="visible", timeout=30_000)  # control is free: offered
        assert pendant.state()["control"]["owner"] is None
        take.click()
        page.wait_for_function(
            "document.getElementById('control-status').dataset.state === 'mine'",
            timeout=30_000,
        )
        assert pendant.state()["control"]["owner_name"] == "phone"
        take.wait_for(state="hidden", timeout=30_000)

        wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="idle")
        name = "J1 Base plus" if pendant.state()["joints"][0] < 40 else "J1 Base minus"
        finger = Finger(page, touch=True)
        finger.down(page.get_by_role("button", name=name))
        wait_for(lambda: pendant.state()["mode"] == "jogging", 30, what="jogging")
        page.evaluate(HIDE, True)
        wait_for(lambda: pendant.state()["mode"] != "jogging", 5, what="stopped by the hide")
        finger.up()
        page.evaluate(HIDE, False)
        page.wait_for_function(
            "!document.getElementById('banner').hidden && document.getElementById("
            "'banner-text').textContent.includes('the page was hidden')",
            timeout=30_000,
        )

        page.click("[data-tab=positions]")
        row = page.locator("#pos-list li", has_text="shelf")
        row.wait_for(timeout=30_000)
        words = row.locator(".touch-label").all_inner_texts()
        assert {"Rename", "Delete", "Up", "Down"} <= set(words), words
        for label in row.locator(".touch-label").all():
            box = label.bounding_box()
            assert box and box["width"] > 10 and box["height"] > 8, (label.inner_text(), box)
