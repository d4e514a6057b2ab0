"""Undo a delete (issue 12 item 10, part): deleting a position or a program shows a toast with
Undo, and Undo puts it back (the server's lists, read with ``GET``): same name, joints,
gripper and place in the list for a position; same loops and steps for a program. Driven by
taps at phone size in real headless chromium."""

from __future__ import annotations

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


def _rows(pendant, what: str) -> list[dict]:
    with pendant.api() as c:
        rows = c.get(f"/{what}").json()
    return rows.get(what, rows) if isinstance(rows, dict) else rows


def _tap(page, locator) -> None:
    locator.evaluate("e => e.scrollIntoView({block: 'center'})")
    locator.tap(timeout=30000, force=True)  # force: the 3D view starves the stability check


def test_undo_brings_back_a_deleted_position_and_program(browser, pendant, artifacts_dir):
    with pendant.ready_as("test-helper") as c:  # made before the page opens: it lists them
        for name, j1 in (("undo-a", 10.0), ("undo-b", 20.0), ("undo-c", 30.0)):
            r = c.post("/positions", json={"name": name, "joints": [j1, 5, 10, 0, -5],
                                            "gripper": 33.0})  # fmt: skip
            r.raise_for_status()
        b_id = next(p["id"] for p in _rows(pendant, "positions") if p["name"] == "undo-b")
        steps = [{"type": "move", "position_id": b_id, "kind": "joint"},
                 {"type": "wait", "seconds": 1.5}]  # fmt: skip
        prog = c.post("/programs", json={"name": "undo-prog", "loops": 3, "steps": steps})
        prog.raise_for_status()
    with open_pendant_page(browser, pendant, "phone") as page:
        ready(page, pendant)
        page.on("dialog", lambda d: d.accept())
        names = [p["name"] for p in _rows(pendant, "positions")]
        before = next(p for p in _rows(pendant, "positions") if p["name"] == "undo-b")

        # -- a program: delete it, then Undo
        _tap(page, page.get_by_role("tab", name="Programs"))
        page.wait_for_function(
            "[...document.querySelectorAll('#prog-select option')]"
            ".some(o => o.textContent === 'undo-prog')",
            timeout=30000,
        )
        page.select_option("#prog-select", label="undo-prog", force=True)
        page.wait_for_function(
            "document.getElementById('prog-name').value === 'undo-prog'", timeout=30000
        )
        _tap(page, page.locator("#btn-prog-delete"))
        wait_for(
            lambda: all(p["name"] != "undo-prog" for p in _rows(pendant, "programs")),
            timeout=10,
            what="program deleted",
        )
        page.locator("#undo-toast", has_text="undo-prog").wait_for(timeout=30000)
        _tap(page, page.locator("#btn-undo"))
        back = wait_for(
            lambda: next((p for p in _rows(pendant, "programs") if p["name"] == "undo-prog"), None),
            timeout=10,
            what="program restored",
        )
        with pendant.api() as c:
            full = c.get(f"/programs/{back['id']}").json()
        assert full["loops"] == 3
        assert [s["type"] for s in full["steps"]] == ["move", "wait"]
        assert full["steps"][0]["position_id"] == b_id and full["steps"][1]["seconds"] == 1.5

        # -- a position (undo-b is in the program, so it cannot go): delete undo-a, then Undo
        for gone in ("undo-a",):
            _tap(page, page.get_by_role("tab", name="Positions"))
            _tap(page, page.get_by_role("button", name=f"Delete {gone}"))
            wait_for(
                lambda g=gone: all(p["name"] != g for p in _rows(pendant, "positions")),
                timeout=10,
                what=f"{gone} deleted",
            )
            page.locator("#undo-toast", has_text=gone).wait_for(timeout=30000)
            page.screenshot(path=str(artifacts_dir / "undo-delete-toast.png"), timeout=120000)
            _tap(page, page.locator("#btn-undo"))
            wait_for(
                lambda: [p["name"] for p in _rows(pendant, "positions")] == names,
                timeout=10,
                what="position restored in its place",
            )
        restored = next(p for p in _rows(pendant, "positions") if p["name"] == "undo-a")
        assert restored["joints"] == pytest.approx([10.0, 5, 10, 0, -5], abs=1e-6)
        assert restored["gripper"] == pytest.approx(33.0)
        assert next(p for p in _rows(pendant, "positions") if p["name"] == "undo-b") == before
        page.locator("#undo-toast").wait_for(state="hidden", timeout=5000)


def test_set_a_positions_gripper_angle(browser, pendant, artifacts_dir):
    """Issue 12 item 10 (part): a position's gripper angle, typed in; a wrong one is refused
    in words and the position keeps its angle."""
    with pendant.ready_as("test-helper") as c:
        c.post("/positions", json={"name": "grip-me", "joints": [0] * 5, "gripper": 30.0})
    answers = iter(["62.5", "200"])
    with open_pendant_page(browser, pendant, "phone") as page:
        ready(page, pendant)
        page.on("dialog", lambda d: d.accept(next(answers)))
        _tap(page, page.get_by_role("tab", name="Positions"))
        grip = page.get_by_role("button", name="Gripper angle of grip-me")

        def angle():
            return next(p for p in _rows(pendant, "positions") if p["name"] == "grip-me")["gripper"]

        _tap(page, grip)
        wait_for(lambda: angle() == pytest.approx(62.5), timeout=10, what="gripper 62.5")
        _tap(page, grip)
        page.locator("#banner", has_text="gripper").wait_for(timeout=30000)
        assert angle() == pytest.approx(62.5)
        page.screenshot(path=str(artifacts_dir / "position-gripper.png"), timeout=120000)
