"""The deadman is the page's main thread (issue 27 item 1): a hold jog keeps moving only while
the finger is down and the page's main thread is alive. A finger holds "J1 Base minus" (a real
touch on the phone size); the page's main thread then stops (a busy loop, a debugger pause, the
frozen lifecycle state) and the server's own timestamps say when the jog stopped: its deadman
event carries ``heartbeat_at`` (the last heartbeat it heard) and ``halted_at`` (the halt handed
to the arm), and each of the page's main-thread ticks records its wall time (Date.now(): the
same host and clock as the server's time.time()).

Promised (docs/api.md, "Deadman"): the halt is at most the deadman time plus one stream frame
after the last heartbeat, and the last heartbeat is the page's last tick (the worker that owns
the socket never beats on its own), so a hung page stops the arm within the deadman + one
heartbeat period (600 ms at the default 500 ms) of its last sign of life."""

from __future__ import annotations

import pytest

from tests.support.browser import Finger, open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]

FRAME_S = 1 / 50  # the server's jog stream and state frame period
HEARTBEAT_S = 0.1  # the page's tick

# Each main-thread tick ("beat" to the socket worker) records when it ran (wall clock);
# with window.__freezeNext set, the tick that sends it then busy-loops that long (a hung page,
# frozen right after a heartbeat: the longest a stop can take).
INSTRUMENT = """() => {
window.__ticks = []; window.__deadman = []; window.__freezeNext = 0;
const link = window.__pendant.link;
link.addEventListener('event', (e) => {
  if (e.detail.event === 'deadman') window.__deadman.push(e.detail);
});
const post = link.worker.postMessage.bind(link.worker);
link.worker.postMessage = (m) => {
  if (m && m.cmd === 'beat') window.__ticks.push(Date.now() / 1000);
  post(m);
  if (m && m.cmd === 'beat' && window.__freezeNext) {
    const ms = window.__freezeNext; window.__freezeNext = 0;
    const t = performance.now(); while (performance.now() - t < ms) {}
  }
};
}"""


@pytest.fixture
def phone(browser, pendant):
    with open_pendant_page(browser, pendant, "phone") as pg:
        yield pg


def _hold(page, pendant):
    ready(page, pendant)
    deadman_s = pendant.api().get("/robot").json()["jog"]["deadman_ms"] / 1000
    page.evaluate(INSTRUMENT)
    name = "J1 Base minus" if pendant.state()["joints"][0] > -40 else "J1 Base plus"
    finger = Finger(page, touch=True)
    j1 = pendant.state()["joints"][0]
    finger.down(page.get_by_role("button", name=name))
    wait_for(lambda: abs(pendant.state()["joints"][0] - j1) > 1, timeout=10, what="J1 jogging")
    return finger, deadman_s


def _check(page, pendant, deadman_s: float, what: str) -> dict:
    """The deadman event the page got, checked against the page's last tick."""
    page.wait_for_function("window.__deadman.length > 0", timeout=30_000, polling=100)
    ev = page.evaluate("window.__deadman[0]")
    ticks = page.evaluate("window.__ticks")
    last_tick = max(t for t in ticks if t <= ev["heartbeat_at"])  # the page's last tick
    figures = {
        "halt after last heartbeat ms": round(1000 * (ev["halted_at"] - ev["heartbeat_at"])),
        "last heartbeat after the last tick ms": round(1000 * (ev["heartbeat_at"] - last_tick)),
        "halt after the page's last tick ms": round(1000 * (ev["halted_at"] - last_tick)),
    }
    print(what, figures)
    # the server's promise: the halt within a frame or two of the deadline (its loop's lag)
    assert ev["halted_at"] - ev["heartbeat_at"] <= deadman_s + 2 * FRAME_S, figures
    # the last heartbeat came with the page's last tick, not from a worker beating on
    assert ev["heartbeat_at"] - last_tick <= HEARTBEAT_S, figures
    assert ev["halted_at"] - last_tick <= deadman_s + HEARTBEAT_S, figures
    return ev


def _stopped_at_halt(pendant, ev) -> None:
    """The arm stopped: later states hold J1 where it was just after the halt."""
    first = wait_for(
        lambda: (s := pendant.state())["time"] > ev["halted_at"] + 0.3 and s, 10, what="later"
    )
    later = wait_for(lambda: (s := pendant.state())["seq"] >= first["seq"] + 25 and s, 10)
    assert pendant.state()["mode"] != "jogging"
    assert abs(later["joints"][0] - first["joints"][0]) < 0.05, (first, later)


def test_a_busy_main_thread_stops_the_jog_within_the_deadman(phone, pendant):
    finger, deadman_s = _hold(phone, pendant)
    phone.evaluate("window.__freezeNext = 2500")  # the next tick hangs the page for 2.5 s
    ev = _check(phone, pendant, deadman_s, "busy loop")
    finger.up()
    _stopped_at_halt(pendant, ev)
    # the page says why, once it runs again
    phone.wait_for_function(
        "document.getElementById('banner-text').textContent.includes('no heartbeat')",
        timeout=10_000,
    )
    assert not phone.locator(".jog-btn.held").count()


def test_a_debugger_pause_stops_the_jog_within_the_deadman(phone, pendant):
    finger, deadman_s = _hold(phone, pendant)
    cdp = phone.context.new_cdp_session(phone)
    cdp.send("Debugger.enable")
    cdp.send("Debugger.pause")  # at the next script the main thread runs (a state, a tick)
    try:
        wait_for(lambda: pendant.state()["mode"] != "jogging", timeout=10, what="jog stopped")
    finally:
        cdp.send("Debugger.resume")
        cdp.send("Debugger.disable")
    ev = _check(phone, pendant, deadman_s, "debugger pause")
    finger.up()
    _stopped_at_halt(pendant, ev)


def test_a_frozen_page_stops_the_jog_within_the_deadman(phone, pendant):
    """``Page.setWebLifecycleState frozen``. This chromium does not freeze a visible page (its
    timers and frames go on); then the page is alive and, the finger down, the jog goes on:
    the test says so and skips. Where it does freeze, the bound holds."""
    finger, deadman_s = _hold(phone, pendant)
    phone.evaluate(
        "window.__alive = []; setInterval(() => window.__alive.push(performance.now()), 50)"
    )
    cdp = phone.context.new_cdp_session(phone)
    cdp.send("Page.setWebLifecycleState", {"state": "frozen"})
    try:
        # frozen or not: either the server stops the jog, or the page goes on ticking
        stopped = True
        try:
            wait_for(
                lambda: pendant.state()["mode"] != "jogging",
                timeout=3 * deadman_s + 1,
                what="jog stopped",
            )
        except AssertionError:
            stopped = False
    finally:
        cdp.send("Page.setWebLifecycleState", {"state": "active"})
    gaps = phone.evaluate(
        "window.__alive.slice(1).map((t, i) => t - window.__alive[i]).reduce((a, b) =>"
        " Math.max(a, b), 0)"
    )
    finger.up()
    if not stopped and gaps < 1000 * deadman_s:
        wait_for(lambda: pendant.state()["mode"] != "jogging", 10, what="released")
        pytest.skip(
            f"this chromium did not freeze the visible page (main thread gaps <= {gaps:.0f} ms)"
        )
    ev = _check(phone, pendant, deadman_s, "frozen")
    _stopped_at_halt(pendant, ev)
