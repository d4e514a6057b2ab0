"""Record a hand-jogged path (issue 15 item 3) in chromium: the user taps "Record path", holds
J1 + then J2 +, taps Stop; the program gets a path step with the arm's joint stream (at least
25 samples a second), saved on the server; played back from elsewhere it ends where the jog
ended, through the recorded poses."""

from __future__ import annotations

import numpy as np
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = pytest.mark.browser


def _hold(page, pendant, name: str, joint: int, degrees: float) -> None:
    button = page.get_by_role("button", name=name)
    button.scroll_into_view_if_needed()
    box = button.bounding_box()
    start = pendant.state()["joints"][joint]
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    try:
        wait_for(
            lambda: pendant.state()["joints"][joint] > start + degrees,
            timeout=30,
            what=f"{name} held",
        )
    finally:
        page.mouse.up()
    wait_for(lambda: pendant.state()["mode"] == "idle", timeout=30, what="the jog stopped")


def test_record_a_jogged_path_and_replay_it(browser, pendant, artifacts_dir):
    with open_pendant_page(browser, pendant, "laptop") as page:
        ready(page, pendant)
        with pendant.api("path-setup") as c:
            c.put("/speed", json={"percent": 100})  # the override scales the replay too
        page.click("#btn-record", force=True)
        page.wait_for_function(
            "document.getElementById('btn-record').textContent.includes('Stop recording')",
            timeout=30_000,
        )
        _hold(page, pendant, "J1 base plus", 0, 8)
        _hold(page, pendant, "J2 shoulder plus", 1, 6)
        ended = pendant.state()["joints"]
        page.click("#btn-record", force=True)
        try:
            page.wait_for_function(
                "document.getElementById('banner-text').textContent.includes('Recorded a')",
                timeout=30_000,
            )
        except PlaywrightTimeout:
            pytest.fail(f"no recording: {page.locator('#banner-text').inner_text()!r}")
        page.click("[data-tab=programs]", force=True)
        page.get_by_text("samples) at 100 %").wait_for(timeout=30_000)
        page.fill("#prog-name", "recorded path")
        page.click("#btn-prog-save", force=True)
        page.screenshot(path=str(artifacts_dir / "record-path-laptop.png"))
    with pendant.ready_as("path-check") as c:
        wait_for(
            lambda: any(p["name"] == "recorded path" for p in c.get("/programs").json()),
            timeout=30,
            what="the program saved",
        )
        prog = next(p for p in c.get("/programs").json() if p["name"] == "recorded path")
        step = prog["steps"][0]
        assert step["type"] == "path" and step["speed_percent"] == 100
        t, q = step["t"], np.asarray(step["joints"])
        assert (len(t) - 1) / t[-1] >= 25, (len(t), t[-1])  # the joint stream, >= 25 Hz
        assert np.abs(q[-1] - ended).max() <= 0.3  # it ends where the jog ended
        assert q[:, 0].max() - q[0, 0] >= 8 and q[:, 1].max() - q[0, 1] >= 6
        # replayed from elsewhere: the arm goes to the start, then along the path to its end
        c.post("/move", json={"joints": [-20, -10, 0, 0, 0]}).raise_for_status()
        wait_for(lambda: pendant.state()["mode"] == "idle", timeout=30, what="moved away")
        c.post(f"/programs/{prog['id']}/run", json={}).raise_for_status()
        seen = []

        def done():
            s = pendant.state()
            seen.append(s["joints"])
            return c.get("/program").json()["program"] is None

        wait_for(done, timeout=60, interval=0.05, what="the replay")
        assert c.get("/program").json()["last"]["result"] == "done"
        assert np.abs(np.asarray(pendant.state()["joints"]) - q[-1]).max() <= 0.3
