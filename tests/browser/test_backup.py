"""Backup and restore in the page (issue 12 item 10): the user downloads a backup (what
GET /export gives), restores a file whose names partly exist after a preview that says so,
keeping their own or replacing them, and downloads a program as a Python script."""

from __future__ import annotations

import json

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = pytest.mark.browser


def test_backup_restore_with_a_preview_and_script(browser, fresh_pendant, tmp_path):
    with fresh_pendant.ready_as("backup-setup") as c:
        mine = c.post("/positions", json={"name": "mine", "joints": [10, 0, 0, 0, 0]}).json()
        prog = c.post("/programs", json={"name": "loop", "steps": [
            {"type": "move", "position_id": mine["id"]}]}).json()  # fmt: skip
        exported = c.get("/export").json()
    with open_pendant_page(browser, fresh_pendant, "laptop") as page:
        ready(page, fresh_pendant)  # a restore writes: the page takes control, as a user would
        page.click("[data-tab=positions]", force=True)
        with page.expect_download(timeout=30_000) as dl:
            page.click("#btn-backup", force=True)
        backup = json.loads(dl.value.path().read_text())
        assert backup["positions"] == exported["positions"]
        assert backup["programs"] == exported["programs"]
        # a file with one name that exists here (another pose) and one new position
        other = dict(backup, positions=[
            {**backup["positions"][0], "joints": [-30, 0, 0, 0, 0]},
            {**backup["positions"][0], "name": "theirs", "joints": [20, 5, 0, 0, 0]},
        ], programs=[])  # fmt: skip
        f = tmp_path / "from-another-pendant.json"
        f.write_text(json.dumps(other))
        with page.expect_file_chooser(timeout=30_000) as chooser:  # as a finger does
            page.click("label[for=restore-file]", force=True)
        chooser.value.set_files(str(f))
        page.wait_for_selector("#restore-preview:not([hidden])", timeout=30_000)
        text = page.inner_text("#restore-text")
        assert "2 positions" in text and "1 position and 0 program names exist" in text, text
        page.click("#btn-restore-skip", force=True)
        page.wait_for_function(
            "document.getElementById('backup-msg').textContent.startsWith('restored')"
            " || document.getElementById('backup-msg').textContent.startsWith('Not')",
            timeout=30_000,
        )
        assert page.inner_text("#backup-msg").startswith("restored:"), page.inner_text(
            "#backup-msg"
        )
        with fresh_pendant.api("backup-check") as c:
            by_name = {p["name"]: p for p in c.get("/positions").json()}
        assert by_name["mine"]["joints"] == [10, 0, 0, 0, 0]  # kept: the user chose so
        assert by_name["theirs"]["joints"] == [20, 5, 0, 0, 0]
        page.get_by_text("theirs").first.wait_for(timeout=30_000)  # the list shows it
        # the same file again, replacing: "mine" takes the file's pose
        page.set_input_files("#restore-file", str(f))
        page.wait_for_selector("#btn-restore-replace:not([hidden])", timeout=30_000)
        page.click("#btn-restore-replace", force=True)
        wait_for(
            lambda: (
                fresh_pendant.api("backup-check").get("/positions").json()[0]["joints"][0] == -30
            ),
            30,
            what="the replaced pose",
        )
        # a program as a stand-alone Python script
        page.click("[data-tab=programs]", force=True)
        page.select_option("#prog-select", str(prog["id"]))
        with page.expect_download(timeout=30_000) as dl:
            page.click("#btn-prog-script", force=True)
        assert dl.value.suggested_filename.endswith(".py")
        code = dl.value.path().read_text()
        compile(code, dl.value.suggested_filename, "exec")
        assert "arm.move_joints([-30" in code  # the position as it is now, copied in
