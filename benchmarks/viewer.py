"""3D view benchmark: is the jog heartbeat on time while the arm is drawn?

Setup: ``armpendant serve --serial sim`` with the 3D view, Debian's chromium headless with
software WebGL (SwiftShader: the slow case the page must survive), the pendant page at a
laptop viewport with the 3D view embedded and drawing. A J1 hold jog runs for ``--seconds``.

Measured in the same run, each with the page's embedded view (frame cap and low DPR under
software WebGL) and with the view uncapped (``fps=60``, full DPR: the peer):
- the heartbeat intervals as the socket worker sends them (what the server sees; target
  100 ms). Since issue 27 each heartbeat is one tick of the page's main thread (the worker
  no longer beats on its own: a hung page must not keep a jog alive), so these are the main
  thread's tick gaps as the worker forwards them;
- a second main-thread ``setInterval(100)`` in the same page (how responsive the page is).
Floor (the page as shipped): max gap < 400 ms, with margin under the server's 500 ms
deadman (a gap of 500 ms stops the jog, as it must: the page could not have seen the finger
lift meanwhile). Printed: the ratios of the main-thread timer's
p99 gap to the worker's, and of the main-thread p99 with the uncapped view to the default.

Run: ``.venv/bin/python benchmarks/viewer.py [--seconds 4]``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS  # noqa: E402
from tests.server.conftest import free_port, wait_for  # noqa: E402

PEER_JS = """() => { window.__peer = []; let last = performance.now();
  window.__peerTimer = setInterval(() => { const t = performance.now();
    window.__peer.push(t - last); last = t; }, 100); }"""


def _start(tmp: Path) -> tuple[subprocess.Popen, str]:
    port, vport = free_port(), free_port()
    cmd = [sys.executable, "-m", "app", "serve", "--serial", "sim", "--port", str(port),
           "--viser-port", str(vport), "--data", str(tmp / "data")]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    wait_for(lambda: httpx.get(url + "/healthz").json()["link"] == "connected", timeout=30)
    return proc, url


def _figures(gaps) -> dict:
    g = np.asarray(gaps, dtype=float)
    return {"n": len(g), "p50": np.percentile(g, 50), "p99": np.percentile(g, 99), "max": g.max()}


def _hold(page, seconds: float) -> tuple[dict, dict]:
    """Hold J1 (alternating direction) for ``seconds``; (worker gaps, main-thread gaps)."""
    j1 = page.evaluate("window.__pendant.state.joints[0]")
    name = "J1 base minus" if j1 > 0 else "J1 base plus"
    box = page.get_by_role("button", name=name).bounding_box()
    page.mouse.move(box["x"] + 10, box["y"] + 10)
    page.evaluate("window.__pendant.link.resetStats()")
    page.evaluate(PEER_JS)
    page.mouse.down()
    time.sleep(seconds)  # the measurement window itself
    stats = page.evaluate("window.__pendant.link.stats()")
    peer = page.evaluate("() => { clearInterval(window.__peerTimer); return window.__peer; }")
    page.mouse.up()
    page.wait_for_function("window.__pendant.state.mode !== 'jogging'", timeout=10000)
    return _figures(stats["gaps"]), _figures(peer)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        proc, url = _start(Path(tmp))
        try:
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
                page = b.new_page(viewport={"width": 1366, "height": 820})
                page.goto(url + "/")
                page.frame_locator("#viewer").locator("canvas").first.wait_for(timeout=30000)
                page.click("#btn-confirm")
                wait_for(lambda: httpx.get(url + "/api/v1/state").json()["mode"] == "idle")
                default_src = page.evaluate("document.getElementById('viewer').src")
                rows = []
                for name, src in (("uncapped view (peer)", "viser/?embed=1&fps=60"),
                                  ("page default", default_src)):  # fmt: skip
                    page.evaluate(f"document.getElementById('viewer').src = '{src}'")
                    page.frame_locator("#viewer").locator("canvas").first.wait_for(timeout=30000)
                    time.sleep(5)  # let the view connect and draw
                    rows.append((name, _hold(page, args.seconds)))
                rows.reverse()
                b.close()
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=10)
    print(f"jog heartbeat while the 3D view renders (software WebGL), {args.seconds:g} s holds")
    print("| 3D view | sender | n | p50 ms | p99 ms | max ms |")
    print("|---|---|---|---|---|---|")
    for view, (w, m) in rows:
        for name, f in (("Web Worker (used)", w), ("main-thread setInterval", m)):
            print(f"| {view} | {name} | {f['n']} | {f['p50']:.0f} | {f['p99']:.0f} | "
                  f"{f['max']:.0f} |")  # fmt: skip
    (_, (w_def, m_def)), (_, (_, m_peer)) = rows
    print(f"main-thread p99 / worker p99 (page default): {m_def['p99'] / w_def['p99']:.1f}x")
    print(f"main-thread p99, uncapped view / page default: {m_peer['p99'] / m_def['p99']:.1f}x")
    ok = w_def["max"] < 400
    print("floor (page default: worker max gap < 400 ms):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
