"""Programs tab, "repeat until stopped" (loops 0), in real headless chromium at the phone
viewport against a real ``armpendant serve``: the program keeps looping past loop 2, shows
"loop N of ∞", is loaded back with the box ticked, and ends on Stop."""

from __future__ import annotations

import re

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


def _text(page, selector: str) -> str:
    return page.locator(selector).inner_text()


def _wait_text(page, selector: str, part: str, timeout_ms: int = 30_000) -> None:
    page.wait_for_function(
        "([sel, part]) => document.querySelector(sel).textContent.includes(part)",
        arg=[selector, part],
        timeout=timeout_ms,
        polling=100,
    )


def test_repeat_until_stopped_loops_until_stop(browser, pendant, artifacts_dir):
    j = pendant.state()["joints"]
    near = [j[0] + (8 if j[0] < 60 else -8), *j[1:]]
    with pendant.api() as api:  # before the page opens, so its lists show them
        for name, joints in (("loop-a", j), ("loop-b", near)):
            api.post("/positions", json={"name": name, "joints": joints}).raise_for_status()
    with open_pendant_page(browser, pendant, "phone") as page:
        ready(page, pendant)
        me = page.evaluate("window.__pendant.identity.id")

        page.get_by_role("tab", name="Programs").click()
        page.locator("#btn-prog-new").click()
        assert not page.locator("#prog-forever").is_checked()
        assert page.locator("#prog-loops").is_enabled()
        page.fill("#prog-name", "forever")
        for name in ("loop-a", "loop-b"):
            page.select_option("#step-pos", label=name)
            page.click("#btn-add-move")
        page.get_by_text("Repeat until stopped").click()  # the label is the finger target
        assert page.locator("#prog-forever").is_checked()
        assert page.locator("#prog-loops").is_disabled()
        page.click("#btn-play")

        # it runs as loops 0 and keeps going past the second loop
        wait_for(lambda: (pendant.state()["program"] or {}).get("loops") == 0, timeout=30,
                 what="program running with loops 0")  # fmt: skip
        page.wait_for_function(  # "loop N of ∞" (a loop is a second or two: N may be past 1)
            "() => /loop \\d+ of ∞/.test(document.getElementById('prog-text').textContent)",
            timeout=30_000,
            polling=100,
        )
        page.evaluate("document.querySelector('.progress').scrollIntoView({block: 'center'})")
        progress, estop = (page.locator(s).bounding_box() for s in (".progress", ".estop-bar"))
        assert progress["y"] + progress["height"] <= estop["y"], "progress under the E-stop bar"
        page.screenshot(path=str(artifacts_dir / "pendant-phone-programs.png"))
        wait_for(lambda: (pendant.state()["program"] or {}).get("loop", 0) >= 3, timeout=60,
                 what="loop 3 of a program that repeats until stopped")  # fmt: skip
        page.wait_for_function(  # the page's counter passes 2 as well
            "() => { const m = /loop (\\d+) of ∞/.exec("
            "document.getElementById('prog-text').textContent); return m && +m[1] >= 3; }",
            timeout=30_000,
            polling=100,
        )
        # the bar shows how far through the current loop it is (not full after loop 1)
        text, width = page.evaluate(
            "[document.getElementById('prog-text').textContent,"
            " parseFloat(document.getElementById('prog-bar').style.width)]"
        )
        step, steps = (int(v) for v in re.search(r"step (\d+)/(\d+)", text).groups())
        assert width == pytest.approx(100 * step / steps), text

        # saved as loops 0, and loaded back as "repeat until stopped"
        with pendant.api(me) as api:
            saved = [p for p in api.get("/programs").json() if p["name"] == "forever"]
        assert [p["loops"] for p in saved] == [0]
        page.select_option("#prog-select", "")
        assert not page.locator("#prog-forever").is_checked()
        page.select_option("#prog-select", label="forever")
        assert page.locator("#prog-forever").is_checked()
        assert page.locator("#prog-loops").is_disabled()

        # Stop ends it: no program, the arm idle, the page says stopped
        page.click("#btn-prog-stop")
        wait_for(lambda: pendant.state()["program"] is None, timeout=30, what="program ended")
        wait_for(lambda: pendant.state()["mode"] == "idle", timeout=30, what="arm idle")
        with pendant.api(me) as api:
            last = api.get("/program").json()["last"]
        assert last["result"] == "stopped" and last["loops"] == 0 and last["loop"] >= 3
        _wait_text(page, "#prog-text", "stopped")
        # a stopped run is not shown as complete: the bar keeps its place, in the warning colour
        # (the class arrives with the program_done event, after the state frame that ended it)
        page.wait_for_function(
            "document.getElementById('prog-bar').classList.contains('ended-early')",
            timeout=30_000,
            polling=100,
        )
        # (its width is wherever the run got to: full only if it stopped on the last step)
