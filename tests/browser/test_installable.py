"""The installable app (issue 15 item 2): a valid manifest with real icons, a service worker
that keeps the page's own files, a shell that opens and says "offline" when the server is
gone, and no API answer ever served from a cache."""

from __future__ import annotations

import struct

import httpx
import pytest

from tests.conftest import require_tool
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS, VIEWPORTS
from tests.support.server import free_port, start_server


@pytest.fixture
def page_and_server(tmp_path):
    require_tool(CHROMIUM)
    from playwright.sync_api import sync_playwright

    port = free_port()
    srv = start_server(tmp_path, port=port)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        ctx = b.new_context(**VIEWPORTS["phone"])
        page = ctx.new_page()
        try:
            yield page, srv, port
        finally:
            ctx.close()
            b.close()
            srv.stop()


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


def test_the_manifest_is_valid_and_its_icons_are_real(page_and_server):
    page, srv, _ = page_and_server
    page.goto(srv.url + "/")
    cdp = page.context.new_cdp_session(page)
    manifest = cdp.send("Page.getAppManifest")
    assert manifest["errors"] == [], manifest["errors"]
    assert manifest["url"].endswith("/manifest.webmanifest")
    parsed = cdp.send("Page.getAppManifest").get("data", "")
    assert '"display": "fullscreen"' in parsed
    errors = cdp.send("Page.getInstallabilityErrors")["installabilityErrors"]
    assert [e["errorId"] for e in errors if e["errorId"] != "in-incognito"] == []
    r = httpx.get(srv.url + "/manifest.webmanifest")
    assert r.headers["content-type"].startswith("application/manifest+json")
    for icon in r.json()["icons"]:
        got = httpx.get(f"{srv.url}/{icon['src']}")
        assert got.status_code == 200 and got.headers["content-type"] == icon["type"]
        if icon["type"] == "image/png":
            w, h = png_size(got.content)
            assert f"{w}x{h}" == icon["sizes"]


def test_the_shell_opens_offline_and_says_so_and_the_api_is_never_cached(page_and_server):
    page, srv, port = page_and_server
    page.goto(srv.url + "/")
    page.wait_for_function(
        "document.getElementById('socket-status').textContent.includes('online')", timeout=30000
    )
    page.wait_for_function(
        "navigator.serviceWorker.controller !== null", polling=100, timeout=30000
    )
    # the worker has every file the page loaded (the shell list plus the modules it imports)
    page.evaluate(
        """() => new Promise((done) => {
            navigator.serviceWorker.addEventListener('message', (e) => e.data.cached && done());
            const files = performance.getEntriesByType('resource').map((e) => e.name);
            navigator.serviceWorker.controller.postMessage({cache: [...files, location.href]});
        })"""
    )
    page.evaluate("fetch('api/v1/state').then((r) => r.json())")  # an API answer, online
    cached = page.evaluate(
        "caches.open('armpendant-shell-v1').then((c) => c.keys())"
        ".then((ks) => ks.map((k) => new URL(k.url).pathname))"
    )
    assert "/app.js" in cached and "/" in cached
    assert not [u for u in cached if u.startswith(("/api/", "/ws", "/viser/", "/healthz"))]

    srv.stop()  # the server is gone: the workshop PC was switched off
    page.reload()
    page.wait_for_selector("#btn-estop", timeout=30000)  # the pendant's own page, not an error
    assert page.title() == "armpendant"
    page.wait_for_function(
        "document.getElementById('socket-status').textContent.includes('offline')",
        polling=100,
        timeout=30000,
    )
    # an API request offline fails: no stale arm state from a cache
    outcome = page.evaluate("fetch('api/v1/state').then(() => 'answered', () => 'failed')")
    assert outcome == "failed"

    # the server comes back on the same address: the page's files are fetched fresh again
    srv2 = start_server(srv.data.parent, port=port, data=srv.data)
    try:
        page.reload()
        page.wait_for_function(
            "document.getElementById('socket-status').textContent.includes('online')",
            polling=100,
            timeout=30000,
        )
    finally:
        srv2.stop()
