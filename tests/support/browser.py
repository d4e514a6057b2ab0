"""The pendant in a real browser: a real ``armpendant serve`` (sim arm, 3D view on) and Debian's
chromium driven headless by Playwright (no browser download; WebGL through SwiftShader)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from tests.support.server import free_port, wait_for

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEW3D_ACTION_TIMEOUT_MS = 90_000  # Playwright's own default is 30 s
VIEWPORTS = {
    "phone": {
        "viewport": {"width": 390, "height": 844},
        # 1, not a phone's 2-3: WebGL is software-rendered here and 4x the pixels starves
        # the (shared, 2-CPU) machine; the layout under test is the same.
        "device_scale_factor": 1,
        "is_mobile": True,
        "has_touch": True,
    },
    "laptop": {"viewport": {"width": 1366, "height": 820}},
}


@dataclass
class Pendant:
    proc: subprocess.Popen
    port: int
    viser_port: int
    log: Path

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def state(self) -> dict:
        return httpx.get(self.url + "/api/v1/state", timeout=5.0).json()

    def api(self, client_id: str = "test-helper") -> httpx.Client:
        return httpx.Client(
            base_url=self.url + "/api/v1", headers={"X-Client-Id": client_id}, timeout=10.0
        )

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    @contextmanager
    def ready_as(self, client_id: str) -> Iterator[httpx.Client]:
        """``client_id`` takes control, clears any E-stop, confirms the pose, waits for idle;
        gives its API client."""
        with self.api(client_id) as c:
            c.post("/control", json={"action": "takeover"}).raise_for_status()
            c.post("/reset", json={})
            if not self.state()["confirmed"]:
                c.post("/confirm", json={}).raise_for_status()
            wait_for(lambda: self.state()["mode"] == "idle", timeout=10, what="mode idle")
            yield c


@contextmanager
def serve(tmp: Path, port: int | None = None, serial: str = "sim") -> Iterator[Pendant]:
    """Run ``armpendant serve`` with its data under ``tmp`` until the block ends (on
    ``serial``: the built-in simulated arm, or a pty such as a ``start_pty_sim`` one)."""
    port, viser_port = port or free_port(), free_port()
    tmp.mkdir(parents=True, exist_ok=True)
    log = tmp / "serve.log"
    cmd = [
        sys.executable, "-m", "app", "serve", "--serial", serial, "--port", str(port),
        "--viser-port", str(viser_port), "--data", str(tmp / "data"),
        "--control-grace-s", "600",  # ready_as() holds control by REST, with no socket
    ]  # fmt: skip
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )  # fmt: skip
    srv = Pendant(proc, port, viser_port, log)

    def up() -> bool:
        if proc.poll() is not None:
            raise RuntimeError(f"serve exited with {proc.returncode}:\n{srv.output()}")
        r = httpx.get(srv.url + "/healthz", timeout=1.0)
        viewer = httpx.head(srv.url + "/viser/", timeout=1.0)
        return r.json().get("link") == "connected" and viewer.status_code == 200

    try:
        # a loaded 2-core machine can take over 30 s to import and start the server
        wait_for(up, timeout=120, interval=0.1, what="pendant server with 3D view")
        yield srv
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    out = srv.output()
    assert "Traceback (most recent call last)" not in out, f"serve logged:\n{out[-6000:]}"


HIDE_3D_VIEW = "localStorage.setItem('armpendant.view3d', 'off')"


def view_context(browser, **options):
    """A browser context for pages whose 3D view draws (the pendant page with its view, or
    viser's own page). A click waits for two animation frames with the button's box
    unchanged, and the software-rendered view holds frames back for over 30 s under load:
    its actions get VIEW3D_ACTION_TIMEOUT_MS, not Playwright's 30 s."""
    ctx = browser.new_context(**options)
    ctx.set_default_timeout(VIEW3D_ACTION_TIMEOUT_MS)
    return ctx


@contextmanager
def open_pendant_page(
    browser, pendant: Pendant, viewport: str, init_script: str | None = None, *,
    view3d: bool = False,
):  # fmt: skip
    """The pendant page at ``viewport``, online and linked; fails on any page error.
    ``init_script`` runs in the page before its own scripts (a stubbed browser API).

    The 3D view is hidden (as its "Hide 3D" button leaves it) unless ``view3d``: it is
    software-rendered here, and drawing it made a test of the page's buttons take 3-10 s per
    screenshot. The tests of the view, and the main jog test, keep it."""
    if view3d:
        ctx = view_context(browser, **VIEWPORTS[viewport])
    else:
        ctx = browser.new_context(**VIEWPORTS[viewport])
        ctx.add_init_script(HIDE_3D_VIEW)
    if init_script:
        ctx.add_init_script(init_script)
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(f"{e}\n{e.stack}"))
    pg.goto(pendant.url + "/")
    for what in ("'socket-status').textContent.includes('online')",
                 "'link-status').textContent.includes('connected')"):  # fmt: skip
        pg.wait_for_function(f"document.getElementById({what}", polling=100, timeout=30000)
    pg.viewport_name = viewport
    try:
        yield pg
    finally:
        ctx.close()
    assert not errors, f"page errors: {errors}"


def ready(page, pendant: Pendant) -> None:
    """Hold control, clear any E-stop, confirm the power-up pose: mode idle."""
    page.evaluate(
        "fetch('api/v1/control', {method: 'POST', headers: {'Content-Type': 'application/json',"
        " 'X-Client-Id': window.__pendant.identity.id}, body: '{\"action\": \"takeover\"}'})"
    )
    page.wait_for_function(
        "document.getElementById('control-status').textContent === 'control: you'",
        polling=100,
        timeout=10000,
    )
    # force: Playwright's "stable" check needs two animation frames with the same box, and
    # on a loaded 2-core machine the software-rendered 3D view can starve them for > 30 s
    if pendant.state()["estop"]:
        page.locator("#btn-reset").wait_for(state="visible")
        page.click("#btn-reset", force=True)
    from playwright.sync_api import Error as PlaywrightError

    for _ in range(3):  # the bar can go between seeing it and the tap (a link blip hides it)
        if pendant.state()["confirmed"]:
            break
        try:
            page.locator("#btn-confirm").wait_for(state="visible", timeout=30000)
            page.click("#btn-confirm", force=True, timeout=10000)
            wait_for(lambda: pendant.state()["confirmed"], timeout=10, what="pose confirmed")
        except (PlaywrightError, AssertionError):
            continue
    wait_for(lambda: pendant.state()["mode"] == "idle", timeout=10, what="mode idle")


def element_png(page, selector: str, path: Path | None = None, timeout: float = 120_000) -> bytes:
    """A PNG of the element at ``selector`` as the person sees it (page pixels).

    Not ``locator.screenshot()``: that waits for the element to be "stable", two animation
    frames with the same box, and on a loaded 2-core machine the software-rendered 3D view
    holds frames back for over 30 s. A page screenshot clipped to the box has no such wait."""
    loc = page.locator(selector).first
    loc.wait_for(state="visible", timeout=timeout)
    loc.evaluate("el => el.scrollIntoView({block: 'nearest', inline: 'nearest'})")
    box = loc.bounding_box()
    assert box and box["width"] > 0 and box["height"] > 0, f"{selector} has no box: {box}"
    png = page.screenshot(clip=box, timeout=timeout)
    if path is not None:
        Path(path).write_bytes(png)
    return png


class Finger:
    """Press and release like a person: a real touch on the phone, the mouse on the laptop."""

    def __init__(self, page, touch: bool) -> None:
        self.page = page
        self.touch = touch
        self.cdp = page.context.new_cdp_session(page) if touch else None

    def _centre(self, locator):
        box = locator.bounding_box()
        assert box, "button not on screen"
        return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2

    def down(self, locator) -> None:
        locator.scroll_into_view_if_needed()
        x, y = self._centre(locator)
        if self.touch:
            pt = [{"x": x, "y": y, "id": 1}]
            self.cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": pt})
        else:
            self.page.mouse.move(x, y)
            self.page.mouse.down()

    def up(self) -> None:
        if self.touch:
            self.cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
        else:
            self.page.mouse.up()

    def slide_off(self, locator) -> None:
        """Move off the button while still pressed (the pointer leaves it)."""
        _, y = self._centre(locator)
        x2 = locator.bounding_box()["x"] - 30
        if self.touch:
            pt = [{"x": x2, "y": y, "id": 1}]
            self.cdp.send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": pt})
        else:
            self.page.mouse.move(x2, y, steps=4)
