"""The program plot (issue 15 item 4): a user picks a saved program, taps "Plot timing and
limits" and sees each joint's planned angle against time between its limits and the TCP
speed under the straight-line cap, drawn from what the server planned; a program the arm
would refuse says where it stops."""

from __future__ import annotations

import pytest

from tests.support.browser import element_png, open_pendant_page

pytestmark = pytest.mark.browser
# force: the software-rendered 3D view beside the tabs can starve Playwright's stability check

A = [35.0, 15.0, 25.0, 5.0, 10.0]


def _curve_values(page) -> dict[int, list[float]]:
    """Each joint curve's points mapped back to degrees through the strip's own scale."""
    return page.eval_on_selector_all(
        "#plot-joints polyline.joint-curve",
        """els => Object.fromEntries(els.map(e => {
            const [lo, hi] = [+e.dataset.min, +e.dataset.max];
            const [yLo, yHi] = [+e.dataset.yMin, +e.dataset.yMax];
            const pts = e.getAttribute('points').trim().split(' ').map(p => +p.split(',')[1]);
            return [e.dataset.joint, pts.map(y => lo + (y - yLo) / (yHi - yLo) * (hi - lo))];
        }))""",
    )


@pytest.mark.parametrize("viewport", ["phone", "laptop"])
def test_plot_shows_the_planned_joints_and_speed(browser, pendant, viewport, artifacts_dir):
    with pendant.ready_as(f"plot-setup-{viewport}") as c:
        a = c.post("/positions", json={"name": f"plot-a-{viewport}", "joints": A}).json()["id"]
        steps = [
            {"type": "move", "position_id": a},
            {"type": "wait", "seconds": 0.5},
            {"type": "gripper", "action": "close"},
        ]
        r = c.post("/programs", json={"name": f"plot-{viewport}", "steps": steps})
        assert r.status_code == 201, r.text
        pid = r.json()["id"]
        planned = c.get(f"/programs/{pid}/timeline").json()
    with open_pendant_page(browser, pendant, viewport) as page:
        page.click("[data-tab=programs]", force=True)
        page.wait_for_function(
            f"[...document.getElementById('prog-select').options].some(o => o.value == '{pid}')",
            timeout=30_000,
        )
        page.select_option("#prog-select", str(pid))
        page.click("#btn-prog-plot", force=True)
        page.wait_for_selector("#prog-plot:not([hidden])", timeout=30_000)
        msg = page.text_content("#plot-msg")
        assert f"{planned['duration']:.1f} s" in msg and "3 steps" in msg, msg
        curves = _curve_values(page)
        assert sorted(curves) == ["1", "2", "3", "4", "5"]
        for j in range(5):
            drawn = curves[str(j + 1)]
            assert len(drawn) == len(planned["t"])
            assert drawn[-1] == pytest.approx(A[j], abs=0.5)  # ends where the program goes
            assert drawn[0] == pytest.approx(planned["joints_deg"][0][j], abs=0.5)
        limits = page.locator("#plot-joints line.limit").count()
        assert limits == 10  # each joint's min and max
        assert page.locator("#plot-speed polyline.speed-curve").count() == 1
        assert page.locator("#plot-speed line.limit").count() == 1
        page.screenshot(path=str(artifacts_dir / f"program-plot-{viewport}.png"))
        element_png(page, "#prog-plot", artifacts_dir / f"program-plot-{viewport}-chart.png")


def test_a_refused_program_says_where_it_stops(browser, pendant, artifacts_dir):
    with pendant.ready_as("plot-refused") as c:
        ids = [
            c.post("/positions", json={"name": f"plot-{n}", "joints": q}).json()["id"]
            for n, q in (("left", [-80, 40, 60, 0, 0]), ("right", [80, 40, 60, 0, 0]))
        ]
        steps = [
            {"type": "move", "position_id": ids[0]},
            {"type": "move", "position_id": ids[1], "kind": "linear"},
        ]
        pid = c.post("/programs", json={"name": "plot-refused", "steps": steps}).json()["id"]
    with open_pendant_page(browser, pendant, "laptop") as page:
        page.click("[data-tab=programs]", force=True)
        page.click("#btn-prog-new", force=True)
        page.click("#btn-prog-plot", force=True)  # nothing saved yet: says so
        page.wait_for_function(
            "document.getElementById('plot-msg').textContent.includes('Save the program first')",
            timeout=30_000,
        )
        page.wait_for_function(
            f"[...document.getElementById('prog-select').options].some(o => o.value == '{pid}')",
            timeout=30_000,
        )
        page.select_option("#prog-select", str(pid))
        page.click("#btn-prog-plot", force=True)
        page.wait_for_function(
            "document.getElementById('plot-msg').textContent.includes('Stops early: step 2')",
            timeout=30_000,
        )
        assert page.locator("#plot-msg.bad").count() == 1
        element_png(page, "#plot-msg", artifacts_dir / "program-plot-refused.png")
