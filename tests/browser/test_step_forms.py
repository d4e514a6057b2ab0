"""The program step forms of static/steps.js in real headless chromium against a real
``armpendant serve``: the "set speed" step is refused outside 1..100 % in words, added to the
list in words, and saved to the server as the API's step."""

from __future__ import annotations

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(180)]


def test_set_speed_step_form(browser, pendant, artifacts_dir):
    with open_pendant_page(browser, pendant, "phone") as page:
        ready(page, pendant)
        me = page.evaluate("window.__pendant.identity.id")
        page.get_by_role("tab", name="Programs").click()
        page.locator("#btn-prog-new").click()
        page.fill("#prog-name", "slow-form")
        page.fill("#step-speed", "150")
        page.click("#btn-add-speed")
        page.wait_for_function(
            "document.getElementById('banner-text').textContent.includes('1..100')",
            polling=100,
            timeout=10000,
        )
        assert page.locator("#prog-steps li:not(.empty)").count() == 0
        page.fill("#step-speed", "30")
        page.click("#btn-add-speed")
        item = page.locator("#prog-steps li").first
        assert "speed 30 % from here on" in item.inner_text()
        page.screenshot(path=str(artifacts_dir / "pendant-phone-set-speed-step.png"))
        page.click("#btn-prog-save")

        def saved():
            with pendant.api(me) as api:
                progs = [p for p in api.get("/programs").json() if p["name"] == "slow-form"]
            return progs[0] if progs else None

        prog = wait_for(saved, timeout=10, what="the program saved")
        assert prog["steps"] == [{"type": "set_speed", "percent": 30.0}]
