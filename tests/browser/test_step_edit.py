"""Editing a program as a person does (issue 12 item 10, issue 27 item 7): change a step's
values in the page's own dialog (a wait's seconds; a move's position, kind chosen from a list
and speed; a gripper step), a bad value refused in the dialog in words, insert a step after any
step, and set the gripper to a typed angle; what is saved (and the gripper) is checked on the
server. No native prompt() opens (one would fail the test)."""

from __future__ import annotations

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = pytest.mark.browser


def test_edit_and_insert_steps_then_save(browser, fresh_pendant):
    with fresh_pendant.ready_as("edit-setup") as c:
        a = c.post("/positions", json={"name": "A", "joints": [10, 0, 0, 0, 0]}).json()["id"]
        b = c.post("/positions", json={"name": "B", "joints": [20, 0, 0, 0, 0]}).json()["id"]
        steps = [
            {"type": "wait", "seconds": 0.5},
            {"type": "move", "position_id": a, "kind": "joint"},
            {"type": "gripper", "action": "open"},
        ]
        pid = c.post("/programs", json={"name": "edit me", "steps": steps}).json()["id"]
    with open_pendant_page(browser, fresh_pendant, "laptop") as page:
        ready(page, fresh_pendant)
        prompts: list[str] = []
        page.on("dialog", lambda d: (prompts.append(d.message), d.dismiss()))
        page.click("[data-tab=programs]", force=True)
        page.wait_for_function(
            f"[...document.getElementById('prog-select').options].some(o => o.value == '{pid}')",
            timeout=30_000,
        )
        page.select_option("#prog-select", str(pid))
        dlg = page.locator("dialog.page-dialog")

        def edit(n: int, fill: dict, select: dict | None = None, ok: bool = True) -> None:
            page.click(f"[title='Edit step {n}']", force=True)
            dlg.wait_for(state="visible", timeout=30_000)
            for label, value in (select or {}).items():
                dlg.get_by_label(label, exact=True).select_option(value)
            for label, value in fill.items():
                dlg.get_by_label(label, exact=True).fill(value)
            dlg.get_by_role("button", name="OK").click()
            if ok:
                dlg.wait_for(state="detached", timeout=30_000)

        edit(1, {"Wait, seconds": "2"})  # the wait: 0.5 -> 2 s
        # the move: to B instead of A, a straight line, at 40 %
        edit(2, {"Speed %": "40"}, {"Position": str(b), "Move kind": "linear"})
        edit(3, {"Angle (degrees)": "30"}, {"Gripper": "angle"})  # open -> 30 deg
        edit(1, {"Wait, seconds": "5000"}, ok=False)  # refused in words, in the dialog
        dlg.get_by_text("from 0 to 3600").wait_for(timeout=30_000)
        dlg.get_by_role("button", name="Cancel").click()  # nothing changed
        dlg.wait_for(state="detached", timeout=30_000)
        page.click("[title='Insert after step 1']", force=True)
        page.get_by_text("new steps go here, after step 1").wait_for(timeout=30_000)
        page.click("#btn-add-wait", force=True)  # lands as step 2
        page.click("#btn-insert-start", force=True)
        page.get_by_text("new steps go here, at the start").wait_for(timeout=30_000)
        page.click("#btn-add-open", force=True)  # lands as step 1
        page.click("#btn-prog-save", force=True)
        expected = [
            {"type": "gripper", "action": "open"},
            {"type": "wait", "seconds": 2},
            {"type": "wait", "seconds": 0.5},
            {"type": "move", "position_id": b, "kind": "linear", "speed_percent": 40},
            {"type": "gripper", "angle": 30},
        ]
        with fresh_pendant.api("edit-check") as c:
            wait_for(
                lambda: c.get(f"/programs/{pid}").json()["steps"] == expected,
                30,
                what="the edited program saved",
            )
        assert not prompts, f"native dialogs opened: {prompts}"
        # the gripper to a typed angle, from the Jog tab
        page.click("[data-tab=jog]", force=True)
        page.locator("#btn-grip-set").wait_for(state="visible", timeout=30_000)
        page.fill("#grip-angle", "25")
        page.click("#btn-grip-set", force=True)
        try:
            wait_for(lambda: fresh_pendant.state()["target_gripper"] == 25, 30, what="gripper 25")
        except AssertionError:
            pytest.fail(
                f"gripper not set: {page.inner_text('#banner-text')!r}, "
                f"{fresh_pendant.state()['target_gripper']}"
            )
