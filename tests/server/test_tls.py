"""https for the pendant (issue 15 item 2): a phone installs the page as an app, with its
offline shell, only from a secure origin, so ``serve`` takes a certificate. Over https the
page, the API, the WebSocket and the E-stop work as over http, with the same Origin and
token rules, and a half-given or missing certificate is a clear start-up error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.conftest import REPO, require_tool
from tests.support.server import WsClient, confirmed_client, start_server


@pytest.fixture(scope="module")
def cert(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str]:
    """A self-signed certificate for 127.0.0.1, as a user makes one (docs/install-app.md)."""
    require_tool("openssl")
    d = tmp_path_factory.mktemp("tls")
    cert, key = d / "cert.pem", d / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "2",
            "-keyout",
            str(key),
            "-out",
            str(cert),
            "-subj",
            "/CN=armpendant",
            "-addext",
            "subjectAltName=IP:127.0.0.1,DNS:localhost",
        ],
        check=True,
        capture_output=True,
    )
    return str(cert), str(key)


def test_page_api_websocket_and_estop_over_https(tmp_path, cert):
    srv = start_server(tmp_path, "--ssl-certfile", cert[0], "--ssl-keyfile", cert[1])
    try:
        assert f"pendant page  https://127.0.0.1:{srv.port}/" in srv.output()
        page = httpx.get(srv.url + "/", verify=srv.verify, timeout=10)
        assert page.status_code == 200 and "<html" in page.text.lower()
        arm = confirmed_client(srv, "tls-arm")
        ws = WsClient(srv, "tls-watch")
        try:
            first = ws.state()
            assert first["link"]["status"] == "connected"
            j0 = first["joints"][0]
            r = arm.post("/jog", json={"mode": "joint", "axis": 1, "direction": 1, "step": 2})
            assert r.status_code == 200, r.text
            ws.state(lambda s: abs(s["joints"][0] - (j0 + 2)) < 0.2, 20, what="J1 2 deg on")
            # the same door rules as over http: a foreign page may not drive the arm
            foreign = arm.post(
                "/move",
                json={"joints": [0, 0, 0, 0, 0]},
                headers={"Origin": "https://evil.example"},
            )
            assert foreign.status_code == 403, foreign.text
            assert httpx.post(srv.url + "/api/v1/estop", verify=srv.verify, timeout=10).is_success
            ws.state(lambda s: s["estop"], timeout=10, what="the E-stop over wss")
        finally:
            ws.close()
        # plain http to the https port gets no page and moves nothing
        with pytest.raises(httpx.HTTPError):
            r = httpx.get(f"http://127.0.0.1:{srv.port}/api/v1/state", timeout=5)
            r.raise_for_status()
    finally:
        srv.stop()
    srv.assert_no_tracebacks()


@pytest.mark.parametrize(
    "flags, says",
    [
        (["--ssl-certfile", "{cert}"], "needs both --ssl-certfile and --ssl-keyfile"),
        (["--ssl-certfile", "{cert}", "--ssl-keyfile", "{missing}"], "no such file"),
    ],
)
def test_a_half_given_certificate_is_a_clear_error(tmp_path: Path, cert, flags, says):
    args = [f.format(cert=cert[0], missing=tmp_path / "nope.pem") for f in flags]
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "app",
            "serve",
            "--serial",
            "sim",
            "--port",
            "0",
            "--data",
            str(tmp_path / "data"),
            "--no-viewer",
            *args,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and says in done.stderr, (done.returncode, done.stderr)
