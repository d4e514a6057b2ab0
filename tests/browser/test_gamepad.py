"""Gamepad jogging (issue 15 item 1) in chromium with a synthetic gamepad (a stubbed
``navigator.getGamepads``): no motion without the enabling trigger, a stick jogs its mapped
joint at a speed that follows how far it is pushed, a remapped stick jogs what the user chose,
and letting go of the trigger, a disconnect or a hidden tab stops the jog; B is the E-stop."""

from __future__ import annotations

import pytest

from tests.support.browser import open_pendant_page, ready
from tests.support.server import wait_for

pytestmark = pytest.mark.browser

PAD = """
window.__pad = {
  id: "Synthetic pad (STANDARD GAMEPAD)", index: 0, connected: false, mapping: "standard",
  timestamp: 0, axes: [0, 0, 0, 0],
  buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })),
};
navigator.getGamepads = () => [window.__pad.connected ? window.__pad : null, null, null, null];
window.__padSet = (change) => {
  const p = window.__pad;
  if (change.axes) p.axes = change.axes;
  for (const [i, v] of Object.entries(change.buttons || {})) {
    p.buttons[i] = { pressed: v > 0.5, touched: v > 0, value: v };
  }
  if ("connected" in change) {
    p.connected = change.connected;
    const ev = new Event(change.connected ? "gamepadconnected" : "gamepaddisconnected");
    ev.gamepad = p;
    window.dispatchEvent(ev);
  }
};
"""
RT, B = 7, 1


def _pad(page, **change) -> None:
    page.evaluate("(c) => window.__padSet(c)", change)


def _rate(pendant, joint: int, seconds: float = 0.6) -> float:
    """The joint's speed (deg/s) between two server states ``seconds`` apart."""
    a = pendant.state()

    def later():
        s = pendant.state()
        return s if s["time"] - a["time"] >= seconds else None

    b = wait_for(later, timeout=30, interval=0.05, what="a later state")
    return (b["joints"][joint] - a["joints"][joint]) / (b["time"] - a["time"])


def _stick_rate(page, pendant, push: float, full: float | None = None, tries: int = 3) -> float:
    """J1's speed (deg/s) with RT held and the left stick X at full, then moved to ``push``.

    On a starved machine the page's main thread can go silent for the deadman time (the
    software-rendered 3D view shares it); its heartbeats stop and the server's deadman stops
    the jog ("deadman"), which is its job and is tested in test_deadman.py. Then the user
    would let go and press again: so does this, at most ``tries`` times, and only for that
    reason."""
    ends: list = []
    for _ in range(tries):
        page.evaluate("window.__ends = []")
        j1 = pendant.state()["joints"][0]
        _pad(page, axes=[1.0, 0, 0, 0], buttons={RT: 1.0})

        def moved_or_ended(j1=j1):  # past the 0.2 s ramp (about 1.1 deg at 50 %), or stopped
            return pendant.state()["joints"][0] > j1 + 2 or page.evaluate("window.__ends.length")

        wait_for(moved_or_ended, timeout=30, what="J1 jogging")
        if push != 1.0 and not page.evaluate("window.__ends.length"):
            _pad(page, axes=[push, 0, 0, 0])
            page.wait_for_function(
                "document.getElementById('gamepad-status').textContent.includes('at 50 %')",
                timeout=30_000,
            )
            wait_for(lambda: _rate(pendant, 0, 0.3) < 0.75 * full, timeout=30, what="slower")
        rate = _rate(pendant, 0)
        ends = page.evaluate("window.__ends")
        if not ends:
            return rate
        assert ends == ["deadman"], ends  # anything else ending it is a failure
        _pad(page, axes=[0, 0, 0, 0], buttons={RT: 0.0})
        _idle(pendant)
    pytest.fail(f"every jog was ended by the deadman ({tries} tries): {ends}")


def _idle(pendant) -> None:
    wait_for(lambda: pendant.state()["mode"] == "idle", timeout=10, what="the jog stopped")


def test_gamepad_jogs_with_the_trigger_held_at_the_stick_speed(browser, pendant):
    with pendant.ready_as("pad-setup") as c:  # room to jog: J1 at -60, J2 at 0, 50 % speed
        c.put("/speed", json={"percent": 50}).raise_for_status()
        c.post("/move", json={"joints": [-60, 0, 0, 0, 0], "speed_percent": 100})
        wait_for(lambda: abs(pendant.state()["joints"][0] + 60) < 0.5, 30, what="J1 at -60")
    with open_pendant_page(browser, pendant, "laptop", init_script=PAD) as page:
        page.wait_for_function(
            "new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame(() => ok(1))))",
            timeout=60_000,
        )
        ready(page, pendant)
        page.evaluate(
            "window.__ends = []; window.__pendant.link.addEventListener('jogended',"
            " (e) => window.__ends.push(e.detail.reason))"
        )

        def why() -> str:  # what ended the page's jogs, and the server's message
            return f"jogs ended: {page.evaluate('window.__ends')}, {pendant.state()['message']}"

        state = pendant.state()
        expected = 22.5 * state["speed_percent"] / 100  # a quarter of 90 deg/s, the override
        _pad(page, connected=True)
        page.wait_for_function(
            "document.getElementById('gamepad-status').textContent.includes('hold RT')",
            timeout=30_000,
        )
        # a stick pushed without the enabling trigger: nothing moves
        _pad(page, axes=[1.0, 0, 0, 0])
        page.wait_for_function(
            "document.getElementById('gamepad-status').textContent.includes('hold RT')",
            timeout=30_000,
        )
        assert pendant.state()["mode"] == "idle"
        # trigger held, left stick X full: J1 + at the full jog speed (measured past the ramp)
        full = _stick_rate(page, pendant, 1.0)
        assert full == pytest.approx(expected, rel=0.2), (full, expected, why())
        # then, in the same jog, pushed about half way (0.575: 50 % past the 0.15 deadzone):
        # the heartbeat carries the new share and J1 slows to about half
        half = _stick_rate(page, pendant, 0.575, full=full)
        assert half == pytest.approx(0.5 * full, rel=0.25), (half, full, why())
        # the trigger let go: the jog stops at once
        _pad(page, buttons={RT: 0.0})
        _idle(pendant)
        # left stick Y pushed up (negative) jogs J2 +
        j2 = pendant.state()["joints"][1]
        _pad(page, axes=[0, -1.0, 0, 0], buttons={RT: 1.0})
        wait_for(lambda: pendant.state()["joints"][1] > j2 + 2, timeout=30, what="J2 +")
        # the gamepad disconnects mid-jog: it stops
        _pad(page, connected=False)
        _idle(pendant)
        # reconnected, jogging, then the tab hides: it stops
        _pad(page, connected=True)
        wait_for(lambda: pendant.state()["mode"] == "jogging", timeout=30, what="jogging again")
        page.evaluate(
            "Object.defineProperty(document, 'hidden', {value: true, configurable: true});"
            "Object.defineProperty(document, 'visibilityState', {value: 'hidden',"
            " configurable: true}); document.dispatchEvent(new Event('visibilitychange'))"
        )
        _idle(pendant)
        page.evaluate(
            "delete document.hidden; delete document.visibilityState;"
            "document.dispatchEvent(new Event('visibilitychange'))"
        )
        _pad(page, axes=[0, 0, 0, 0], buttons={RT: 0.0})
        # B: the E-stop latches
        _pad(page, buttons={B: 1.0})
        wait_for(lambda: pendant.state()["estop"], timeout=30, what="the E-stop from B")
        _pad(page, buttons={B: 0.0})
        with pendant.api("pad-reset") as c:
            c.post("/control", json={"action": "takeover"})
            c.post("/reset", json={})


def test_a_remapped_stick_jogs_what_the_user_chose(browser, pendant):
    with open_pendant_page(browser, pendant, "laptop", init_script=PAD) as page:
        ready(page, pendant)
        page.click("#gamepad-panel summary", force=True)
        page.select_option("[aria-label='Right stick X in Joints']", "4")  # J5 -> J4 wrist roll
        saved = page.evaluate("JSON.parse(localStorage.getItem('armpendant.gamepad')).joint")
        assert saved[2] == "4"
        before = pendant.state()["joints"]
        _pad(page, connected=True, axes=[0, 0, 1.0, 0], buttons={RT: 1.0})
        wait_for(lambda: pendant.state()["joints"][3] > before[3] + 3, timeout=30, what="J4 +")
        assert abs(pendant.state()["joints"][4] - before[4]) < 0.1  # J5 stays
        _pad(page, buttons={RT: 0.0})
        _idle(pendant)
