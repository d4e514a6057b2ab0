"""The page says why the arm is not connected and what to do (issue 13 items 1 and 4): a
pendant started on a port that does not exist shows the server's words (plug it in, pick a
port), and a connected arm's firmware and protocol show beside the device name."""

from __future__ import annotations

import pytest

from tests.support.browser import VIEWPORTS, open_pendant_page
from tests.support.server import start_server

pytestmark = pytest.mark.browser


def test_a_missing_port_is_explained_on_the_page(browser, tmp_path, artifacts_dir):
    srv = start_server(tmp_path, serial="/dev/ttyARMPENDANT-NONE", wait_link=False)
    ctx = browser.new_context(**VIEWPORTS["phone"])
    try:
        page = ctx.new_page()
        page.goto(srv.url + "/")
        page.wait_for_function(
            "!document.getElementById('link-problem').hidden", polling=100, timeout=30_000
        )
        text = page.inner_text("#link-problem")
        assert "there is no port /dev/ttyARMPENDANT-NONE" in text, text
        assert "plug the arm in" in text, text
        assert page.inner_text("#arm-firmware") == "not connected"
        page.screenshot(path=str(artifacts_dir / "link-problem-phone.png"))
    finally:
        ctx.close()
        srv.stop()
    srv.assert_no_tracebacks()


def test_the_connected_arms_firmware_is_shown(browser, pendant):
    with open_pendant_page(browser, pendant, "laptop") as page:
        page.wait_for_function(
            "document.getElementById('arm-firmware').textContent.includes('protocol 1')",
            polling=100,
            timeout=30_000,
        )
        assert pendant.state()["link"]["firmware"] in page.inner_text("#arm-firmware")
        assert page.locator("#link-problem").is_hidden()
