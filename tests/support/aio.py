"""asyncio helpers for tests that drive the async link from a plain test function."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable


async def until(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not (result := pred()):
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.01)
    return result


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


async def async_wait_for(
    cond: Callable[[], object], timeout: float = 3.0, what: str = "condition"
) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.005)
