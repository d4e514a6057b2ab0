"""DNS rebinding (issue 10, item 13): a page of ``rebind.example`` whose name now resolves to
127.0.0.1 sends ``Host: rebind.example:PORT`` and a matching ``Origin``. Only the names the
server is reachable by (localhost, IP addresses, ``--allow-host``) are served, on HTTP and on
every WebSocket, against a real ``armpendant serve``."""

from __future__ import annotations

import socket

import httpx
import pytest
import websockets.sync.client as wsc
from websockets.exceptions import InvalidStatus

from app.server import cli
from tests.support.server import parse_serve_args as parse

REBIND = "rebind.example"


@pytest.mark.parametrize(
    ("header", "ok"),
    [
        ("localhost:8000", True),
        ("LOCALHOST", True),
        ("localhost.:8000", True),
        ("127.0.0.1:8000", True),
        ("127.7.7.7", True),
        ("[::1]:8000", True),
        ("192.168.1.20:8000", True),  # an IP literal: a browser connected to that address
        ("pendant.lab:9000", True),  # given with --allow-host, any port (docker -p 9000:8000)
        ("rebind.example:8000", False),
        ("evil.localhost:8000", False),
        ("localhost.rebind.example", False),
        ("localhost:80x", False),
        ("localhost:8000, rebind.example:8000", False),  # two Host headers
        ("", False),
        (None, True),  # no Host at all: not a browser
    ],
)
def test_host_names_accepted(header, ok):
    from app.server.security import host_allowed, host_names

    assert host_allowed(header, host_names("127.0.0.1", ["Pendant.Lab"])) is ok


def _rebinding(port: int) -> dict:
    return {"Host": f"{REBIND}:{port}", "Origin": f"http://{REBIND}:{port}", "X-Client-Id": "page"}


def _refused(r: httpx.Response) -> None:
    assert r.status_code == 421, r.text
    err = r.json()["error"]
    assert err["code"] == "host_not_allowed" and "--allow-host" in err["message"]
    assert err["allowed"]["hosts"] == ["localhost"] and err["allowed"]["ip_addresses"] is True


def _ws_as(host: str, port: int, origin: str):
    """A WebSocket to /api/v1/ws on 127.0.0.1 that names ``host`` in its Host header."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    return wsc.connect(f"ws://{host}/api/v1/ws", sock=sock, origin=origin, open_timeout=5)


def test_a_rebinding_page_is_refused_on_http_and_websocket(server):
    port = server.port
    for method, path, body in [
        ("POST", "/api/v1/control", {"action": "takeover"}),
        ("POST", "/api/v1/confirm", {}),
        ("GET", "/api/v1/state", None),  # reading is refused too: it is another site's page
        ("GET", "/", None),
        ("GET", "/healthz", None),
    ]:
        _refused(httpx.request(method, server.url + path, json=body, headers=_rebinding(port)))
    assert server.state()["control"]["owner"] is None  # the takeover did not happen
    # E-stop is accepted from anyone, always (a page of another Origin too): at worst a stop
    r = httpx.post(server.url + "/api/v1/estop", headers=_rebinding(port))
    assert r.status_code == 200 and server.state()["estop"] is True
    assert server.state()["control"]["owner"] is None

    with pytest.raises(InvalidStatus) as refused:
        _ws_as(f"{REBIND}:{port}", port, f"http://{REBIND}:{port}")
    assert refused.value.response.status_code == 421
    assert b"host_not_allowed" in refused.value.response.body

    # the names the server is reachable by still work, with the same Origin rule
    for host in (f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}", "localhost"):
        own = {"Host": host, "Origin": f"http://{host}", "X-Client-Id": "own"}
        r = httpx.get(server.url + "/healthz", headers=own)
        assert r.status_code == 200, (host, r.text)
        assert httpx.post(server.url + "/api/v1/stop", headers=own).status_code == 200
    with _ws_as(f"localhost:{port}", port, f"http://localhost:{port}") as ws:
        ws.send('{"type": "hello", "client_id": "own"}')
        assert ws.recv(timeout=5)


def test_allow_host_adds_a_name(server_factory):
    srv = server_factory("--allow-host", "pendant.lab", "--allow-host", "Arm2.lab:8000")
    headers = {"Host": f"pendant.lab:{srv.port}", "Origin": f"http://pendant.lab:{srv.port}"}
    r = httpx.post(
        srv.url + "/api/v1/control",
        json={"action": "acquire"},
        headers={**headers, "X-Client-Id": "lab-page"},
    )
    assert r.status_code == 200, r.text
    mine = r.json()["control"]
    assert mine["you"] is True and srv.state()["control"]["owner"] == mine["tag"]
    assert httpx.get(srv.url + "/healthz", headers={"Host": "arm2.lab"}).status_code == 200
    r = httpx.get(srv.url + "/api/v1/state", headers={"Host": f"{REBIND}:{srv.port}"})
    assert r.status_code == 421
    assert r.json()["error"]["allowed"]["hosts"] == ["arm2.lab", "localhost", "pendant.lab"]


def test_banner_off_loopback_says_how_names_are_accepted():
    settings = cli.settings_from_args(parse("--host", "0.0.0.0", "--allow-host", "pendant.lab"))
    assert settings.allow_hosts == ("pendant.lab",)
    text = "\n".join(cli.banner(settings))
    assert "--allow-host" in text and "pendant.lab" in text and "IP address" in text
