"""The same-origin relay: viser's page and WebSocket through the pendant's port, with a real
viser server and a real uvicorn on 127.0.0.1."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator
from types import SimpleNamespace

import httpx
import pytest
import uvicorn
import viser
import websockets
from fastapi import FastAPI

from app.viewer import _token_checker, relay
from tests.server.conftest import free_port, wait_for

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def viser_server() -> Iterator[viser.ViserServer]:
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    server.scene.add_frame("/hello")
    yield server
    server.stop()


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


def _app(viser_port: int, token: str | None) -> FastAPI:
    app = FastAPI()
    app.state.settings = SimpleNamespace(token=token)
    relay.install(app, relay.make_routes(viser_port, _token_checker(app)))
    return app


@pytest.fixture(scope="module")
def open_host(viser_server) -> Iterator[str]:
    yield from _serve(_app(viser_server.get_port(), None))


@pytest.fixture(scope="module")
def token_host(viser_server) -> Iterator[str]:
    yield from _serve(_app(viser_server.get_port(), "s3cret"))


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


def test_relay_reports_a_missing_viser_server():
    app = _app(free_port(), None)  # nothing listens there
    for host in _serve(app):
        with pytest.raises((websockets.InvalidStatus, websockets.ConnectionClosed)):
            asyncio.run(_first_frames(f"ws://{host}/viser"))
