"""The pendant page and its own embedded 3D view act as one client (issue 12 item 6), and that
opens no side door, against a real ``armpendant serve``.

The page's view comes from ``/viser/k/KEY/`` with a key the page got for its client id
(``POST /viser/key``): its sliders move the arm while the page holds control, with no
"Take control" offered. A view without the key, with a made-up key, from a foreign page, or
straight to viser's port carrying a real key still moves nothing.
"""

from __future__ import annotations

import httpx
import pytest
from websockets.exceptions import InvalidStatus

from kinematics import default_robot
from tests.support.server import wait_for
from tests.support.viser_client import ViserClient, view_key

pytestmark = pytest.mark.timeout(180)

J1 = f"J1 {default_robot().joints[0].name}"
PAGE = "web-page-under-test-0001"


def _status(view: ViserClient) -> str:
    return next((t for t in view.markdown_texts() if "control:" in t), "")


def _frames_later(srv, n: int = 25) -> dict:
    seq = srv.state()["seq"]
    return wait_for(lambda: (s := srv.state())["seq"] >= seq + n and s, timeout=10)


def test_the_pages_own_view_moves_the_arm_as_the_page(pendant):
    with pendant.ready_as(PAGE) as page:
        page.headers["X-Client-Name"] = "bench laptop"
        page.get("/state").raise_for_status()
        owner = pendant.state()["control"]["owner"]
        r = view_key(pendant, PAGE, **{"X-Client-Name": "bench laptop"})
        r.raise_for_status()
        key = r.json()["key"]
        assert PAGE not in key and r.json()["path"] == f"/viser/k/{key}/"
        assert httpx.get(f"{pendant.url}/viser/k/{key}/", timeout=5).status_code == 200

        with ViserClient(f"ws://127.0.0.1:{pendant.port}/viser/k/{key}") as view:
            view.wait(lambda c: "control: this page" in _status(c), what="the view is the page's")
            assert not view.element("Take control").get("visible")
            start = pendant.state()["joints"][0]
            view.set_value(J1, start + 20.0)
            wait_for(
                lambda: (
                    abs(pendant.state()["joints"][0] - (start + 20.0)) < 0.2
                    and pendant.state()["mode"] == "idle"
                ),
                timeout=20,
                what="J1 moved by the page's own view",
            )
            assert pendant.state()["control"]["owner"] == owner  # still the page's control

            # another client takes over: the page's view is refused and offers "Take control",
            # which takes it back for the page (not for a separate "3D view" client)
            with pendant.api("someone-else") as other:
                other.post("/control", json={"action": "takeover"}).raise_for_status()
            view.wait(lambda c: c.element("Take control").get("visible"), what="Take control")
            view.click("Take control")
            wait_for(
                lambda: pendant.state()["control"]["owner"] == owner, what="the page in control"
            )
            view.wait(lambda c: "control: this page" in _status(c), what="back to the page")


def test_no_other_view_gets_the_pages_control(pendant):
    with pendant.ready_as(PAGE):
        key = view_key(pendant, PAGE).json()["key"]
        j1 = pendant.state()["joints"][0]
        opened: list[ViserClient] = []
        refused: dict[str, int] = {}
        attempts = {
            "made-up key": (f"ws://127.0.0.1:{pendant.port}/viser/k/not-a-key", {}),
            "key, foreign page": (
                f"ws://127.0.0.1:{pendant.port}/viser/k/{key}",
                {"origin": "http://evil.example"},
            ),
            "viser's port with the key": (
                f"ws://127.0.0.1:{pendant.viser_port}",
                {"additional_headers": {"X-Armpendant-View": key}},
            ),
        }
        for what, (url, kw) in attempts.items():
            try:
                opened.append(ViserClient(url, **kw))
            except InvalidStatus as exc:
                refused[what] = exc.response.status_code
        assert set(refused) == set(attempts), f"let in: {set(attempts) - set(refused)}"
        assert all(code in (401, 403) for code in refused.values()), refused

        # a view of its own (no key) is the separate "3D view" client: refused, offered
        # "Take control"
        with ViserClient(f"ws://127.0.0.1:{pendant.port}/viser") as plain:
            plain.wait(lambda c: J1 in [e.get("label") for e in c.gui.values()], what="sliders")
            plain.set_value(J1, j1 + 30.0)
            plain.wait(lambda c: c.element("Take control").get("visible"), what="Take control")
            after = _frames_later(pendant)
            assert abs(after["joints"][0] - j1) < 0.05 and after["mode"] == "idle", after

        # no key without the page's id, nor for a foreign page
        assert view_key(pendant, None).status_code == 422
        assert view_key(pendant, PAGE, Origin="http://evil.example").status_code == 403
        # the camera endpoint knows only real keys
        bad = httpx.post(f"{pendant.url}/viser/camera", json={"key": "nope"}, timeout=5)
        assert bad.status_code == 404 and bad.json()["error"]["code"] == "not_found"
        wrong = httpx.post(
            f"{pendant.url}/viser/camera", json={"key": key, "view": "under"}, timeout=5
        )
        assert wrong.status_code == 422 and "front" in wrong.json()["error"]["message"]
