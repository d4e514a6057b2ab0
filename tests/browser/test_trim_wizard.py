"""The bring-up wizard in the page (issue 13 item 2), driven as a finger drives it on a phone:
servo horns mounted off centre on the simulated arm (a real pty, the arm in a process of its
own as a real arm is its own device: tests/support/sim_process.py), the user goes to the
reference pose, holds +10 / -10 (it repeats), taps +1 / -1 until the real joint matches the
model, steps back from a stop and captures the limit, captures the gripper's open angle.
Every check reads the arm (the simulated board's real joint angles, its EEPROM trims and
limits) or the server, never the page's own buttons.

``ARMPENDANT_DOC_SHOTS=1`` also writes the wizard's screenshots to docs/img/ (bring-up.md)."""

from __future__ import annotations

import json
import os
import re
import shutil
import time

import pytest

from tests.support.bringup import real_error, settled
from tests.support.browser import REPO, element_png, open_pendant_page, ready, serve
from tests.support.server import wait_for
from tests.support.sim_process import SimProcess

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]

MOUNTING = [3.5, 0.0, 0.0, 0.0, 0.0, 0.0]  # the base servo's horn is 3.5 deg off
DOC_IMG = REPO / "docs" / "img"


def _page_ms(name: str) -> float:
    """A timing constant of the page's hold-to-repeat (static/setup.js), in seconds."""
    m = re.search(rf"const {name} = (\d+);", (REPO / "static" / "setup.js").read_text())
    assert m, f"{name} not in static/setup.js"
    return int(m.group(1)) / 1000


REPEAT_AFTER_S, REPEAT_EVERY_S = _page_ms("REPEAT_AFTER_MS"), _page_ms("REPEAT_EVERY_MS")


class Finger:
    """Touches at an element's centre through the DevTools protocol (a real touch)."""

    def __init__(self, page) -> None:
        self.page = page
        self.cdp = page.context.new_cdp_session(page)

    def _centre(self, selector: str) -> list[dict]:
        loc = self.page.locator(selector)
        loc.evaluate("e => e.scrollIntoView({block: 'center'})")
        box = loc.bounding_box()
        assert box is not None, selector
        return [{"x": box["x"] + box["width"] / 2, "y": box["y"] + box["height"] / 2, "id": 1}]

    def down(self, selector: str) -> None:
        pts = self._centre(selector)
        self.cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": pts})

    def up(self) -> None:
        self.cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})

    def tap(self, selector: str) -> float:
        """Touch and lift; gives the longest the page can have seen the finger down: from
        before the touch was sent to the lift's acknowledgement (a loaded machine can make
        this test's finger slower than a person's)."""
        pts = self._centre(selector)
        start = time.monotonic()
        self.cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": pts})
        self.up()
        return time.monotonic() - start


def _shot(page, artifacts_dir, name: str, selector: str | None = None, doc: bool = True) -> None:
    path = artifacts_dir / name
    if selector:
        element_png(page, selector, path)
    else:
        page.screenshot(path=str(path), timeout=120000)
    if doc and os.environ.get("ARMPENDANT_DOC_SHOTS"):
        DOC_IMG.mkdir(exist_ok=True)
        shutil.copy(path, DOC_IMG / name)


def test_trim_the_base_servo_then_capture_a_limit_and_the_gripper_by_touch(
    browser, tmp_path, artifacts_dir
):
    sim = SimProcess(115200, MOUNTING)
    try:
        with (
            serve(tmp_path, serial=sim.link_path) as pendant,
            open_pendant_page(browser, pendant, "phone") as page,
        ):
            ready(page, pendant)
            finger = Finger(page)
            finger.tap('[data-tab="setup"]')
            page.locator("#setup-channel option").first.wait_for(state="attached")
            page.select_option("#setup-channel", "1")
            finger.tap("#btn-trim-begin")
            wait_for(
                lambda: (pendant.state().get("bringup") or {}).get("channel") == 1,
                30,
                what="the wizard on servo 1 (the ghost shown)",
            )
            wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="at the reference")
            wait_for(lambda: sim.arm.current[0] == 0, 30, what="the arm at the reference")
            assert real_error(sim, 1) == pytest.approx(3.5, abs=0.1)  # off by the horn
            page.evaluate("document.querySelector('.layout').scrollTo(0, 0)")
            _shot(page, artifacts_dir, "bringup-trim-phone.png", doc=False)
            tabs = page.locator(".tabs").bounding_box()
            setup_tab = page.locator('[data-tab="setup"]').bounding_box()
            assert (
                tabs
                and setup_tab
                and setup_tab["x"] + setup_tab["width"] <= tabs["x"] + tabs["width"] + 0.5
            ), "the Setup tab runs off the phone's screen"

            # hold -10 (the joint is too far up): it repeats, several nudges in one press
            finger.down('[data-trim="-10"]')
            try:
                wait_for(lambda: sim.arm.trims[0] <= -30, 20, what="the held nudge repeating")
            finally:
                finger.up()
            at_up = sim.arm.trims[0]
            # released: the nudge under way (if any) lands, then the repeat has stopped
            page.wait_for_function("document.getElementById('tab-setup').dataset.busy === '0'")
            assert at_up - 10 <= sim.arm.trims[0] <= at_up
            assert sim.arm.trims[0] % 10 == 0  # 10 us steps only
            wait_for(lambda: settled(sim, 1), 30, what="the trim eased in")
            # then single taps of 1 us, the way the gap points, until it matches
            slow_taps: list[float] = []
            for _ in range(40):
                err = real_error(sim, 1)
                if abs(err) <= 0.05:
                    break
                before = sim.arm.trims[0]
                held = finger.tap('[data-trim="-1"]' if err > 0 else '[data-trim="1"]')
                wait_for(lambda b=before: sim.arm.trims[0] != b, 30, what="a 1 us tap arriving")
                wait_for(lambda: settled(sim, 1), 30, what="the trim eased in")
                page.wait_for_function("document.getElementById('tab-setup').dataset.busy === '0'")
                nudges = abs(sim.arm.trims[0] - before)
                if held < REPEAT_AFTER_S:
                    assert nudges == 1, f"a {held:.3f} s tap nudged {nudges} us"  # one tap, 1 us
                else:  # the finger was slow: the page saw a hold, and repeated it as a hold does
                    most = 2 + int((held - REPEAT_AFTER_S) / REPEAT_EVERY_S)
                    assert 1 <= nudges <= most, f"a {held:.3f} s hold nudged {nudges} us"
                    slow_taps.append(held)
            assert abs(real_error(sim, 1)) <= 0.05  # the real joint is where the model is
            page.wait_for_function(
                f"document.getElementById('trim-out').textContent === '{sim.arm.trims[0]} µs'"
            )
            _shot(page, artifacts_dir, "bringup-trim-panel.png", "#tab-setup")
            finger.tap("#btn-trim-done")
            wait_for(lambda: pendant.state()["bringup"] is None, 30, what="the ghost gone")

            # the travel limit: at the stop (42 deg here), step back 2 deg, capture
            with pendant.api(page.evaluate("window.__pendant.identity.id")) as api:
                api.post("/move", json={"joints": [42, 0, 0, 0, 0]}).raise_for_status()
                wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="at the stop")
                page.select_option("#limit-joint", "1")
                held = finger.tap('[data-back="-1"]')
                wait_for(lambda: sim.arm.current[0] <= 40, 20, what="stepped back 2 deg")
                page.wait_for_function("document.getElementById('tab-setup').dataset.busy === '0'")
                wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="at rest")
                stop = sim.arm.current[0]
                if held < REPEAT_AFTER_S:
                    assert stop == 40, f"a {held:.3f} s tap stepped back to {stop}"
                else:  # a slow finger: a hold, repeated as a hold does
                    most = 2 + int((held - REPEAT_AFTER_S) / REPEAT_EVERY_S)
                    assert stop in range(42 - 2 * most, 41, 2), f"a {held:.3f} s hold: {stop}"
                    slow_taps.append(held)
                finger.tap("#btn-limit-max")
                wait_for(lambda: sim.arm.limits[0] == (-90, stop), 30, what="the arm's $L")
                assert pendant.state()["joints"][0] == pytest.approx(stop, abs=0.05)
                # the gripper: opened as far as it goes (75 here), capture
                api.post("/gripper", json={"angle": 75}).raise_for_status()
                wait_for(lambda: pendant.state()["gripper"] == 75, 30, what="gripper at 75")
                finger.tap("#btn-grip-cap-open")
                wait_for(
                    lambda: api.get("/bringup").json()["gripper"]["open"] == 75,
                    30,
                    what="the open angle captured",
                )
                state = api.get("/bringup").json()
            assert state["limits"][0] == [-90, stop] and state["captured"][0]
            page.wait_for_function(
                "document.getElementById('setup-msg').textContent.includes('Gripper open')"
            )
            _shot(page, artifacts_dir, "bringup-limits-panel.png", "#tab-setup")
            overlay = json.loads((tmp_path / "data" / "robot_overlay.json").read_text())
            assert overlay["trims_us"] == sim.arm.trims  # beside the data and in the EEPROM
            assert overlay["limits"][0] == [-90, stop] and overlay["gripper"]["open"] == 75
        if slow_taps:
            print(f"taps the page saw as holds (this finger slow): {slow_taps}")
    finally:
        sim.stop()
