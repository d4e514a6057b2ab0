"""The same-origin relay: viser's page and WebSocket through the pendant's port, with a real
viser server (started locked, as the pendant starts it) and a real uvicorn on 127.0.0.1.
The relay admits by the API's rules (Host, Origin, token); viser's own port admits only it."""

from __future__ import annotations

import asyncio
import socket
import threading
from collections.abc import Iterator
from types import SimpleNamespace

import httpx
import pytest
import uvicorn
import viser
import websockets
from fastapi import FastAPI

from app.server.settings import Settings
from app.viewer import admission, gate, relay
from tests.support.server import free_port, wait_for

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def viser_server() -> Iterator[tuple[viser.ViserServer, str]]:
    server, secret = gate.start(host="127.0.0.1", port=0, verbose=False)
    server.scene.add_frame("/hello")
    yield server, secret
    gate.stop(server)


def _serve(app: FastAPI) -> Iterator[str]:
    port = free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="off")
    srv = uvicorn.Server(config)
    t = threading.Thread(target=srv.run, daemon=True)
    t.start()
    wait_for(lambda: srv.started, timeout=10, what="uvicorn started")
    yield f"127.0.0.1:{port}"
    srv.should_exit = True
    t.join(timeout=5)


def _app(viser, token: str | None = None, **settings) -> FastAPI:
    """The relay alone on an app, to the locked viser server ``(server, secret)``."""
    server, secret = viser
    app = FastAPI()
    app.state.settings = Settings(token=token, **settings)
    headers = {gate.RELAY_HEADER: secret}
    relay.install(app, relay.make_routes(server.get_port(), admission(app), None, headers))
    return app


@pytest.fixture(scope="module")
def open_host(viser_server) -> Iterator[str]:
    yield from _serve(_app(viser_server, cors_origins=("http://allowed.example",)))


@pytest.fixture(scope="module")
def token_host(viser_server) -> Iterator[str]:
    yield from _serve(_app(viser_server, "s3cret"))


def test_page_is_viser_client_and_embed_hides_the_panel_on_phones(open_host):
    r = httpx.get(f"http://{open_host}/viser/")
    assert r.status_code == 200 and "<title>Viser</title>" in r.text
    assert r.headers["content-encoding"] == "gzip"
    assert "armpendant-embed" not in r.text
    embed = httpx.get(f"http://{open_host}/viser/?embed=1")
    assert "armpendant-embed" in embed.text and "max-width: 575px" in embed.text
    assert httpx.head(f"http://{open_host}/viser/").status_code == 200
    redirect = httpx.get(f"http://{open_host}/viser?embed=1")
    assert redirect.status_code == 307 and redirect.headers["location"] == "/viser/?embed=1"


async def _first_frames(url: str, n: int = 1, **kw) -> tuple[str | None, list]:
    async with websockets.connect(url, subprotocols=[PROTOCOL], max_size=None, **kw) as ws:
        frames = [await asyncio.wait_for(ws.recv(), 5) for _ in range(n)]
        return ws.subprotocol, frames


def test_websocket_relay_passes_the_subprotocol_and_frames(open_host):
    proto, frames = asyncio.run(_first_frames(f"ws://{open_host}/viser"))
    assert proto == PROTOCOL
    assert all(isinstance(f, bytes) and f for f in frames)  # viser's msgpack frames


def test_relay_needs_the_token_when_the_server_has_one(token_host):
    with pytest.raises(websockets.InvalidStatus):  # closed before the handshake completes
        asyncio.run(_first_frames(f"ws://{token_host}/viser"))
    proto, _ = asyncio.run(
        _first_frames(
            f"ws://{token_host}/viser",
            additional_headers={"Cookie": f"{relay.TOKEN_COOKIE}=s3cret"},
        )
    )
    assert proto == PROTOCOL
    with pytest.raises(websockets.InvalidStatus):
        asyncio.run(
            _first_frames(
                f"ws://{token_host}/viser",
                additional_headers={"Cookie": f"{relay.TOKEN_COOKIE}=wrong"},
            )
        )


def _refusal(url: str, **kw) -> tuple[int, bytes]:
    with pytest.raises(websockets.InvalidStatus) as refused:
        asyncio.run(_first_frames(url, **kw))
    return refused.value.response.status_code, bytes(refused.value.response.body or b"")


def test_relay_refuses_a_foreign_origin_and_admits_its_own_and_cors(open_host):
    status, body = _refusal(f"ws://{open_host}/viser", origin="http://evil.example")
    assert status == 403 and b"unauthorized" in body and b"--cors" in body
    for origin in (f"http://{open_host}", "http://allowed.example", None):
        proto, _ = asyncio.run(_first_frames(f"ws://{open_host}/viser", origin=origin))
        assert proto == PROTOCOL


def test_relay_refuses_a_rebinding_host(open_host):
    """Host ``rebind.example`` with a matching Origin: the relay's own check (the app's
    Host middleware is not on this bare app)."""
    port = int(open_host.rsplit(":", 1)[1])
    status, body = _refusal(
        f"ws://rebind.example:{port}/viser",
        origin=f"http://rebind.example:{port}",
        sock=socket.create_connection(("127.0.0.1", port), timeout=5),
    )
    assert status == 421 and b"host_not_allowed" in body and b"--allow-host" in body


def test_viser_port_refuses_everyone_but_the_relay(viser_server):
    """Straight to viser's port, from any Origin, without the relay's secret (or with a wrong
    one): no WebSocket, not even its page."""
    url = f"ws://127.0.0.1:{viser_server[0].get_port()}"
    for kw in (
        {},
        {"origin": "http://evil.example"},
        {"additional_headers": {gate.RELAY_HEADER: "guess"}},
    ):
        status, body = _refusal(url, **kw)
        assert status == 403 and b"/viser/" in body, kw
    page = httpx.get(url.replace("ws:", "http:") + "/")
    assert page.status_code == 403 and "<html" not in page.text.lower()
    proto, _ = asyncio.run(
        _first_frames(url, additional_headers={gate.RELAY_HEADER: viser_server[1]})
    )
    assert proto == PROTOCOL  # the relay's way in


def test_relay_reports_a_missing_viser_server():
    app = _app((SimpleNamespace(get_port=free_port), "secret"))  # nothing listens there
    for host in _serve(app):
        with pytest.raises((websockets.InvalidStatus, websockets.ConnectionClosed)):
            asyncio.run(_first_frames(f"ws://{host}/viser"))
