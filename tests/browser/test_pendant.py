"""The pendant page in real headless chromium, at a phone and a laptop viewport, against a
real ``armpendant serve`` on the simulated arm with the 3D view on."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from tests.support.browser import VIEWPORTS, Finger, element_png, open_pendant_page, view_context
from tests.support.browser import ready as _ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]


def _value(page, selector: str) -> float:
    return float(page.locator(selector).inner_text().rstrip("°"))


def _viewer_pixels(page) -> np.ndarray:
    png = element_png(page, "#viewer")
    return np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=np.int16)


def _settled(pendant, joint: int, *, frames: int = 10) -> float:
    """Wait until the jog has stopped and the joint holds still (within 0.2 deg over
    ``frames`` state frames); the arm decelerates briefly after a stop."""
    wait_for(lambda: pendant.state()["mode"] != "jogging", timeout=2.0, what="jog stopped")
    last = pendant.state()

    def still():
        nonlocal last
        now = pendant.state()
        if now["seq"] < last["seq"] + frames:
            return False
        steady = abs(now["joints"][joint] - last["joints"][joint]) < 0.2
        last = now
        return steady

    wait_for(still, timeout=3.0, what=f"joint {joint + 1} holding still")
    return last["joints"][joint]


def _press_until_jogging(page, pendant, finger, button, tries: int = 3) -> None:
    """Press and hold ``button`` until the server jogs. A press whose jog the deadman ends
    (the page's main thread starved by the software-rendered view on a loaded machine: the
    deadman's job) is lifted and pressed again, as a user would, at most ``tries`` times."""
    page.evaluate(
        "window.__ends = []; window.__pendant.link.addEventListener('jogended',"
        " (e) => window.__ends.push(e.detail.reason))"
    )
    for _ in range(tries):
        page.evaluate("window.__ends = []")
        finger.down(button)
        wait_for(
            lambda: pendant.state()["mode"] == "jogging" or page.evaluate("window.__ends.length"),
            timeout=30,
            what="jogging",
        )
        ends = page.evaluate("window.__ends")
        if not ends:
            return
        assert ends == ["deadman"], ends
        finger.up()
        _settled(pendant, 0)
    pytest.fail("every jog was stopped by the deadman (the page's main thread starved)")


@pytest.fixture(params=list(VIEWPORTS))
def page(request, browser, pendant):
    with open_pendant_page(browser, pendant, request.param) as pg:
        yield pg


@pytest.fixture(params=list(VIEWPORTS))
def page_with_view(request, browser, pendant):
    """The page as it first opens, its 3D view drawing."""
    with open_pendant_page(browser, pendant, request.param, view3d=True) as pg:
        yield pg


def _wait_viewer_drawn(page) -> None:
    """The 3D view is connected through the relay and has drawn something (non-blank)."""
    frame = page.frame_locator("#viewer")
    frame.locator("canvas").first.wait_for(state="visible", timeout=20000)
    wait_for(lambda: _viewer_pixels(page).std() > 8, timeout=60, what="3D view drawn")
    # headless chromium renders WebGL in software: viser says so in a notification
    with contextlib.suppress(PlaywrightTimeout):
        frame.locator(".mantine-Notification-closeButton").first.click(timeout=5000)
    frame.locator(".mantine-Notification-root").first.wait_for(state="detached", timeout=30_000)


def test_hold_jog_save_program_estop(page_with_view, pendant, artifacts_dir):
    page = page_with_view
    vp = page.viewport_name
    touch = VIEWPORTS[vp].get("has_touch", False)
    finger = Finger(page, touch)
    _ready(page, pendant)
    _wait_viewer_drawn(page)

    # -- hold J1+: the joint and the 3D model move; the page's heartbeats (its main thread's
    # ticks) keep the jog alive while the view draws. On a starved machine the
    # software-rendered view can hold the main thread for the deadman time: the server's
    # deadman then stops the jog (its job: test_deadman.py) and the page says so; a user
    # would press again, and so does this, at most three times and only for that reason.
    plus = page.get_by_role("button", name="J1 base plus")
    before_px = _viewer_pixels(page)
    page.evaluate(
        "window.__ends = []; window.__pendant.link.addEventListener('jogended',"
        " (e) => window.__ends.push(e.detail.reason))"
    )
    for _attempt in range(3):
        j0 = pendant.state()["joints"][0]
        page.evaluate("window.__ends = []; window.__pendant.link.resetStats()")
        finger.down(plus)
        wait_for(
            lambda j0=j0: (
                pendant.state()["joints"][0] > j0 + 8 or page.evaluate("window.__ends.length")
            ),
            timeout=30,
            what="J1 moving",
        )
        ends = page.evaluate("window.__ends")
        if not ends:
            break
        assert ends == ["deadman"], ends  # anything else ending it is a failure
        finger.up()
        _settled(pendant, 0)
    else:
        pytest.fail("every jog was stopped by the deadman (the page's main thread starved)")
    page.wait_for_function(
        f"parseFloat(document.getElementById('joint-1').textContent) > {j0 + 8}",
        timeout=30_000,
        polling=100,
    )
    stats = page.evaluate("window.__pendant.link.stats()")
    finger.up()
    at_release = pendant.state()["joints"][0]
    stopped = _settled(pendant, 0)
    assert stopped - at_release < 3.0, "the arm ran on after the finger lifted"
    ends = page.evaluate("window.__ends")
    assert ends in (["released"], ["deadman"]), ends
    if ends == ["released"]:  # held to the end: no gap between ticks reached the deadman
        assert stats["beats"] >= 5 and stats["maxGap"] < 500, f"heartbeat late: {stats}"
    wait_for(
        lambda: (np.abs(_viewer_pixels(page) - before_px) > 40).sum() > 150,
        timeout=5,
        what="3D model redrawn after the jog",
    )

    page.evaluate("window.scrollTo(0, 0)")
    page.screenshot(path=str(artifacts_dir / f"pendant-{vp}-jog.png"))

    # -- sliding off the button stops the jog too
    _press_until_jogging(page, pendant, finger, plus)
    finger.slide_off(plus)
    _settled(pendant, 0)
    finger.up()

    # -- the tab losing focus stops a held jog
    _press_until_jogging(page, pendant, finger, page.get_by_role("button", name="J1 base minus"))
    page.evaluate("window.dispatchEvent(new Event('blur'))")
    _settled(pendant, 0)
    finger.up()

    # -- keyboard on a laptop: hold Q = J1 plus, release stops
    if not touch:
        j_key = pendant.state()["joints"][0]
        # Q = J1 plus, A = J1 minus: away from the nearer limit (a loaded machine lets the
        # holds above run far)
        key, sign = ("a", -1) if j_key > 0 else ("q", 1)
        page.keyboard.down(key)
        try:
            wait_for(lambda: sign * (pendant.state()["joints"][0] - j_key) > 3, timeout=5)
        except AssertionError:
            pytest.fail(f"key jog: {page.locator('#banner-text').inner_text()!r} "
                        f"{pendant.state()['mode']}")  # fmt: skip
        page.keyboard.up(key)
        _settled(pendant, 0)

    # -- teach two positions and play a two-step program to the end
    page.get_by_role("tab", name="Positions").click()
    names = [f"{vp}-a", f"{vp}-b"]
    page.fill("#pos-name", names[0])
    page.click("#btn-save-pos")
    page.locator("#pos-list li", has_text=names[0]).wait_for()
    page.get_by_role("tab", name="Jog").click()
    j_before = pendant.state()["joints"][1]
    finger.down(page.get_by_role("button", name="J2 shoulder plus"))
    wait_for(lambda: pendant.state()["joints"][1] > j_before + 6, timeout=6, what="J2 moving")
    finger.up()
    _settled(pendant, 1)
    page.get_by_role("tab", name="Positions").click()
    page.fill("#pos-name", names[1])
    page.click("#btn-save-pos")
    page.locator("#pos-list li", has_text=names[1]).wait_for()
    target = pendant.state()["joints"]

    page.get_by_role("button", name=f"Go to {names[0]}").click()
    try:
        wait_for(lambda: pendant.state()["mode"] == "idle" and
                 abs(pendant.state()["joints"][1] - j_before) < 1.0, timeout=15)  # fmt: skip
    except AssertionError:
        pytest.fail(f"go-to failed: {page.locator('#banner-text').inner_text()!r} "
                    f"state {pendant.state()}")  # fmt: skip

    page.get_by_role("tab", name="Programs").click()
    page.fill("#prog-name", f"{vp}-two-step")
    for name in names:
        page.select_option("#step-pos", label=name)
        page.click("#btn-add-move")
    assert page.locator("#prog-steps li").count() == 2
    page.click("#btn-play")
    page.wait_for_function(
        "document.getElementById('prog-text').textContent.includes('step')",
        timeout=10000,
        polling=100,
    )
    wait_for(lambda: pendant.state()["program"] is None and pendant.state()["mode"] == "idle",
             timeout=30, what="program finished")  # fmt: skip
    page.wait_for_function(
        "document.getElementById('prog-bar').style.width === '100%'", timeout=30_000, polling=100
    )
    end = pendant.state()["joints"]
    assert np.allclose(end, target, atol=1.0), f"program ended at {end}, taught {target}"
    page.evaluate("window.scrollTo(0, 0)")
    page.screenshot(path=str(artifacts_dir / f"pendant-{vp}.png"), full_page=True)

    # -- E-stop and reset
    page.click("#btn-estop")
    wait_for(lambda: pendant.state()["estop"], timeout=3, what="E-stop latched")
    page.locator("#btn-reset").wait_for(state="visible")
    page.screenshot(path=str(artifacts_dir / f"pendant-{vp}-estop.png"))
    page.click("#btn-reset")
    wait_for(lambda: not pendant.state()["estop"], timeout=3, what="E-stop reset")
    page.locator("#btn-reset").wait_for(state="hidden")


def test_refusal_is_shown(page, pendant):
    """Another client takes control: the page's jog is refused with a clear message."""
    _ready(page, pendant)
    with pendant.api("someone-else") as other:
        other.post("/control", json={"action": "takeover"}).raise_for_status()
    page.wait_for_function(
        "document.getElementById('control-status').dataset.state === 'other'",
        timeout=30_000,
        polling=100,
    )
    jog = page.get_by_role("button", name="J1 base plus")
    before = jog.bounding_box()
    # force: Playwright's "stable" check waits for animation frames, which the software 3D
    # view can hold back for > 30 s on a loaded machine (measured: 17-30 s rAF gaps)
    jog.click(force=True)
    try:
        page.wait_for_function(
            "document.getElementById('banner-text').textContent.includes('is using the arm')",
            timeout=30_000,
            polling=100,
        )
    except PlaywrightTimeout:
        pytest.fail(f"no refusal shown: {page.locator('#banner-text').inner_text()!r}")
    assert page.locator("#banner").is_visible()
    # the message floats over the 3D view: no control moved under the user's finger
    assert jog.bounding_box() == before
    assert pendant.state()["mode"] != "jogging"
    page.locator("#btn-take-control").click(force=True)
    page.wait_for_function(
        "document.getElementById('control-status').dataset.state === 'mine'",
        timeout=30_000,
        polling=100,
    )


def test_phone_3d_view_not_covered_by_viser_panel(browser, pendant):
    ctx = view_context(browser, **VIEWPORTS["phone"])
    pg = ctx.new_page()
    pg.goto(pendant.url + "/")
    _wait_viewer_drawn(pg)
    frame = pg.frame(url=lambda u: "/viser/" in u)
    assert frame is not None
    covered = frame.evaluate(
        """() => { const w = innerWidth, h = innerHeight; const hits = [];
             for (const [fx, fy] of [[.5,.5],[.8,.85],[.5,.9],[.2,.8]]) {
               const el = document.elementFromPoint(w*fx, h*fy);
               if (!el || el.tagName !== 'CANVAS') hits.push(el ? el.outerHTML.slice(0, 80) : '-');
             } return hits; }"""
    )
    assert covered == [], f"3D view covered by: {covered}"
    ctx.close()


def test_tcp_hold_jog_and_step_mode(page, pendant):
    """TCP jog in the base frame moves the TCP up; step mode moves a joint by one step."""
    _ready(page, pendant)
    finger = Finger(page, VIEWPORTS[page.viewport_name].get("has_touch", False))
    page.get_by_role("button", name="TCP", exact=True).click()
    z0 = pendant.state()["tcp"]["position"][2]
    finger.down(page.get_by_role("button", name="Z plus"))
    assert page.locator(".jog-btn.held").get_attribute("aria-label") == "Z plus"
    wait_for(lambda: pendant.state()["tcp"]["position"][2] > z0 + 5, timeout=6, what="TCP up")
    finger.up()
    wait_for(lambda: pendant.state()["mode"] != "jogging", timeout=2, what="TCP jog stopped")

    page.get_by_role("button", name="Joints", exact=True).click()
    page.get_by_role("button", name="Step", exact=True).click()
    page.select_option("#step-size", "5")
    j0 = pendant.state()["joints"][2]
    direction = "minus" if j0 > 0 else "plus"
    page.get_by_role("button", name=f"J3 elbow {direction}").click()
    want = j0 - 5 if direction == "minus" else j0 + 5

    def stepped():
        s = pendant.state()
        return s["mode"] == "idle" and abs(s["joints"][2] - want) < 0.3

    wait_for(stepped, timeout=10, what="one 5 degree step")
    page.get_by_role("button", name="Hold", exact=True).click()
