"""Choosing the arm's port in the page (issue 13 item 1): the user types (or picks) another
arm's port and taps Connect: the server drives that arm without a restart; a port that is no
arm says why and what to do, and the arm stays on the port it had."""

from __future__ import annotations

import pytest

from app.link.pty_sim import start_pty_sim
from tests.support.browser import element_png, open_pendant_page
from tests.support.server import wait_for

pytestmark = pytest.mark.browser


def test_connect_to_another_port_from_the_page(browser, fresh_pendant, artifacts_dir):
    second = start_pty_sim(115200)
    try:
        with open_pendant_page(browser, fresh_pendant, "laptop") as page:
            page.evaluate(
                "fetch('api/v1/control', {method: 'POST', headers: {'Content-Type':"
                " 'application/json', 'X-Client-Id': window.__pendant.identity.id},"
                ' body: \'{"action": "takeover"}\'})'
            )
            wait_for(lambda: fresh_pendant.state()["control"]["owner"], 30, what="control")
            page.fill("#link-port", "/dev/ttyARMPENDANT-NONE")
            page.click("#btn-link-connect", force=True)
            page.wait_for_function(
                "document.getElementById('link-msg').textContent.includes('Not switched')",
                timeout=30_000,
            )
            assert "there is no port" in page.inner_text("#link-msg").lower()
            assert fresh_pendant.state()["link"]["port"] == "sim"
            page.fill("#link-port", second.link_path)
            page.select_option("#link-baud", "115200")
            page.click("#btn-link-connect", force=True)
            page.wait_for_function(
                "document.getElementById('link-msg').textContent.includes('the arm is now on')",
                timeout=60_000,  # the port is probed first (up to 3 s), then connected
            )
            wait_for(
                lambda: (
                    fresh_pendant.state()["link"]["port"] == second.link_path
                    and fresh_pendant.state()["link"]["status"] == "connected"
                ),
                30,
                what="the page's switch on the server",
            )
            page.wait_for_function(
                "document.getElementById('link-status').textContent === 'arm: connected'",
                timeout=60_000,
            )
            element_png(page, ".link-row", artifacts_dir / "port-switch.png")
    finally:
        second.stop()
