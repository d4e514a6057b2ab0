"""Real-browser fixtures (the helpers are in tests/support/browser.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import require_tool
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS, Pendant, serve


@pytest.fixture(scope="module")
def pendant(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pendant]:
    """``armpendant serve --serial sim`` with the 3D view, on free loopback ports."""
    with serve(tmp_path_factory.mktemp("pendant")) as srv:
        yield srv


@pytest.fixture
def fresh_pendant(tmp_path: Path) -> Iterator[Pendant]:
    """A pendant of its own for one test: the arm just powered up, pose not confirmed."""
    with serve(tmp_path) as srv:
        yield srv


@pytest.fixture(scope="module")
def browser():
    require_tool(CHROMIUM)
    from playwright.sync_api import sync_playwright

    # Playwright gives every launch a fresh temporary profile (its own user-data-dir).
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
