"""A real ``armpendant serve`` in a subprocess on 127.0.0.1, and clients for it (REST, a real
WebSocket): the helpers every area's tests share. Waits are on conditions with timeouts, never
fixed sleeps.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import ssl
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from app.server import cli

REPO = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(
    predicate: Callable[[], object],
    timeout: float = 5.0,
    interval: float = 0.02,
    what: str = "condition",
):
    """Poll ``predicate`` until it returns something truthy; fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    last_exc: Exception | None = None
    while time.monotonic() < deadline:
        try:
            value = predicate()
            if value:
                return value
        except Exception as exc:  # the server may not be up yet
            last_exc = exc
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last error: {last_exc})")


@dataclass
class ServerProcess:
    proc: subprocess.Popen
    port: int
    data: Path
    log: Path
    token: str | None = None
    host: str = "127.0.0.1"
    cafile: str | None = None  # served over https with this (self-signed) certificate
    _clients: list[httpx.Client] = field(default_factory=list)

    @property
    def url(self) -> str:
        return f"{'https' if self.cafile else 'http'}://{self.host}:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"{'wss' if self.cafile else 'ws'}://{self.host}:{self.port}/api/v1/ws"

    @property
    def verify(self) -> ssl.SSLContext | bool:
        """What a client trusts: the server's own certificate, or the default for http."""
        return ssl.create_default_context(cafile=self.cafile) if self.cafile else True

    def client(
        self, client_id: str = "test", name: str | None = None, token: str | None = None
    ) -> httpx.Client:
        """An httpx client on ``/api/v1`` that sends the client id (and the token, if any)."""
        headers = {"X-Client-Id": client_id}
        if name:
            headers["X-Client-Name"] = name
        tok = token if token is not None else self.token
        if tok:
            headers["Authorization"] = f"Bearer {tok}"
        c = httpx.Client(
            base_url=self.url + "/api/v1", headers=headers, timeout=10.0, verify=self.verify
        )
        self._clients.append(c)
        return c

    def state(self) -> dict:
        return httpx.get(self.url + "/api/v1/state", timeout=5.0, verify=self.verify).json()

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def stop(self) -> None:
        for c in self._clients:
            c.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)

    def assert_no_tracebacks(self) -> None:
        """A server that logged an exception hid a bug, even if every request looked fine."""
        out = self.output()
        assert "Traceback (most recent call last)" not in out, f"the server logged:\n{out[-6000:]}"


def start_server(
    tmp: Path,
    *extra: str,
    data: Path | None = None,
    wait_link: bool = True,
    serial: str | None = "sim",  # None: no --serial (the remembered port, else sim)
    port: int | None = None,
    timeout: float = 60.0,  # an upper bound: a busy 2-core machine starts a server slowly
) -> ServerProcess:
    port = port or free_port()
    data = data or (tmp / "data")
    log = tmp / f"serve-{port}.log"
    cmd = [
        sys.executable,
        "-m",
        "app",
        "serve",
        *(["--serial", serial] if serial is not None else []),
        "--port",
        str(port),
        "--data",
        str(data),
        "--no-viewer",
        *extra,
    ]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT, env=env)
    host = "127.0.0.1"
    if "--host" in extra:
        host = extra[list(extra).index("--host") + 1]
    token = None
    if "--token" in extra:
        token = extra[list(extra).index("--token") + 1]
    cafile = None
    if "--ssl-certfile" in extra:
        cafile = extra[list(extra).index("--ssl-certfile") + 1]
    srv = ServerProcess(
        proc=proc,
        port=port,
        data=data,
        log=log,
        token=token,
        host=host if host not in ("0.0.0.0", "::") else "127.0.0.1",
        cafile=cafile,
    )

    def healthy():
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}:\n{srv.output()}")
        r = httpx.get(srv.url + "/healthz", timeout=1.0, verify=srv.verify)
        if not wait_link:  # up, whatever the link: 200 ok or 503 degraded
            return r.status_code in (200, 503) and "status" in r.json()
        return r.status_code == 200 and r.json().get("link") == "connected"

    try:
        wait_for(healthy, timeout=timeout, interval=0.05, what="server /healthz")
    except BaseException:
        output = srv.output()
        srv.stop()
        raise AssertionError(f"server did not come up; its output:\n{output}") from None
    return srv


def joint_settled_at(srv, value: float, what: str, joint: int = 0, timeout: float = 30.0) -> None:
    """Wait until ``joint`` (0-based) is within 0.2 degrees of ``value`` with the arm idle;
    on a timeout, say where the arm is and what the server logged (``srv``: anything with
    ``state()`` and ``output()``, a ServerProcess or the browser tests' Pendant)."""

    def there() -> bool:
        s = srv.state()
        return abs(s["joints"][joint] - value) < 0.2 and s["mode"] == "idle"

    try:
        wait_for(there, timeout=timeout, what=what)
    except AssertionError as e:
        raise AssertionError(
            f"{e}; state {srv.state()}; server log:\n{srv.output()[-3000:]}"
        ) from None


def later_state(srv, seconds: float, since: float | None = None, timeout: float = 60.0) -> dict:
    """The first state whose server ``time`` is ``seconds`` past ``since`` (a state's time;
    default: the state now): "a while later" by the server's clock, not a fixed sleep."""
    start = srv.state()["time"] if since is None else since
    return wait_for(
        lambda: (s := srv.state())["time"] >= start + seconds and s,
        timeout,
        what=f"{seconds} s more by the server's clock",
    )


def confirmed_client(srv: ServerProcess, client_id: str = "test", **kw) -> httpx.Client:
    """A client holding control of a server whose power-up pose is confirmed."""
    c = srv.client(client_id, **kw)
    c.post("/control", json={"action": "takeover"}).raise_for_status()
    c.post("/reset", json={})
    r = c.post("/confirm", json={})
    assert r.status_code == 200, r.text
    wait_for(lambda: srv.state()["mode"] == "idle", 15, what="mode idle after confirm")
    return c


class WsClient:
    """A real WebSocket client (``websockets``) reading in a thread; messages kept in order."""

    def __init__(
        self,
        srv: ServerProcess,
        client_id: str,
        name: str | None = None,
        token: str | None = None,
        hello: bool = True,
    ) -> None:
        import threading

        from websockets.sync.client import connect

        self.client_id = client_id
        self.tag: str | None = None  # what the state shows for this client (from hello)
        tls = srv.verify if srv.cafile else None
        self.ws = connect(srv.ws_url, open_timeout=5, max_size=None, ssl=tls)
        self.messages: list[dict] = []
        self.cond = threading.Condition()
        self.closed = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        if hello:
            msg = {"type": "hello", "client_id": client_id, "name": name or client_id}
            tok = token if token is not None else srv.token
            if tok:
                msg["token"] = tok
            self.send(msg)
            self.wait(
                lambda m: m.get("type") == "ack" and m.get("for") == "hello", what="hello ack"
            )
            self.tag = self.wait(lambda m: m.get("type") == "hello", what="hello reply")["tag"]

    def _read(self) -> None:
        import json

        try:
            for raw in self.ws:
                with self.cond:
                    self.messages.append(json.loads(raw))
                    self.cond.notify_all()
        except Exception:
            pass
        with self.cond:
            self.closed = True
            self.cond.notify_all()

    def send(self, msg: dict | str | bytes) -> None:
        import json

        self.ws.send(msg if isinstance(msg, str | bytes) else json.dumps(msg))

    def mark(self) -> int:
        with self.cond:
            return len(self.messages)

    def wait(
        self,
        pred: Callable[[dict], bool],
        timeout: float = 5.0,
        since: int = 0,
        what: str = "message",
    ) -> dict:
        deadline = time.monotonic() + timeout
        with self.cond:
            i = since
            while True:
                while i < len(self.messages):
                    if pred(self.messages[i]):
                        return self.messages[i]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0 or self.closed:
                    kinds = [m.get("type") for m in self.messages[since:]][-20:]
                    raise AssertionError(
                        f"no {what} within {timeout} s (closed={self.closed}, last types {kinds})"
                    )
                self.cond.wait(left)

    def request(self, msg: dict, timeout: float = 5.0) -> dict:
        """Send with an id; return the ack or error that refers to it."""
        import uuid

        ref = uuid.uuid4().hex[:8]
        since = self.mark()
        self.send({**msg, "id": ref})
        return self.wait(
            lambda m: m.get("ref") == ref and m.get("type") in ("ack", "error"),
            timeout,
            since,
            what=f"reply to {msg.get('type')}",
        )

    def state(
        self,
        pred: Callable[[dict], bool] = lambda s: True,
        timeout: float = 5.0,
        since: int | None = None,
        what: str = "state",
    ) -> dict:
        return self.wait(
            lambda m: m.get("type") == "state" and pred(m),
            timeout,
            self.mark() if since is None else since,
            what=what,
        )

    def states(self, since: int = 0) -> list[dict]:
        with self.cond:
            return [m for m in self.messages[since:] if m.get("type") == "state"]

    def close(self) -> None:
        self.ws.close()
        self._thread.join(timeout=5)


def parse_serve_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cli.register(sub)
    return parser.parse_args(["serve", *argv])
