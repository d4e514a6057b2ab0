"""The page's live camera (a secure context: this machine's loopback): a frame from the
browser's camera goes through the same upload as a chosen photo, and the server's refusal
reaches the page. Chromium's fake camera gives the 1280x720 asked for, showing its test
pattern, not the targets: the server answers that no markers are in it, nothing recorded."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import intrinsics
from tests.camera import scenes
from tests.camera.test_measure_page import wait_text
from tests.conftest import require_tool
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS, VIEWPORTS
from tests.support.server import start_server, wait_for

pytestmark = pytest.mark.browser
FAKE_CAMERA = ["--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream"]


def test_a_live_frame_is_uploaded_as_the_pose_photo(tmp_path):
    require_tool(CHROMIUM)
    from playwright.sync_api import sync_playwright

    (tmp_path / "data").mkdir()  # the camera calibrated before (the page's flow calibrates
    intrinsics.save(tmp_path / "data" / "camera.json", scenes.TRUE_CAMERA)  # in its own test)
    srv = start_server(tmp_path)
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                  args=[*CHROMIUM_ARGS, *FAKE_CAMERA])  # fmt: skip
            ctx = b.new_context(**VIEWPORTS["phone"], permissions=["camera"])
            page = ctx.new_page()
            page.goto(srv.url + "/measure.html")
            page.click("#btn-control")
            wait_text(page, "pose-msg", "startsWith('you have control')")
            wait_text(page, "camera-msg", "startsWith('camera calibrated: 1280x720')")
            page.fill("#pose-count", "4")
            page.click("#btn-start")
            wait_text(page, "pose-msg", "startsWith('4 poses planned')")
            q = srv.client("reader").get("/camera").json()["session"]["poses"][0]
            page.click("#btn-go")

            def at_pose() -> bool:
                s = srv.state()
                return s["mode"] == "idle" and np.allclose(s["joints"], q, atol=0.2)

            wait_for(at_pose, 60, what="the arm at pose 1")
            assert page.is_visible("#btn-live")
            page.click("#btn-live")
            page.wait_for_function("document.getElementById('live-video').videoWidth > 0")
            page.click("#btn-capture")
            wait_text(page, "pose-msg", "startsWith('no markers in the photo: photograph')")
            assert srv.client("reader").get("/camera").json()["session"]["done"] == []
            b.close()
    finally:
        srv.stop()
    srv.assert_no_tracebacks()
