"""The page as a person uses it (issue 12): the speed slider, step taps, messages, a lost
server, touch targets. Real chromium, real ``armpendant serve`` on the simulated arm; every
check reads the effect where it lands (the server's state), and each test keeps a screenshot
under artifacts/."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from tests.support.browser import VIEWPORTS, open_pendant_page, serve
from tests.support.browser import ready as _ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]


@pytest.fixture(params=list(VIEWPORTS))
def page(request, browser, pendant):
    with open_pendant_page(browser, pendant, request.param) as pg:
        yield pg


def _touch(page) -> bool:
    return bool(VIEWPORTS[page.viewport_name].get("has_touch", False))


def _shot(page, artifacts_dir, name: str) -> None:
    """A screenshot kept under artifacts/ (generous timeout: the software-rendered 3D view
    can hold a frame back for long on a loaded machine)."""
    page.screenshot(path=str(artifacts_dir / name), timeout=120000)


def _put_speed(page, pendant, percent: int) -> None:
    """Set the speed as this page's client (it holds control), as another tab of it would."""
    page.evaluate(
        "p => fetch('api/v1/speed', {method: 'PUT', headers: {'Content-Type': "
        "'application/json', 'X-Client-Id': window.__pendant.identity.id},"
        " body: JSON.stringify({percent: p})})",
        percent,
    )
    wait_for(lambda: pendant.state()["speed_percent"] == percent, timeout=5, what="speed set")


def _tapper(page, locator):
    """A function that taps ``locator`` like a finger (a real touch on the phone, a mouse
    click on the laptop) at its centre; the page is not scrolled between taps."""
    locator.evaluate("e => e.scrollIntoView({block: 'center'})")
    box = locator.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    if not _touch(page):
        return lambda: page.mouse.click(x, y)
    cdp = page.context.new_cdp_session(page)

    def tap() -> None:
        pt = [{"x": x, "y": y, "id": 1}]
        cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": pt})
        cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})

    return tap


def _centre_on_screen(page, selector: str) -> None:
    page.locator(selector).evaluate("e => e.scrollIntoView({block: 'center'})")


def _slider_x(page, selector: str, value: float) -> tuple[float, float]:
    """Where on screen the range input's thumb sits for ``value`` (its centre line)."""
    box = page.locator(selector).bounding_box()
    lo, hi = (float(page.locator(selector).get_attribute(a)) for a in ("min", "max"))
    thumb = 16.0  # chromium's range thumb; the track runs between the thumb's half-widths
    x = box["x"] + thumb / 2 + (value - lo) / (hi - lo) * (box["width"] - thumb)
    return x, box["y"] + box["height"] / 2


def _drag(page, selector: str, start: float, end: float) -> None:
    """Press on the thumb at ``start`` and drag it to ``end`` in small moves, like a finger
    (touch events on the phone, the mouse on the laptop)."""
    _centre_on_screen(page, selector)
    x0, y = _slider_x(page, selector, start)
    x1, _ = _slider_x(page, selector, end)
    n = 12
    if _touch(page):
        cdp = page.context.new_cdp_session(page)

        def touch(kind: str, x: float) -> None:
            pts = [] if kind == "touchEnd" else [{"x": x, "y": y, "id": 1}]
            cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": pts})

        touch("touchStart", x0)
        for i in range(1, n + 1):
            touch("touchMove", x0 + (x1 - x0) * i / n)
        touch("touchEnd", x1)
    else:
        page.mouse.move(x0, y)
        page.mouse.down()
        page.mouse.move(x1, y, steps=n)
        page.mouse.up()


def test_speed_slider_keeps_the_value_left_and_the_server_gets_it(page, pendant, artifacts_dir):
    """Issue 12 item 1: a drag to 20 % leaves the slider at 20 % and the server at 20 %
    (the 50 Hz state used to snap it back and the late request sent the old value); the
    arrow keys step it the same way."""
    _ready(page, pendant)
    _put_speed(page, pendant, 60)
    page.wait_for_function("document.getElementById('speed').value === '60'", polling=100)

    _drag(page, "#speed", 60, 20)
    left = int(page.locator("#speed").input_value())
    assert abs(left - 20) <= 3, f"the drag left the slider at {left}"
    wait_for(lambda: pendant.state()["speed_percent"] == left, timeout=5,
             what=f"server speed {left} (has {pendant.state()['speed_percent']})")  # fmt: skip
    # it stays: many state frames later the slider still shows what the person left
    seq = pendant.state()["seq"]
    wait_for(lambda: pendant.state()["seq"] > seq + 50, timeout=10, what="50 state frames")
    assert int(page.locator("#speed").input_value()) == left
    assert page.locator("#speed-out").inner_text() == str(left)
    assert pendant.state()["speed_percent"] == left

    # keys: five presses of the right arrow, quickly: each one counts, none is undone
    page.locator("#speed").focus()
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    assert int(page.locator("#speed").input_value()) == left + 5
    wait_for(lambda: pendant.state()["speed_percent"] == left + 5, timeout=5,
             what=f"server speed {left + 5} (has {pendant.state()['speed_percent']})")  # fmt: skip
    _centre_on_screen(page, "#speed")
    _shot(page, artifacts_dir, f"page-speed-{page.viewport_name}.png")

    # someone else changing the speed shows here once nobody is touching the slider
    page.locator("#speed").blur()
    _put_speed(page, pendant, 50)
    page.wait_for_function("document.getElementById('speed').value === '50'", polling=100,
                           timeout=10000)  # fmt: skip


def test_n_step_taps_move_n_steps(page, pendant, artifacts_dir):
    """Issue 12 item 2: five quick taps of "J1 +" at 5 deg move J1 25 deg (the later taps
    used to be refused "busy" while the first step ran)."""
    _ready(page, pendant)
    _put_speed(page, pendant, 15)  # slow steps: the later taps land while the arm moves
    page.get_by_role("button", name="Step", exact=True).click(force=True)
    page.select_option("#step-size", "5", force=True)
    j0 = pendant.state()["joints"][0]
    direction = "minus" if j0 > 0 else "plus"
    sign = -1 if direction == "minus" else 1
    button = page.locator(f".jog-btn[data-axis='1'][data-dir='{sign}']")
    tap = _tapper(page, button)
    # five taps in a burst: all land while the first 5 deg step runs (slow speed)
    for _ in range(5):
        tap()
    want = j0 + sign * 25

    def arrived():
        s = pendant.state()
        return s["mode"] == "idle" and abs(s["joints"][0] - want) < 0.3 and s

    try:
        wait_for(arrived, timeout=30, what="five 5 degree steps")
    except AssertionError:
        pytest.fail(f"J1 {j0} -> {pendant.state()['joints'][0]}, wanted {want}; banner "
                    f"{page.locator('#banner-text').inner_text()!r}")  # fmt: skip
    assert (
        page.locator("#banner").is_hidden()
        or "busy" not in page.locator("#banner-text").inner_text()
    )
    page.evaluate("window.scrollTo(0, 0)")
    _shot(page, artifacts_dir, f"page-steps-{page.viewport_name}.png")
    page.get_by_role("button", name="Hold", exact=True).click(force=True)


_API_WORDS = ("POST /", "error:", "not_confirmed", "not_in_control", "estop_latched", "web-")


def _banner(page) -> str:
    return page.locator("#banner-text").inner_text() if page.locator("#banner").is_visible() else ""


def _wait_banner(page, predicate_js: str, what: str, timeout: int = 10000) -> None:
    try:
        page.wait_for_function(
            "() => { const b = document.getElementById('banner');"
            " const t = document.getElementById('banner-text').textContent;"
            f" return {predicate_js}; }}",
            polling=100,
            timeout=timeout,
        )
    except PlaywrightTimeout:
        pytest.fail(f"{what}: banner is {_banner(page)!r}")


def test_messages_go_with_their_cause_in_plain_words(browser, fresh_pendant, artifacts_dir):
    """Issue 12 item 3: a refusal's message goes when its cause is resolved (confirm, reset,
    take control), never hides the success notice, and speaks a hobbyist's words: device
    names, no request paths, error numbers, API codes or client ids."""
    pendant = fresh_pendant
    with open_pendant_page(browser, pendant, "phone") as page:
        tap = lambda loc: _tapper(page, loc)()  # noqa: E731
        page.evaluate(
            "fetch('api/v1/control', {method: 'POST', headers: {'Content-Type': "
            "'application/json', 'X-Client-Id': window.__pendant.identity.id},"
            ' body: \'{"action": "takeover"}\'})'
        )
        assert pendant.state()["confirmed"] is False
        # a jog before confirming: refused, in words
        page.get_by_role("button", name="Step", exact=True).click(force=True)
        tap(page.locator(".jog-btn[data-axis='1'][data-dir='1']"))
        _wait_banner(page, "!b.hidden && t.includes('Confirm')", "not-confirmed refusal")
        text = _banner(page)
        assert not any(w in text for w in _API_WORDS), text
        _shot(page, artifacts_dir, "page-messages-unconfirmed.png")
        # confirming resolves it: the refusal goes and the success notice shows
        tap(page.locator("#btn-confirm"))
        wait_for(lambda: pendant.state()["confirmed"], timeout=5, what="confirmed")
        _wait_banner(page, "!b.hidden && t.toLowerCase().includes('confirmed')"
                     " && b.classList.contains('notice')", "confirmed notice")  # fmt: skip

        # E-stop from another device that does not hold control; the message names no id
        with pendant.api("web-cc10718b6d11") as other:
            other.post("/estop", json={}, headers={"X-Client-Name": "kitchen tablet"})
        _wait_banner(page, "!b.hidden && t.includes('E-stop')", "E-stop message")
        assert not any(w in _banner(page) for w in _API_WORDS), _banner(page)
        tap(page.locator("#btn-reset"))
        wait_for(lambda: not pendant.state()["estop"], timeout=5, what="E-stop reset")
        _wait_banner(page, "b.hidden || !t.includes('Reset E-stop')", "E-stop message gone")

        # another device takes control: the page names it; taking control back clears it
        with pendant.api("web-cc10718b6d11") as other:
            r = other.post("/control", json={"action": "takeover"},
                           headers={"X-Client-Name": "kitchen tablet"})  # fmt: skip
            r.raise_for_status()
        page.wait_for_function(
            "document.getElementById('control-status').dataset.state === 'other'", polling=100
        )
        assert "kitchen tablet" in page.locator("#control-status").inner_text()
        tap(page.locator(".jog-btn[data-axis='1'][data-dir='1']"))
        _wait_banner(
            page, "!b.hidden && t.toLowerCase().includes('kitchen tablet')", "not-in-control words"
        )
        text = _banner(page)
        assert not any(w in text for w in _API_WORDS), text
        _shot(page, artifacts_dir, "page-messages-other-device.png")
        tap(page.locator("#btn-take-control"))
        page.wait_for_function(
            "document.getElementById('control-status').dataset.state === 'mine'", polling=100
        )
        _wait_banner(page, "b.hidden || !t.includes('is using the arm')", "refusal gone")
        page.get_by_role("button", name="Hold", exact=True).click(force=True)

    # issue 12 item 12: the server's output says who did what, one line each, and its
    # start-up lines give only the pendant's own address (no second port, e.g. viser's)
    out = pendant.output()
    assert re.search(r"estop: E-stop by kitchen tablet", out), out
    assert re.search(r"takeover: kitchen tablet took control from phone", out), out
    ports = set(re.findall(r"https?://[\w.\[\]:-]+?:(\d+)", out))
    assert ports == {str(pendant.port)}, out
    assert str(pendant.viser_port) not in out, out


def test_server_gone_looks_stale_and_the_page_recovers(browser, tmp_path, artifacts_dir):
    """Issue 12 item 4: with the server killed the page shows no live-looking state (readout
    greyed, arm status unknown, controls inert, the E-stop still there) and comes back by
    itself when the server is started again on the same address."""
    with serve(tmp_path / "one") as pendant:
        port = pendant.port
        ctx = open_pendant_page(browser, pendant, "laptop")
        page = ctx.__enter__()
    try:
        # the server is gone now (the block above stopped it)
        page.wait_for_function("document.body.classList.contains('stale')", polling=100,
                               timeout=10000)  # fmt: skip
        assert page.locator("#link-status").inner_text() == "arm: unknown"
        assert "unknown" in page.locator("#control-status").inner_text()
        assert page.evaluate("document.querySelector('.controls').inert") is True
        assert page.locator("#mode").inner_text() != "jogging"
        assert page.locator("#btn-estop").is_enabled()
        assert page.locator("#confirm-bar").is_hidden()
        opacity = page.evaluate("getComputedStyle(document.querySelector('.readout')).opacity")
        assert float(opacity) < 0.6
        _wait_banner(page, "!b.hidden && t.includes('pendant server')", "server-gone message")
        _shot(page, artifacts_dir, "page-server-gone.png")
        with serve(tmp_path / "two", port=port) as again:
            page.wait_for_function(
                "!document.body.classList.contains('stale') &&"
                " document.getElementById('link-status').textContent === 'arm: connected'",
                polling=100,
                timeout=30000,
            )
            assert page.evaluate("document.querySelector('.controls').inert") is False
            _wait_banner(page, "b.hidden || !t.includes('pendant server')", "message gone")
            assert again.state()["link"]["status"] == "connected"
            _shot(page, artifacts_dir, "page-server-back.png")
    finally:
        ctx.__exit__(None, None, None)


_MEASURE = """() => {
  const bar = document.querySelector('.estop-bar').getBoundingClientRect();
  const bad = [];
  const name = (e) => e.id || e.getAttribute('aria-label') || e.textContent.trim().slice(0, 24);
  const sel = 'button, input, select, textarea, a[href], [role=tab], label.check';
  for (const e of document.querySelectorAll(sel)) {
    if (!e.checkVisibility()) continue;
    if (e.closest('.estop-bar')) continue;
    e.scrollIntoView({block: 'nearest'});
    // a check box is measured by its label, which is the finger's target
    const target = e.type === 'checkbox' && e.closest('label') ? e.closest('label') : e;
    const r = target.getBoundingClientRect();
    const wh = `${r.width.toFixed(0)} x ${r.height.toFixed(0)}`;
    if (r.width < 44 || r.height < 44) bad.push(`small: ${name(e)} ${wh}`);
    // the bar is along the bottom (or, on a phone on its side, down the right edge)
    const over = r.left < bar.right - 0.5 && r.right > bar.left + 0.5 &&
      r.top < bar.bottom - 0.5 && r.bottom > bar.top + 0.5;
    if (over || r.top < 0 || r.bottom > innerHeight + 0.5)
      bad.push(`unreachable/under E-stop bar: ${name(e)}`);
    const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
    if (hit && hit.closest('.estop-bar')) bad.push(`under E-stop bar: ${name(e)}`);
    // pictographs need an emoji font (an empty box without one)
    if (/[\\u{1F300}-\\u{1FAFF}]/u.test(e.textContent)) bad.push(`emoji: ${name(e)}`);
  }
  for (const e of document.querySelectorAll('body *')) {
    if (!e.checkVisibility() || e.closest('iframe')) continue;
    const s = getComputedStyle(e);
    if (e.scrollWidth > e.clientWidth + 1 && s.overflowX !== 'visible' && e.textContent.trim()
        && !['INPUT', 'SELECT', 'MAIN', 'HTML', 'BODY', 'TEXTAREA'].includes(e.tagName))
      bad.push(`cut off: ${e.tagName}.${e.className} ${e.textContent.trim().slice(0, 30)}`);
    if (s.textOverflow === 'ellipsis' && e.scrollWidth > e.clientWidth + 1)
      bad.push(`ellipsis: ${e.textContent.trim().slice(0, 30)}`);
  }
  return bad;
}"""


@pytest.mark.parametrize("size", ["phone", "landscape", "laptop"])
def test_every_control_is_finger_sized_and_clear_of_the_estop_bar(
    browser, pendant, artifacts_dir, size
):
    """Issue 12 item 8: every interactive element on every tab measures >= 44 x 44 px, can
    be scrolled to above the E-stop bar (never under it), shows no emoji (SVG icons ship with
    the page), no text is cut off, and joints carry human labels from the robot file."""
    kw = dict(VIEWPORTS["phone" if size == "landscape" else size])
    if size == "landscape":
        kw["viewport"] = {"width": 844, "height": 390}
    VIEWPORTS["_measure"] = kw
    with pendant.ready_as("test-helper") as c:
        for n in ("a long position name for the list", "b"):
            c.post("/positions", json={"name": f"{size} {n}", "joints": [0] * 5})
    try:
        with open_pendant_page(browser, pendant, "_measure", view3d=True) as page:
            _ready(page, pendant)
            labels = page.locator(".jog-row .name").all_inner_texts()
            assert all("_" not in t for t in labels), labels
            assert any("Wrist pitch" in t.replace("\n", " ") for t in labels), labels
            bad = []
            for tab in ("Jog", "Positions", "Programs", "Setup"):
                page.get_by_role("tab", name=tab).click(force=True)
                if tab == "Jog":
                    page.get_by_role("button", name="Step", exact=True).click(force=True)
                if tab == "Positions":
                    page.locator("#pos-list li", has_text=f"{size} b").wait_for()
                if tab == "Programs":
                    page.click("#btn-add-open", force=True)
                    page.click("#btn-add-wait", force=True)
                bad += [f"{tab}: {b}" for b in page.evaluate(_MEASURE)]
                page.evaluate("document.querySelector('.layout').scrollTo(0, 0)")
                _shot(page, artifacts_dir, f"page-targets-{size}-{tab.lower()}.png")
            page.get_by_role("tab", name="Jog").click(force=True)
            page.get_by_role("button", name="Hold", exact=True).click(force=True)
    finally:
        VIEWPORTS.pop("_measure", None)
    assert not bad, "\n".join(bad)


def test_pitch_jog_shows_the_tool_pitch_it_moves(browser, pendant, artifacts_dir):
    """Issue 12 item 7: beside the TCP pitch jog the page shows the tool pitch (the one the
    jog and the IK use), labelled; a "+" step raises it by the step, where the readout's
    YPR (the paper's yaw-pitch-roll) keeps its own name and may go the other way."""
    with open_pendant_page(browser, pendant, "laptop") as page:
        _ready(page, pendant)
        page.get_by_role("button", name="TCP", exact=True).click(force=True)
        page.get_by_role("button", name="Step", exact=True).click(force=True)
        page.select_option("#step-size", "5", force=True)
        row = page.locator(".jog-row").nth(3)
        assert "pitch" in row.locator(".name").inner_text().lower()
        assert "tool" in row.locator(".name").inner_text().lower()
        p0 = pendant.state()["tcp"]["pitch"]
        sign = -1 if p0 > 0 else 1
        _tapper(page, row.locator(f".jog-btn[data-dir='{sign}']"))()

        def arrived():
            s = pendant.state()
            return s["mode"] == "idle" and abs(s["tcp"]["pitch"] - (p0 + 5 * sign)) < 0.5 and s

        s = wait_for(arrived, timeout=15, what="tool pitch stepped by 5")
        want = f"{s['tcp']['pitch']:.1f}°"
        page.wait_for_function(
            f"document.getElementById('jog-val-3').textContent === '{want}'", polling=100
        )
        assert page.locator(".readout-tcp span").nth(2).inner_text() == "YPR"
        _shot(page, artifacts_dir, "page-tool-pitch.png")
        page.get_by_role("button", name="Hold", exact=True).click(force=True)
        page.get_by_role("button", name="Joints", exact=True).click(force=True)


def test_api_docs_work_offline(browser, pendant, artifacts_dir):
    """Issue 12 item 9: /docs and /redoc load their scripts from the pendant itself, so with
    every request off 127.0.0.1 blocked both still render the API."""
    ctx = browser.new_context(**VIEWPORTS["laptop"])
    outside: list[str] = []

    def route(r):
        host = r.request.url.split("/")[2].split(":")[0] if "://" in r.request.url else ""
        if host in ("127.0.0.1", ""):
            r.continue_()
        else:
            outside.append(r.request.url)
            r.abort()

    ctx.route("**/*", route)
    try:
        pg = ctx.new_page()
        pg.goto(pendant.url + "/docs")
        pg.locator(".swagger-ui .info .title", has_text="armpendant").wait_for(timeout=30000)
        pg.locator(".opblock-summary-path", has_text="/api/v1/state").first.wait_for()
        _shot(pg, artifacts_dir, "docs-offline-swagger.png")
        pg.goto(pendant.url + "/redoc")
        pg.locator("h1", has_text="armpendant").first.wait_for(timeout=30000)
        pg.get_by_text("/api/v1/state").first.wait_for()
        _shot(pg, artifacts_dir, "docs-offline-redoc.png")
    finally:
        ctx.close()
    assert not outside, f"the docs asked outside hosts: {outside}"


def test_reteach_a_position_to_the_current_pose(browser, pendant, artifacts_dir):
    """Issue 12 item 10 (part): a position's re-teach button sets it to where the arm is
    now, after asking; its name and place in the list stay."""
    with open_pendant_page(browser, pendant, "phone") as page:
        _ready(page, pendant)
        page.on("dialog", lambda d: d.accept())
        page.get_by_role("tab", name="Positions").click(force=True)
        page.fill("#pos-name", "reteach-me", force=True)
        _tapper(page, page.locator("#btn-save-pos"))()
        page.locator("#pos-list li", has_text="reteach-me").wait_for()
        page.get_by_role("tab", name="Jog").click(force=True)
        page.get_by_role("button", name="Step", exact=True).click(force=True)
        page.select_option("#step-size", "10", force=True)
        j0 = pendant.state()["joints"][1]
        sign = -1 if j0 > 0 else 1
        _tapper(page, page.locator(f".jog-btn[data-axis='2'][data-dir='{sign}']"))()
        s = wait_for(lambda: (st := pendant.state())["mode"] == "idle"
                     and abs(st["joints"][1] - (j0 + 10 * sign)) < 0.3 and st,
                     timeout=15, what="J2 stepped 10 deg")  # fmt: skip
        page.get_by_role("button", name="Hold", exact=True).click(force=True)
        page.get_by_role("tab", name="Positions").click(force=True)
        _tapper(page, page.get_by_role("button", name="Re-teach reteach-me here"))()

        def taught():
            with pendant.api() as c:
                rows = c.get("/positions").json()
            rows = rows.get("positions", rows) if isinstance(rows, dict) else rows
            p = next(r for r in rows if r["name"] == "reteach-me")
            return abs(p["joints"][1] - s["joints"][1]) < 0.05 and p

        wait_for(taught, timeout=10, what="position re-taught to the current pose")
        _shot(page, artifacts_dir, "page-reteach.png")


def test_name_your_own_device(browser, pendant, artifacts_dir):
    """Issue 12 item 10 (part): the person names this device; others see that name as the
    control owner (the server's state), and it is kept for the next visit."""
    with open_pendant_page(browser, pendant, "phone") as page:
        _ready(page, pendant)
        page.on("dialog", lambda d: d.accept("workbench phone"))
        _tapper(page, page.locator("#btn-device-name"))()
        wait_for(lambda: pendant.state()["control"]["owner_name"] == "workbench phone",
                 timeout=10, what="owner shown to others as the new name")  # fmt: skip
        assert page.locator("#device-name").inner_text() == "workbench phone"
        assert page.evaluate("localStorage.getItem('armpendant.name')") == "workbench phone"
        _shot(page, artifacts_dir, "page-device-name.png")
