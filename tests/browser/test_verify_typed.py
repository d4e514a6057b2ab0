"""The Check tab without a CSV made elsewhere (issue 27 item 5): a user at the arm types what
they measured at the arm's pose now and at a taught position; every row appears in a table
with its error (measured minus the server's FK), worst first and sortable; a CSV template of
the taught positions downloads, ready to fill in."""

from __future__ import annotations

import math

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = pytest.mark.browser

HERE = [10.0, 20.0, 30.0, 0.0, 20.0]
TAUGHT = [-25.0, 10.0, 40.0, 0.0, 10.0]


def _cells(page) -> list[list[str]]:
    return page.evaluate(
        "[...document.querySelectorAll('#verify-rows tbody tr')].map(tr =>"
        " [...tr.cells].map(td => td.textContent))"
    )


def test_type_measurements_and_see_every_row_with_its_error(browser, pendant):
    with pendant.ready_as("verify-setup") as c:
        c.post("/positions", json={"name": "bench", "joints": TAUGHT}).raise_for_status()
        c.post("/move", json={"joints": HERE}).raise_for_status()
        wait_for(lambda: pendant.state()["mode"] == "idle", 60, what="at the pose")
        fk_here = c.post("/fk", json={"joints": HERE}).json()["position"]
        fk_taught = c.post("/fk", json={"joints": TAUGHT}).json()["position"]
    here_off, taught_off = (1.0, -2.0, 0.5), (0.0, 0.0, 5.0)
    with open_pendant_page(browser, pendant, "laptop") as page:
        ready(page, pendant)
        page.click("[data-tab=verify]", force=True)
        page.wait_for_function(
            "[...document.getElementById('meas-pose').options].some(o =>"
            " o.textContent.includes('bench'))",
            timeout=30_000,
        )
        for pick, fk, off in (("now", fk_here, here_off), (None, fk_taught, taught_off)):
            if pick:
                page.select_option("#meas-pose", pick)
            else:
                page.select_option("#meas-pose", label='position "bench"')
            for axis, v, d in zip("xyz", fk, off, strict=True):
                page.fill(f"#meas-{axis}", f"{v + d:.3f}")
            page.click("#btn-meas-add")
        page.get_by_text("2 typed rows").wait_for(timeout=30_000)
        page.click("#btn-verify")
        page.locator("#verify-rows tbody tr").nth(1).wait_for(timeout=30_000)
        rows = _cells(page)
        assert len(rows) == 2, rows
        # worst first: the taught position's 5 mm, then the pose's 2.3 mm
        worst, other = rows
        assert "bench" in worst[1] and "arm's pose" in other[1], rows
        assert [float(v) for v in worst[8:12]] == pytest.approx([0.0, 0.0, 5.0, 5.0], abs=0.06)
        dist = math.dist(here_off, (0, 0, 0))
        assert [float(v) for v in other[8:12]] == pytest.approx([*here_off, dist], abs=0.06)
        for got, want in zip(other[5:8], fk_here, strict=True):  # the model's own TCP
            assert float(got) == pytest.approx(want, abs=0.06)
        # sorted by |Δ| the other way round on a tap of its column
        page.get_by_role("columnheader", name="|Δ| mm").click()
        assert [r[1] for r in _cells(page)] == [other[1], worst[1]]
        # the template: one row per taught position, x y z to fill in
        with page.expect_download() as dl:
            page.click("#btn-verify-template")
        text = dl.value.path().read_text()
        lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
        assert lines[0] == "j1,j2,j3,j4,j5,x,y,z"
        assert f"{','.join(f'{v:g}' for v in TAUGHT)},,," in lines[1:], lines
