"""The "Check" tab (issue 15 item 4): a user uploads the paper's Table 2 measurements and sees
Fig. 8 and every row's deviation drawn from what the server computed."""

from __future__ import annotations

import csv

import pytest

from tests.conftest import REPO
from tests.support.browser import open_pendant_page

pytestmark = pytest.mark.browser
TABLE2 = REPO / "tests" / "data" / "table2.csv"


def table2_rows() -> list[dict]:
    with open(TABLE2) as f:
        return [
            {
                "joints": [float(r[f"q{i}_deg"]) for i in range(1, 6)],
                "measured": [float(r[f"actual_{a}_mm"]) for a in "xyz"],
            }
            for r in csv.DictReader(f)
        ]


@pytest.mark.parametrize("viewport", ["phone", "laptop"])
def test_table2_upload_draws_fig8_and_the_deviations(browser, pendant, viewport, artifacts_dir):
    with open_pendant_page(browser, pendant, viewport) as page:
        page.click("[data-tab=verify]")
        page.set_input_files("#verify-file", str(TABLE2))
        page.check("#verify-paper")  # count as the paper did
        page.click("#btn-verify")
        page.wait_for_selector("#verify-out:not([hidden])", timeout=30000)
        assert "24 rows" in page.text_content("#verify-msg")

        with pendant.api() as c:
            report = c.post("/verify", json={"rows": table2_rows(), "convention": "paper"}).json()
        drawn = page.eval_on_selector_all(
            "#verify-buckets rect.bucket",
            "els => els.map(e => [e.dataset.axis, +e.dataset.bucket, +e.dataset.count])",
        )
        expected = [
            [axis, b, report["buckets"][a][b]] for b in range(4) for a, axis in enumerate("xyz")
        ]
        assert sorted(drawn) == sorted(expected)
        assert [sum(axis) for axis in report["buckets"]] == [24, 24, 24]
        dots = page.eval_on_selector_all(
            "#verify-devs circle.dev", "els => els.map(e => +e.dataset.mm)"
        )
        assert len(dots) == 72
        assert sorted(dots) == pytest.approx(sorted(v for row in report["deviation"] for v in row))
        max_x = page.text_content("#verify-table tr[data-axis=X] td:last-child")
        assert max_x == f"{report['axis_stats'][0]['max_abs']:.2f} mm"
        page.screenshot(path=str(artifacts_dir / f"verify-{viewport}.png"), full_page=True)


def test_a_bad_file_says_which_line_and_what_is_expected(browser, pendant, tmp_path):
    bad = tmp_path / "measured.csv"
    bad.write_text("q1,q2,q3,q4,q5,x,y,z\n0,0,0,0,0,250,0,221\n10,20,30,oops,0,1,2,3\n")
    with open_pendant_page(browser, pendant, "laptop") as page:
        page.click("[data-tab=verify]")
        page.set_input_files("#verify-file", str(bad))
        page.click("#btn-verify")
        page.wait_for_function(
            "document.getElementById('verify-msg').textContent.includes('line 3')", timeout=30000
        )
        msg = page.text_content("#verify-msg")
        assert "measured.csv" in msg and "5 joint angles" in msg
        assert page.is_hidden("#verify-out")
