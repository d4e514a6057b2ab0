"""Duplicate a step and a program (issue 12 item 10, part), by taps at phone size in real
headless chromium; the result is read from the server (``GET /programs``)."""

from __future__ import annotations

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


def _tap(locator) -> None:
    locator.evaluate("e => e.scrollIntoView({block: 'center'})")
    locator.tap(timeout=30000, force=True)  # force: the 3D view starves the stability check


def _program(pendant, name: str) -> dict | None:
    with pendant.api() as c:
        rows = c.get("/programs").json()
        rows = rows.get("programs", rows) if isinstance(rows, dict) else rows
        row = next((p for p in rows if p["name"] == name), None)
        return c.get(f"/programs/{row['id']}").json() if row else None


def test_duplicate_a_step_then_the_program(browser, pendant, artifacts_dir):
    with pendant.ready_as("test-helper") as c:  # made before the page opens: it lists them
        pos = c.post("/positions", json={"name": "copy-p", "joints": [15, 0, 0, 0, 0]})
        pos.raise_for_status()
        steps = [{"type": "move", "position_id": pos.json()["id"], "kind": "joint"},
                 {"type": "wait", "seconds": 0.5}]  # fmt: skip
        c.post("/programs", json={"name": "copy-me", "loops": 2, "steps": steps})
    with open_pendant_page(browser, pendant, "phone") as page:
        ready(page, pendant)
        _tap(page.get_by_role("tab", name="Programs"))
        page.wait_for_function(
            "[...document.querySelectorAll('#prog-select option')]"
            ".some(o => o.textContent === 'copy-me')",
            timeout=30000,
        )
        page.select_option("#prog-select", label="copy-me", force=True)
        _tap(page.get_by_role("button", name="Duplicate step 1"))
        page.wait_for_function(
            "document.querySelectorAll('#prog-steps li').length === 3", timeout=30000
        )
        _tap(page.locator("#btn-prog-save"))
        want = ["move", "move", "wait"]
        wait_for(
            lambda: [s["type"] for s in _program(pendant, "copy-me")["steps"]] == want,
            timeout=10,
            what="the step duplicated on the server",
        )
        saved = _program(pendant, "copy-me")
        assert saved["steps"][0] == saved["steps"][1]

        _tap(page.locator("#btn-prog-copy"))
        copy = wait_for(lambda: _program(pendant, "copy-me copy"), timeout=10, what="the copy")
        assert copy["loops"] == 2 and copy["steps"] == saved["steps"]
        assert copy["id"] != saved["id"]
        page.wait_for_function(
            "document.getElementById('prog-name').value === 'copy-me copy'", timeout=30000
        )
        page.screenshot(path=str(artifacts_dir / "program-copy.png"), timeout=120000)
