"""The "Measure the twin" page on a phone-sized browser, end to end: calibrate the camera from
board photos, take control, the arm visits the poses (the server moves it), a rendered photo
per pose fills the table, fit, one confirmed tap applies the trims: checked on the server."""

from __future__ import annotations

import numpy as np
import pytest

from tests.camera import flow
from tests.camera.test_intrinsics import GOOD_TILTS, board_photos
from tests.support.browser import HIDE_3D_VIEW, VIEWPORTS, serve
from tests.support.server import wait_for

pytestmark = pytest.mark.browser
N = 8


def wait_text(page, element: str, test: str, timeout: float = 60_000) -> None:
    """Wait until the element's text passes ``test`` (a JS string method call)."""
    page.wait_for_function(f"document.getElementById('{element}').textContent.{test}",
                           timeout=timeout)  # fmt: skip


def file(name: str, data: bytes) -> dict:
    return {"name": name, "mimeType": "image/jpeg", "buffer": data}


def test_the_page_measures_the_twin_and_applies_the_trims(browser, tmp_path):
    boards = [file(f"board{k}.jpg", d) for k, d in enumerate(board_photos(GOOD_TILTS))]
    with serve(tmp_path) as pendant:
        ctx = browser.new_context(**VIEWPORTS["phone"])
        ctx.add_init_script(HIDE_3D_VIEW)
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(pendant.url + "/")
        assert page.locator("#link-measure").get_attribute("href") == "measure.html"
        page.goto(pendant.url + "/measure.html")

        page.set_input_files("#board-photos", boards)
        page.click("#btn-calibrate")
        wait_text(page, "camera-msg", "includes('camera calibrated from 12 photos')", 120_000)
        page.click("#btn-control")
        wait_text(page, "pose-msg", "startsWith('you have control')")
        page.fill("#pose-count", str(N))
        page.click("#btn-start")
        wait_text(page, "pose-msg", f"startsWith('{N} poses planned')")
        with pendant.api("reader") as c:
            poses = c.get("/camera").json()["session"]["poses"]
        assert len(poses) == N
        for k, q in enumerate(poses):
            page.click("#btn-go")

            def at_pose(q=q) -> bool:
                s = pendant.state()
                return s["mode"] == "idle" and np.allclose(s["joints"], q, atol=0.2)

            wait_for(at_pose, 60, what=f"the arm at pose {k + 1}")
            page.set_input_files("#pose-photo", file(f"pose{k}.jpg", flow.pose_photo(q, k)))
            wait_text(page, "pose-msg", f"startsWith('pose {k + 1} measured')")
            assert page.locator("#table-rows tr").count() == k + 1
        with pendant.api("reader") as c:
            assert c.get("/camera").json()["session"]["done"] == list(range(N))
        assert "RMS" in page.text_content("#table-summary")

        page.click("#btn-fit")
        wait_text(page, "fit-summary", "includes('leave-one-out')")
        assert page.locator("#fit-rows tr").count() == 5
        with pendant.api("reader") as c:
            before = c.get("/bringup").json()["trims_us"]
        page.click("#btn-apply")
        page.click("#btn-apply-confirm")
        wait_text(page, "fit-msg", "startsWith('trims written')")
        with pendant.api("reader") as c:
            trims = c.get("/bringup").json()["trims_us"]
        print(f"trims before {before}, after {trims}, expected about {flow.expected_trims()}")
        assert trims != before
        assert np.all(np.abs(np.array(trims[:5]) - flow.expected_trims()) <= 9)  # 0.8 deg
        ctx.close()
        assert not errors, errors
