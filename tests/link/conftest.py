"""Fixtures for the link tests: a simulated arm on a real pty, and an ``ArmLink`` on it."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterator

import pytest

from app.link.pty_sim import PtySim, start_pty_sim


@pytest.fixture
def pty_sim() -> Iterator[PtySim]:
    sim = start_pty_sim(115200)
    try:
        yield sim
    finally:
        sim.stop()


def wait_for(cond: Callable[[], object], timeout: float = 3.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


async def async_wait_for(
    cond: Callable[[], object], timeout: float = 3.0, what: str = "condition"
) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.005)
