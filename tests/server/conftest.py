"""Fixtures for the server tests: ``server_factory(*extra_args, data=None, wait_link=True)``
starts a real ``armpendant serve`` (stopped at the end of the test); ``server`` is one shared
per test module; ``ws_factory`` opens real WebSocket clients. Helpers: tests/support/server.py.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.support.server import ServerProcess, WsClient, start_server


@pytest.fixture
def server_factory(tmp_path: Path) -> Iterator[Callable[..., ServerProcess]]:
    started: list[ServerProcess] = []

    def factory(*extra: str, **kw) -> ServerProcess:
        srv = start_server(tmp_path, *extra, **kw)
        started.append(srv)
        return srv

    yield factory
    for srv in started:
        srv.stop()
    for srv in started:
        srv.assert_no_tracebacks()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = start_server(tmp_path_factory.mktemp("serve"))
    yield srv
    srv.stop()
    srv.assert_no_tracebacks()


@pytest.fixture
def ws_factory() -> Iterator[Callable[..., WsClient]]:
    opened: list[WsClient] = []

    def factory(srv: ServerProcess, client_id: str, **kw) -> WsClient:
        c = WsClient(srv, client_id, **kw)
        opened.append(c)
        return c

    yield factory
    for c in opened:
        c.close()
