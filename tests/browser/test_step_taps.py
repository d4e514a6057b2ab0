"""A step tap the page takes moves the arm, or the page says why (issue 27 item 9).

Laptop size, as the issue's user: the arm just (re)connected, a jog tap refused (pose not
confirmed), Confirm, speed 20 %, Step mode 5 deg, five taps on "J1 Base plus" 300 ms apart; the
server's J1 must end exactly 25 deg further, in every one of SERIES series. Every other series
the page's main thread also stalls 400 ms out of every 700 ms (what the software-rendered 3D
view does to it on a loaded machine): the streamed states then reach the page late, and a
page that judged "the step is done" by an old frame sent the next step too early, had it
refused as busy and dropped it (the cause of the lost taps)."""

from __future__ import annotations

import os

import pytest

from tests.support.browser import Finger, open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(3000)]

SERIES = int(os.environ.get("ARMPENDANT_STEP_SERIES", "50"))
STEP, TAPS = 5, 5

STALLS = """() => { window.__stalls = setInterval(() => {
  const t = performance.now(); while (performance.now() - t < 400) {} }, 700); }"""


def test_every_step_tap_after_confirm_moves_the_arm(browser, pendant):
    with open_pendant_page(browser, pendant, "laptop") as page:
        ready(page, pendant)
        c = pendant.api(page.evaluate("window.__pendant.identity.id"))
        c.put("/speed", json={"percent": 20}).raise_for_status()
        page.click("[data-jogmode=step]")
        page.select_option("#step-size", str(STEP))
        page.evaluate(
            "window.__said = []; new MutationObserver(() => window.__said.push("
            "document.getElementById('banner-text').textContent)).observe("
            "document.getElementById('banner-text'), {childList: true, characterData: true,"
            " subtree: true})"
        )
        plus = page.get_by_role("button", name="J1 Base plus")
        finger = Finger(page, touch=False)
        moved = []
        for series in range(SERIES):
            if pendant.state()["joints"][0] > 90 - 2 * STEP * TAPS:
                c.post("/move", json={"joints": [-60, 0, 0, 0, 0]}).raise_for_status()
                wait_for(lambda: pendant.state()["mode"] == "idle", 60, what="back at -60")
            # the arm (re)connects: its pose needs a Confirm again
            c.post("/link/disconnect").raise_for_status()
            c.post("/link", json={"port": "sim"}).raise_for_status()
            wait_for(
                lambda: (
                    (s := pendant.state())["link"]["status"] == "connected" and not s["confirmed"]
                ),
                30,
                what="connected, pose not confirmed",
            )
            page.evaluate("window.__said = []")
            finger.down(plus)
            finger.up()
            page.wait_for_function(
                "window.__said.some((t) => t.includes('Confirm'))", timeout=30_000
            )  # refused, and said why
            page.locator("#btn-confirm").wait_for(state="visible")
            page.click("#btn-confirm")
            wait_for(lambda: pendant.state()["confirmed"], 30, what="pose confirmed")
            wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="idle")
            stalled = series % 2 == 1
            if stalled:
                page.evaluate(STALLS)
            page.evaluate("window.__said = []")
            j0 = pendant.state()["joints"][0]
            for _ in range(TAPS):
                finger.down(plus)
                finger.up()
                page.wait_for_timeout(300)
            page.wait_for_function("!window.__pendant.jogger.stepping", timeout=120_000)
            if stalled:
                page.evaluate("clearInterval(window.__stalls)")
            wait_for(lambda: pendant.state()["mode"] == "idle", 30, what="idle after the taps")
            d = round(pendant.state()["joints"][0] - j0, 2)
            said = page.evaluate("window.__said")
            moved.append(d)
            assert abs(d - STEP * TAPS) < 0.1, (
                f"series {series} ({'stalled' if stalled else 'free'} main thread): J1 moved "
                f"{d} deg for {TAPS} taps of {STEP}; the page said {said}"
            )
        print(f"{SERIES} series of {TAPS} taps of {STEP} deg: J1 moved {sorted(set(moved))}")
