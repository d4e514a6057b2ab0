"""The 3D view frames the arm at every size and aspect, and its camera buttons work (issue 12
item 5), in real headless chromium against a real ``armpendant serve``.

The view opens framed on the arm as it stands (its pose, not its whole reach) and fills a
quarter of the view's height or more at every size (issue 27 item 6). At each size the arm is
put at a pose near the edge of its reach (pointing at the default camera), the view is reset,
and the test checks it where it is drawn: the canvas's pixels of the links' colour
exist, span a fair part of the canvas and none touch its border; and the arm's points,
projected with the camera the server says the page's view has (``GET /viser/camera``), fall
inside the canvas. A phone on its side shows every jog button and the E-stop without
scrolling. The screenshots are kept under artifacts/.
"""

from __future__ import annotations

import contextlib
import io

import httpx
import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from app.viewer.scene import SOLID
from kinematics import default_robot
from tests.support.browser import ready, view_context
from tests.support.server import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]

TOUCH = {"device_scale_factor": 1, "is_mobile": True, "has_touch": True}
SIZES = {
    "360x640": {"viewport": {"width": 360, "height": 640}, **TOUCH},
    "390x844": {"viewport": {"width": 390, "height": 844}, **TOUCH},
    "844x390": {"viewport": {"width": 844, "height": 390}, **TOUCH},
    "768x1024": {"viewport": {"width": 768, "height": 1024}, **TOUCH},
    "1366x820": {"viewport": {"width": 1366, "height": 820}},
    "1920x1080": {"viewport": {"width": 1920, "height": 1080}},
}
# Near the edge of the reach, pointing at the default camera (the arm at its largest there).
FAR = [-90.0, -60.0, 90.0, -60.0, -90.0]
ROBOT = default_robot()
GIZMO_PX = 40  # viser's orientation gizmo: within this many pixels of the bottom-left corner


@contextlib.contextmanager
def _page(browser, pendant, size: str):
    ctx = view_context(browser, **SIZES[size])
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(pendant.url + "/")
    pg.wait_for_function(
        "document.getElementById('link-status').textContent.includes('connected')",
        polling=100,
        timeout=30000,
    )
    try:
        yield pg
    finally:
        ctx.close()
    assert not errors, f"page errors: {errors}"


def _view_key(page) -> str:
    page.wait_for_function("window.__pendant.view() && window.__pendant.view().key", timeout=30000)
    return page.evaluate("window.__pendant.view().key")


def _cameras(pendant, key: str) -> list[dict]:
    r = httpx.get(f"{pendant.url}/viser/camera", params={"key": key}, timeout=5)
    r.raise_for_status()
    return r.json()["views"]


def _canvas_box(page) -> dict:
    box = page.frame_locator("#viewer").locator("canvas").first.bounding_box()
    assert box and box["width"] > 50 and box["height"] > 50, f"no 3D canvas: {box}"
    return box


def _canvas_pixels(page) -> np.ndarray:
    """The canvas as the person sees it (page pixels, overlays included), RGB."""
    box = _canvas_box(page)
    png = page.screenshot(clip=box, timeout=120000)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _arm_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the links' orange (SOLID, lit or shaded): red well above green well above
    blue. Not the grid (grey), the TCP axes or gizmo (pure red, green, blue), the page, nor
    viser's orientation gizmo in the bottom-left corner (where its red and green axes meet,
    they blend to the same orange)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    assert SOLID[0] - SOLID[1] > 60 and SOLID[1] - SOLID[2] > 60  # the test's premise
    mask = (r > 110) & (r - g > 45) & (g - b > 35)
    h = mask.shape[0]
    mask[h - GIZMO_PX :, :GIZMO_PX] = False
    return mask


def _dismiss_notice(page) -> None:
    """Headless chromium renders WebGL in software; viser says so in a notification (with an
    orange bar): close it as a person would."""
    frame = page.frame_locator("#viewer")
    frame.locator("canvas").first.wait_for(state="visible", timeout=30000)
    with contextlib.suppress(PlaywrightTimeout):
        frame.locator(".mantine-Notification-root").first.wait_for(timeout=15000)
        frame.locator(".mantine-Notification-closeButton").first.click(timeout=10000, force=True)
        frame.locator(".mantine-Notification-root").first.wait_for(state="detached", timeout=10000)


def _project(cam: dict, points: np.ndarray) -> np.ndarray:
    """Canvas pixel coordinates (x right, y down) of world points (metres) for viser's
    perspective camera (vertical field of view, up +z)."""
    eye, at = np.asarray(cam["position"]), np.asarray(cam["look_at"])
    w, h = cam["canvas"]
    f = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    v = points - eye
    z = v @ f
    assert np.all(z > 0), "part of the arm is behind the camera"
    t = np.tan(np.radians(cam["fov_deg"]) / 2)
    x = (v @ right) / z / (t * w / h)
    y = (v @ up) / z / t
    return np.stack([(x + 1) * w / 2, (1 - y) * h / 2], axis=1)


def _arm_points(q) -> np.ndarray:
    F = ROBOT.link_frames(np.asarray(q, dtype=float))
    tcp = F[-1]
    tip = tcp[:3, 3] + tcp[:3, 2] * 40.0  # the fingers' tips
    return np.vstack([F[:, :3, 3], tip]) / 1000.0


def _at_pose(page, pendant, q) -> None:
    """The arm at ``q``, idle. The pose is this test's stage, not its subject: a move cut
    short (the simulated link dropping for a moment on a busy machine, which also asks for
    the pose to be confirmed again) is sent again, up to three times, saying why."""

    def there() -> bool:
        s = pendant.state()
        return np.max(np.abs(np.asarray(s["joints"]) - q)) < 0.5 and s["mode"] == "idle"

    tries = []
    for _ in range(3):
        try:
            ready(page, pendant)
        except AssertionError as exc:  # (not idle yet: a first confirm on a fresh arm)
            tries.append(("not ready", str(exc)[:120]))
            continue
        if there():
            return
        me = page.evaluate("window.__pendant.identity.id")
        with pendant.api(me) as c:
            r = c.post("/move", json={"joints": q, "speed_percent": 100})
        tries.append((r.status_code, pendant.state()["message"]))
        if r.status_code == 200:
            try:
                wait_for(there, timeout=30, what=f"the arm at {q}")
                return
            except AssertionError:
                tries.append(("not there", pendant.state()["message"]))
    raise AssertionError(f"the arm never got to {q}: {tries}")


def _arm_inside(
    page, pendant, what: str, artifacts_dir, name: str, span: float = 0.18
) -> np.ndarray:
    """Wait until the arm's pixels are drawn, span at least ``span`` of the canvas's width or
    height and none touch its border; keep the screenshot. The mask."""
    seen = {}

    def drawn():
        if page.locator("#confirm-bar").is_visible():
            # the confirm bar floats over the view, its border orange: on this busy machine
            # the simulated link can drop for a moment, and the pose needs confirming again
            ready(page, pendant)
            return False
        rgb = _canvas_pixels(page)
        mask = _arm_mask(rgb)
        seen.update(rgb=rgb, mask=mask)
        if mask.sum() < 40:
            return False
        ys, xs = np.nonzero(mask)
        h, w = mask.shape
        seen["bbox"] = (xs.min(), ys.min(), xs.max(), ys.max(), w, h)
        inside = xs.min() > 3 and ys.min() > 3 and xs.max() < w - 4 and ys.max() < h - 4
        spans = max((xs.max() - xs.min()) / w, (ys.max() - ys.min()) / h)
        return inside and spans > span

    try:
        wait_for(drawn, timeout=45, interval=0.5, what=f"the arm inside the 3D view ({what})")
    finally:
        if "rgb" in seen:
            Image.fromarray(seen["rgb"].astype(np.uint8)).save(artifacts_dir / name)
    return seen["mask"]


@pytest.mark.parametrize("size", list(SIZES))
def test_the_arm_is_inside_the_view_at_every_size(browser, pendant, artifacts_dir, size):
    with _page(browser, pendant, size) as page:
        key = _view_key(page)
        _at_pose(page, pendant, FAR)
        _dismiss_notice(page)
        # the view opened framed on the arm where it stood; Reset frames it where it is now
        page.locator("#viewer-view").click()
        page.locator("#viewer-views [data-view='default']").click()
        _arm_inside(page, pendant, size, artifacts_dir, f"viewer-frame-{size}.png")

        # the server's camera for this page's own view: every point of the arm projects
        # inside the canvas it reports, and that canvas is the one on the page
        cams = wait_for(lambda: _cameras(pendant, key), timeout=10, what="the view's camera")
        assert len(cams) == 1, cams
        cam = cams[0]
        box = _canvas_box(page)
        # (in drawing pixels: the page may ask for fewer than CSS pixels on software WebGL)
        aspect = cam["canvas"][0] / cam["canvas"][1]
        assert abs(aspect - box["width"] / box["height"]) < 0.03 * aspect, (cam, box)
        uv = _project(cam, _arm_points(pendant.state()["joints"]))
        w, h = cam["canvas"]
        assert np.all((uv[:, 0] > 0) & (uv[:, 0] < w) & (uv[:, 1] > 0) & (uv[:, 1] < h)), uv
        page.screenshot(path=str(artifacts_dir / f"viewer-page-{size}.png"), timeout=120000)


@pytest.mark.parametrize("size", list(SIZES))
def test_the_arm_fills_a_quarter_of_the_view_height(browser, pendant, artifacts_dir, size):
    """Issue 27 item 6: the view opens framed on the arm as it stands (not its whole reach):
    the links' pixels span at least a quarter of the 3D view's height, none touch its border,
    and every point of the arm projects inside the canvas the server says the view has.
    The arm stands at home, as a person opening the page first sees it."""
    home = [float(v) for v in ROBOT.home]

    def at_home() -> bool:
        s = pendant.state()
        return np.max(np.abs(np.asarray(s["joints"]) - home)) < 0.5 and s["mode"] == "idle"

    if not at_home():  # (an earlier test of this module left it elsewhere)
        with pendant.ready_as("frame-test") as c:
            c.post("/move", json={"joints": home, "speed_percent": 100}).raise_for_status()
            wait_for(at_home, timeout=30, what="the arm at home")
    with _page(browser, pendant, size) as page:
        key = _view_key(page)
        ready(page, pendant)  # the confirm bar (orange-bordered) floats over the view's top
        wait_for(lambda: _cameras(pendant, key), timeout=30, what="the view connected")
        _dismiss_notice(page)
        seen: dict = {}

        def framed() -> bool:
            rgb = _canvas_pixels(page)
            mask = _arm_mask(rgb)
            seen["rgb"] = rgb
            if mask.sum() < 40:
                return False
            ys, xs = np.nonzero(mask)
            h, w = mask.shape
            seen["height"] = (ys.max() - ys.min() + 1) / h
            seen["inside"] = xs.min() > 3 and ys.min() > 3 and xs.max() < w - 4 and ys.max() < h - 4
            return seen["inside"] and seen["height"] >= 0.25

        try:
            wait_for(framed, timeout=60, interval=0.5, what=f"the arm framed at {size}: {seen}")
        finally:
            if "rgb" in seen:
                shot = artifacts_dir / f"viewer-fill-{size}.png"
                Image.fromarray(seen["rgb"].astype(np.uint8)).save(shot)
            print(f"arm height / view height at {size}: {seen.get('height', 0):.3f}")
        cams = _cameras(pendant, key)
        assert len(cams) == 1, cams
        uv = _project(cams[0], _arm_points(pendant.state()["joints"]))
        w, h = cams[0]["canvas"]
        assert np.all((uv[:, 0] > 0) & (uv[:, 0] < w) & (uv[:, 1] > 0) & (uv[:, 1] < h)), uv


def test_phone_on_its_side_shows_the_jog_controls_and_the_estop(browser, pendant, artifacts_dir):
    with _page(browser, pendant, "844x390") as page:
        ready(page, pendant)
        vw, vh = 844, 390
        assert page.evaluate("document.scrollingElement.scrollTop") == 0
        buttons = {
            f"J{i + 1} {'plus' if d > 0 else 'minus'}": page.locator(
                f".jog-btn[data-axis='{i + 1}'][data-dir='{d}']"
            )
            for i in range(len(ROBOT.joints))
            for d in (-1, 1)
        }
        buttons["E-stop"] = page.locator("#btn-estop")
        for label, loc in buttons.items():
            b = loc.bounding_box()
            assert b, f"{label}: not on the page"
            assert b["x"] >= 0 and b["y"] >= 0, f"{label} off screen: {b}"
            assert b["x"] + b["width"] <= vw and b["y"] + b["height"] <= vh, f"{label}: {b}"
            assert b["height"] >= 44 and b["width"] >= 44, f"{label} too small: {b}"
        # nothing scrolled to get there: the controls' own pane is at its top too
        assert page.evaluate("document.querySelector('.layout').scrollTop") == 0
        # a tap on "J5 plus" (the lowest) steps J5, and the E-stop is not touched
        page.locator("[data-jogmode='step']").tap()
        j5 = pendant.state()["joints"][4]
        buttons["J5 plus"].tap()
        wait_for(
            lambda: pendant.state()["joints"][4] > j5 + 2 and pendant.state()["mode"] == "idle",
            timeout=30,
            what="J5 stepped",
        )
        assert not pendant.state()["estop"]
        page.locator("[data-jogmode='hold']").tap()
        page.screenshot(path=str(artifacts_dir / "viewer-landscape-controls.png"), timeout=120000)


def _direction(pendant, key: str) -> np.ndarray:
    return np.asarray(_cameras(pendant, key)[0]["direction"])


def test_view_buttons_and_reset_frame_the_arm_from_each_side(browser, pendant, artifacts_dir):
    from app.viewer.camera import PRESETS

    def unit(v):
        v = np.asarray(v, dtype=float)
        return v / np.linalg.norm(v)

    with _page(browser, pendant, "390x844") as page:
        key = _view_key(page)
        _at_pose(page, pendant, [35.0, 0.0, 0.0, 0.0, 0.0])  # not end on from the front
        _dismiss_notice(page)
        wait_for(lambda: _cameras(pendant, key), timeout=30, what="the view connected")
        for label, preset in (("Top", "top"), ("Side", "side"), ("Front", "front")):
            page.locator("#viewer-view").tap()
            page.locator(f"#viewer-views [data-view='{preset}']").tap()
            wait_for(
                lambda p=preset: unit(PRESETS[p]) @ _direction(pendant, key) > 0.999,
                timeout=30,
                what=f"the camera looking from the {preset}",
            )
            shot = f"viewer-preset-{label.lower()}.png"
            _arm_inside(page, pendant, label, artifacts_dir, shot, span=0.1)

        # a finger drag on the view orbits it; Reset brings the framing back
        box = _canvas_box(page)
        before = _direction(pendant, key)
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx + 90, cy + 30, steps=8)
        page.mouse.up()
        wait_for(
            lambda: before @ _direction(pendant, key) < 0.99, timeout=30, what="the view orbited"
        )
        page.locator("#viewer-view").tap()
        page.locator("#viewer-views [data-view='default']").tap()
        wait_for(
            lambda: unit(PRESETS["default"]) @ _direction(pendant, key) > 0.999,
            timeout=30,
            what="the view reset",
        )
        _arm_inside(page, pendant, "reset", artifacts_dir, "viewer-preset-reset.png")


def test_hide_the_3d_view_and_show_it_again(browser, pendant, artifacts_dir):
    """The camera menu's "Hide 3D" unloads the view (the server sees it go) and leaves one
    line with "Show 3D view"; the choice outlives a reload; "Show 3D view" brings a connected,
    drawn view back."""
    with _page(browser, pendant, "390x844") as page:
        ready(page, pendant)  # the bar asking to confirm the pose sits over the view's top
        key = _view_key(page)
        wait_for(lambda: _cameras(pendant, key), timeout=30, what="the view connected")
        tall = page.locator(".viewer-frame-wrap").bounding_box()["height"]
        page.locator("#viewer-view").tap()
        page.locator("#viewer-hide").tap()
        wait_for(lambda: not _cameras(pendant, key), timeout=30, what="the view disconnected")
        show = page.locator("#viewer-show")
        assert show.is_visible() and page.locator("#viewer").is_hidden()
        for gone in ("#viewer-view", "#viewer-views", "#viewer-full"):
            assert page.locator(gone).is_hidden(), f"{gone} shown over a hidden view"
        b = show.bounding_box()
        assert b["height"] >= 44 and b["width"] >= 44, b
        short = page.locator(".viewer-frame-wrap").bounding_box()["height"]
        assert short < 80 < tall, (short, tall)
        page.screenshot(path=str(artifacts_dir / "viewer-hidden-phone.png"), timeout=120000)

        page.reload()
        page.wait_for_function(
            "document.getElementById('link-status').textContent.includes('connected')",
            polling=100, timeout=30000,
        )  # fmt: skip
        assert show.is_visible(), "the view came back after a reload"
        assert not page.evaluate("document.getElementById('viewer').src.includes('/viser/')")

        show.tap()
        key2 = _view_key(page)
        wait_for(lambda: _cameras(pendant, key2), timeout=30, what="the view back")
        page.frame_locator("#viewer").locator("canvas").first.wait_for(timeout=60000)
        assert show.is_hidden() and page.locator("#viewer-view").is_visible()
        assert page.locator("#viewer-views").is_hidden(), "the camera menu opened by itself"
        assert page.evaluate("localStorage.getItem('armpendant.view3d')") is None
