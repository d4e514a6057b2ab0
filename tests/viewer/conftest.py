"""The 3D-view tests that need a whole pendant: a real ``armpendant serve --serial sim`` with the
3D view on (its teardown fails on a logged traceback), as the browser tests start it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support.browser import Pendant, serve


@pytest.fixture(scope="module")
def pendant(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pendant]:
    with serve(tmp_path_factory.mktemp("pendant")) as srv:
        yield srv
