"""Record a hand-jogged path (issue 15 item 3, issue 27 items 3 and 4) in chromium: with a
saved, unrelated program open, the user taps "Record path", holds J1 + then J2 +, taps Stop.
The recording is its own thing: the open program is not changed, "New" does not lose it; the
user saves it as a new named program (the arm's joint stream, at least 25 samples a second,
saved on the server). Played back from elsewhere it ends where the jog ended, through the
recorded poses, and at "100 %" it takes the recorded time (within 5 %, server stamps) with
the speed override at 50 %. Leaving a program with unsaved changes asks first."""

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


def _frames(page) -> list:
    return page.evaluate("window.__frames")


def test_record_a_jogged_path_and_replay_it(browser, pendant, artifacts_dir):
    with pendant.ready_as("path-setup") as c:
        c.put("/speed", json={"percent": 50}).raise_for_status()
        other = c.post(
            "/programs", json={"name": "unrelated", "steps": [{"type": "wait", "seconds": 1}]}
        ).json()
    with open_pendant_page(browser, pendant, "laptop") as page:
        ready(page, pendant)
        page.click("[data-tab=programs]", force=True)
        page.wait_for_function(
            "[...document.getElementById('prog-select').options].some(o => o.value =="
            f" '{other['id']}')",
            timeout=30_000,
        )
        page.select_option("#prog-select", str(other["id"]))
        page.click("[data-tab=jog]", force=True)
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
            page.locator("#recording").wait_for(state="visible", timeout=30_000)
        except PlaywrightTimeout:
            pytest.fail(f"no recording: {page.locator('#banner-text').inner_text()!r}")
        assert "100 %" in page.inner_text("#recording-text")
        # the open program is untouched, here and on the server; "New" keeps the recording
        page.click("[data-tab=programs]", force=True)
        assert page.locator("#prog-steps li").count() == 1
        page.click("#btn-prog-new", force=True)
        assert page.locator("dialog.page-dialog").count() == 0  # nothing unsaved: no question
        page.click("[data-tab=jog]", force=True)
        page.locator("#recording").wait_for(state="visible", timeout=30_000)
        page.click("#btn-rec-new", force=True)
        dlg = page.locator("dialog.page-dialog")
        dlg.get_by_label("Program name").fill("recorded path")
        dlg.get_by_role("button", name="Save").click()
        dlg.wait_for(state="detached", timeout=30_000)
        page.locator("#recording").wait_for(state="hidden", timeout=30_000)
        page.screenshot(path=str(artifacts_dir / "record-path-laptop.png"))

        # leaving a program with unsaved changes asks first: Cancel stays, Discard leaves
        page.click("[data-tab=programs]", force=True)
        page.select_option("#prog-select", str(other["id"]))
        page.click("#btn-add-wait", force=True)
        page.click("#btn-prog-new", force=True)
        dlg.get_by_text("not saved").wait_for(timeout=30_000)
        dlg.get_by_role("button", name="Cancel").click()
        assert page.locator("#prog-steps li").count() == 2
        page.click("#btn-prog-new", force=True)
        dlg.get_by_role("button", name="Discard changes").click()
        dlg.wait_for(state="detached", timeout=30_000)
        assert page.input_value("#prog-select") == ""

        with pendant.api("path-check") as c:
            progs = {p["name"]: p for p in c.get("/programs").json()}
        assert progs["unrelated"]["steps"] == [{"type": "wait", "seconds": 1}]
        prog = progs["recorded path"]
        step = prog["steps"][0]
        assert len(prog["steps"]) == 1 and step["type"] == "path", prog
        assert step["speed_percent"] == 100
        t, q = step["t"], np.asarray(step["joints"])
        assert (len(t) - 1) / t[-1] >= 25, (len(t), t[-1])  # the joint stream, >= 25 Hz
        assert np.abs(q[-1] - ended).max() <= 0.3  # it ends where the jog ended
        assert q[:, 0].max() - q[0, 0] >= 8 and q[:, 1].max() - q[0, 1] >= 6

        # replayed from its start at 100 % with the override at 50 %: the recorded time
        with pendant.ready_as(page.evaluate("window.__pendant.identity.id")) as c:
            assert pendant.state()["speed_percent"] == 50
            c.post("/move", json={"joints": list(q[0])}).raise_for_status()
            wait_for(lambda: pendant.state()["mode"] == "idle", timeout=30, what="at the start")
            page.evaluate(
                "window.__frames = []; window.__pendant.link.addEventListener('state',"
                " (e) => window.__frames.push([e.detail.time, e.detail.mode]))"
            )
            r = c.post("/path", json={"t": t, "joints": q.tolist(), "speed_percent": 100})
            r.raise_for_status()
            try:
                wait_for(
                    lambda: (
                        any(m == "moving" for _, m in _frames(page))
                        and _frames(page)[-1][1] == "idle"
                    ),
                    timeout=60,
                    what="the replay",
                )
            except AssertionError:
                modes = sorted({m for _, m in _frames(page)})
                pytest.fail(f"replay: {r.json()}, modes seen {modes}, {pendant.state()}")
        frames = _frames(page)
        start = next(i for i, (_, m) in enumerate(frames) if m == "moving")
        end = next(i for i in range(start, len(frames)) if frames[i][1] != "moving")
        took = frames[end][0] - frames[start][0]
        print(f"recorded {t[-1]:.2f} s, replayed at 100 % in {took:.2f} s (override 50 %)")
        assert r.json()["speed_percent"] == 100
        assert abs(took - t[-1]) <= 0.05 * t[-1], (took, t[-1])
        assert np.abs(np.asarray(pendant.state()["joints"]) - q[-1]).max() <= 0.3
