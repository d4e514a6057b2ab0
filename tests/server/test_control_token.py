"""Bind address, token and CORS rules; the serve banner."""

from __future__ import annotations

import httpx
import pytest

from app.server import cli
from app.server.errors import Refusal
from app.server.security import ControlLock, bearer, check_token
from app.server.settings import is_loopback
from tests.support.server import parse_serve_args as parse


@pytest.mark.parametrize(
    "host,loop",
    [
        ("127.0.0.1", True),
        ("127.1.2.3", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("192.168.1.20", False),
        ("::", False),
    ],
)
def test_loopback_rule(host, loop):
    assert is_loopback(host) is loop
    settings = cli.settings_from_args(parse("--host", host))
    assert (settings.token is None) is loop  # off loopback a token is generated
    banner = "\n".join(cli.banner(settings))
    assert ("token" in banner) is (not loop)
    if not loop:
        assert settings.token in banner and len(settings.token) >= 20


def test_an_explicit_token_is_kept_and_required_even_on_loopback():
    settings = cli.settings_from_args(parse("--token", "abc"))
    assert settings.token == "abc"
    check_token("abc", bearer("Bearer abc"))
    for presented in (None, "", "abd", "Bearer abc"):
        with pytest.raises(Refusal) as err:
            check_token("abc", presented)
        assert err.value.code == "unauthorized" and err.value.status == 401
    assert bearer("Basic abc") is None


def test_control_lock_rules():
    lock = ControlLock()
    lock.ensure("a", "tablet")
    assert lock.snapshot() == {"owner": lock.tag_of("a"), "owner_name": "tablet"}
    assert lock.tag_of("a") != "a" and lock.tag_of("a") != lock.tag_of("b")
    with pytest.raises(Refusal) as err:
        lock.ensure("b")
    assert err.value.code == "not_in_control" and "tablet" in err.value.message
    assert not lock.release("b")
    assert lock.takeover("b", "phone") == "a"
    assert lock.release("b") and lock.owner is None


def test_banner_urls_and_cors_closed_by_default(server_factory):
    srv = server_factory("--cors", "http://allowed.example")
    out = srv.output()
    assert f"http://127.0.0.1:{srv.port}/" in out and "/docs" in out
    evil = httpx.get(srv.url + "/api/v1/state", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in evil.headers
    ok = httpx.get(srv.url + "/api/v1/state", headers={"Origin": "http://allowed.example"})
    assert ok.headers["access-control-allow-origin"] == "http://allowed.example"


def test_no_cors_header_without_cors_option(server):
    r = httpx.get(server.url + "/api/v1/state", headers={"Origin": "http://allowed.example"})
    assert "access-control-allow-origin" not in r.headers
    pre = httpx.options(
        server.url + "/api/v1/move",
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"},
    )
    assert "access-control-allow-origin" not in pre.headers


def test_web_pages_from_other_origins_cannot_drive_the_arm(server):
    import websockets.sync.client as wsc
    from websockets.exceptions import InvalidStatus

    own = f"http://127.0.0.1:{server.port}"
    evil = {"Origin": "http://evil.example", "X-Client-Id": "evil"}
    r = httpx.post(server.url + "/api/v1/confirm", headers=evil)
    assert r.status_code == 403 and r.json()["error"]["code"] == "unauthorized"
    assert "--cors" in r.json()["error"]["message"]
    assert httpx.post(server.url + "/api/v1/estop", headers=evil).status_code == 200
    r = httpx.post(server.url + "/api/v1/reset", headers={"Origin": own, "X-Client-Id": "me"})
    assert r.status_code == 200  # the pendant's own page
    with pytest.raises(InvalidStatus):
        wsc.connect(server.ws_url, origin="http://evil.example", open_timeout=5)
    with wsc.connect(server.ws_url, origin=own, open_timeout=5) as ws:
        ws.send('{"type": "hello", "client_id": "me"}')
        assert ws.recv(timeout=5)
