"""Who can reach the 3D view, against real ``armpendant serve`` processes with default options
(issue 10, items 10 and 11).

Item 10: the view moves the arm (its sliders jog it as the client ``3d-view``), so it obeys the
API's rules: a page of another Origin, a client without the token, and anyone going straight
to viser's own port get no scene and move nothing. Each attempt sends viser's own slider
message, and the arm is checked: joint 1 stays where it was; the same message sent through the
relay the right way does move it (so the attempts could have).

Item 11: two pendants on one machine, default options: each one's view shows its own arm and
moves its own arm.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from websockets.exceptions import InvalidStatus

from app.viewer.bridge import CLIENT_NAME
from app.viewer.relay import TOKEN_COOKIE
from kinematics import default_robot
from tests.support.browser import REPO, Pendant
from tests.support.server import free_port, joint_settled_at, wait_for
from tests.support.viser_client import ViserClient

pytestmark = pytest.mark.timeout(180)

J1 = f"J1 {default_robot().joints[0].name}"
TOKEN = "s3cret-token"


def listening_ports(pid: int) -> set[int]:
    """The TCP ports process ``pid`` listens on (Linux /proc), whatever it asked for."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            link = os.readlink(fd)
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A: LISTEN
                ports.add(int(f[1].rsplit(":", 1)[1], 16))
    return ports


def _serve(tmp: Path, *extra: str) -> Pendant:
    """``armpendant serve --serial sim`` with defaults but for --port and --data (and
    ``extra``); its ``viser_port`` is the port the process really listens on besides its own."""
    port = free_port()
    log = tmp / f"serve-{port}.log"
    cmd = [sys.executable, "-m", "app", "serve", "--serial", "sim", "--port", str(port),
           "--data", str(tmp / f"data-{port}"), *extra]  # fmt: skip
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )  # fmt: skip
    srv = Pendant(proc, port, 0, log)

    def up() -> bool:
        if proc.poll() is not None:
            raise RuntimeError(f"serve exited with {proc.returncode}:\n{srv.output()}")
        health = httpx.get(srv.url + "/healthz", timeout=1.0).json()
        return health.get("link") == "connected" and (
            httpx.head(srv.url + "/viser/", timeout=1.0).status_code == 200
        )

    try:
        wait_for(up, timeout=30, interval=0.1, what="pendant server with 3D view")
        others = listening_ports(proc.pid) - {port}
        assert len(others) == 1, f"expected viser's port besides {port}: {others}"
        srv.viser_port = others.pop()
    except BaseException:
        _stop(srv)
        raise
    return srv


def _stop(srv: Pendant) -> None:
    if srv.proc.poll() is None:
        srv.proc.send_signal(signal.SIGINT)
        try:
            srv.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            srv.proc.kill()
            srv.proc.wait(timeout=5)
    out = srv.output()
    assert "Traceback (most recent call last)" not in out, f"serve logged:\n{out[-6000:]}"


@pytest.fixture(scope="module")
def open_pendant(tmp_path_factory) -> Iterator[Pendant]:
    srv = _serve(tmp_path_factory.mktemp("open"))
    yield srv
    _stop(srv)


@pytest.fixture(scope="module")
def token_pendant(tmp_path_factory) -> Iterator[Pendant]:
    srv = _serve(tmp_path_factory.mktemp("token"), "--token", TOKEN)
    yield srv
    _stop(srv)


def _token_headers(token: str | None) -> dict:
    return {"additional_headers": {"Cookie": f"{TOKEN_COOKIE}={token}"}} if token else {}


def _view_in_control(srv: Pendant, token: str | None = None) -> ViserClient:
    """A 3D view through the relay, holding control of the confirmed, idle arm."""
    with srv.api("someone-else") as c:
        if token:
            c.headers["Authorization"] = f"Bearer {token}"
        c.post("/control", json={"action": "takeover"}).raise_for_status()
        c.post("/reset", json={})
        if not srv.state()["confirmed"]:
            c.post("/confirm", json={}).raise_for_status()
    wait_for(lambda: srv.state()["mode"] == "idle", timeout=10, what="mode idle")
    view = ViserClient(f"ws://127.0.0.1:{srv.port}/viser", **_token_headers(token))
    view.wait(lambda c: c.element("Take control").get("visible"), what="Take control offered")
    view.click("Take control")
    wait_for(
        lambda: srv.state()["control"]["owner_name"] == CLIENT_NAME, what="the view in control"
    )
    return view


def _frames_later(srv: Pendant, n: int = 25) -> dict:
    """The state ``n`` state frames (half a second at 50 Hz) from now."""
    seq = srv.state()["seq"]
    return wait_for(lambda: (s := srv.state())["seq"] >= seq + n and s, timeout=10)


def _attempt(url: str, uuid: str, value: float, **kw) -> int | ViserClient:
    """Open the 3D view at ``url`` as viser's page does (its first camera report makes it a
    client whose slider moves count) and drag the J1 slider to ``value``. The refused
    handshake's HTTP status, or the client that was let in (its slider message sent)."""
    try:
        client = ViserClient(url, **kw)
    except InvalidStatus as exc:
        return exc.response.status_code
    client.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})
    return client


def _refused_and_still(srv: Pendant, attempts: list[tuple[str, dict]], uuid: str) -> None:
    j1 = srv.state()["joints"][0]
    results = {what: _attempt(**kw, uuid=uuid, value=j1 + 30.0) for what, kw in attempts}
    try:
        after = _frames_later(srv)
    finally:
        for r in results.values():
            if isinstance(r, ViserClient):
                r.close()
    let_in = [what for what, r in results.items() if isinstance(r, ViserClient)]
    assert not let_in, f"the 3D view let these in: {let_in}"
    assert all(r in (401, 403, 421) for r in results.values()), results
    assert abs(after["joints"][0] - j1) < 0.05 and after["mode"] == "idle", after
    assert after["target"] is None or abs(after["target"][0] - j1) < 0.5, after


def _slider_moves_j1(srv: Pendant, view: ViserClient, to: float) -> None:
    view.set_value(J1, to)
    joint_settled_at(srv, to, f"joint 1 at {to}", timeout=20)


def test_nobody_but_the_pendant_page_reaches_the_view(open_pendant):
    srv = open_pendant
    with _view_in_control(srv) as view:
        uuid = view.uuid(J1)
        direct = f"ws://127.0.0.1:{srv.viser_port}"
        relay = f"ws://127.0.0.1:{srv.port}/viser"
        rebind = f"rebind.example:{srv.port}"
        _refused_and_still(
            srv,
            [
                ("viser's port", {"url": direct}),
                ("viser's port, foreign page", {"url": direct, "origin": "http://evil.example"}),
                (
                    "viser's port, its own origin",
                    {"url": direct, "origin": f"http://127.0.0.1:{srv.viser_port}"},
                ),
                ("relay, foreign page", {"url": relay, "origin": "http://evil.example"}),
                (
                    "relay, rebinding page",
                    {
                        "url": f"ws://{rebind}/viser",
                        "origin": f"http://{rebind}",
                        "sock": socket.create_connection(("127.0.0.1", srv.port), timeout=5),
                    },
                ),
            ],
            uuid,
        )
        page = httpx.get(f"http://127.0.0.1:{srv.viser_port}/")
        assert page.status_code == 403, "viser's own port served its page"
        # the same message, the pendant's way: it moves the arm, so the attempts could have
        start = srv.state()["joints"][0]
        _slider_moves_j1(srv, view, start + 20.0)


def test_a_token_server_view_needs_the_token(token_pendant):
    srv = token_pendant
    with _view_in_control(srv, TOKEN) as view:
        uuid = view.uuid(J1)
        relay = f"ws://127.0.0.1:{srv.port}/viser"
        _refused_and_still(
            srv,
            [
                ("relay, no token", {"url": relay}),
                ("relay, wrong token", {"url": relay, **_token_headers("guess")}),
                (
                    "relay, token in a foreign page",
                    {"url": relay, "origin": "http://evil.example", **_token_headers(TOKEN)},
                ),
                ("viser's port", {"url": f"ws://127.0.0.1:{srv.viser_port}"}),
            ],
            uuid,
        )
        start = srv.state()["joints"][0]
        _slider_moves_j1(srv, view, start - 20.0)


def _status(view: ViserClient) -> str:
    return next((t for t in view.markdown_texts() if "control:" in t), "")


def _shows_tcp(view: ViserClient, srv: Pendant) -> bool:
    p = srv.state()["tcp"]["position"]
    return f"TCP {p[0]:.0f}, {p[1]:.0f}, {p[2]:.0f} mm" in _status(view)


def test_two_pendants_with_default_options_each_show_and_move_their_own_arm(tmp_path):
    a = _serve(tmp_path)
    try:
        b = _serve(tmp_path)
        try:
            _side_by_side(a, b)
        finally:
            _stop(b)
    finally:
        _stop(a)


def _side_by_side(a: Pendant, b: Pendant) -> None:
    assert a.viser_port != b.viser_port
    with a.ready_as("lab-a") as api_a:
        api_a.post("/move", json={"joints": [30, 0, 0, 0, 0]}).raise_for_status()
        wait_for(
            lambda: abs(a.state()["joints"][0] - 30) < 0.2 and a.state()["mode"] == "idle",
            timeout=20,
            what="A's joint 1 at 30",
        )
    assert abs(b.state()["joints"][0]) < 0.05
    with (
        ViserClient(f"ws://127.0.0.1:{a.port}/viser") as view_a,
        _view_in_control(b) as view_b,
    ):
        view_a.wait(lambda c: abs(c.element(J1)["value"] - 30) < 0.6, what="A's view: J1 at 30")
        view_a.wait(lambda c: _shows_tcp(c, a), what="A's view shows A's TCP")
        view_b.wait(lambda c: abs(c.element(J1)["value"]) < 0.6, what="B's view: J1 at 0")
        view_b.wait(lambda c: _shows_tcp(c, b), what="B's view shows B's TCP")
        assert a.state()["tcp"]["position"][1] > 100 > abs(b.state()["tcp"]["position"][1])

        _slider_moves_j1(b, view_b, -25.0)  # B's slider moves B ...
        assert abs(a.state()["joints"][0] - 30) < 0.05  # ... not A
        view_b.wait(lambda c: _shows_tcp(c, b), what="B's view shows B's new TCP")
