"""An ArmLink on the simulated arm's pty, recording its events and the event loop's lag."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable

from app.link import ArmLink, LinkEvent
from tests.support.aio import async_wait_for

HOME = [0, 0, 0, 0, 0, 45]


class Harness:
    """An ArmLink on the sim's stable pty symlink, recording its events and loop lag."""

    def __init__(self, link: ArmLink, sim) -> None:
        self.link, self.sim, self.arm = link, sim, sim.arm
        self.events: list[LinkEvent] = []
        self.max_lag = 0.0
        link.add_listener(lambda e: self.events.append(e) if isinstance(e, LinkEvent) else None)

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]

    async def ticker(self) -> None:
        """Measures how long the event loop was ever kept from running (it must never block)."""
        last = time.monotonic()
        while True:
            await asyncio.sleep(0.01)
            now = time.monotonic()
            self.max_lag = max(self.max_lag, now - last - 0.01)
            last = now

    async def reconnected(self, timeout: float = 6.0) -> None:
        await async_wait_for(
            lambda: self.link.state == "connected" and self.link.stats.connects >= 2,
            timeout,
            "reconnect",
        )


def run_with_link(body: Callable[[Harness], Awaitable[None]], *, url: str | None = None, **kw):
    async def main() -> None:
        from app.link.pty_sim import start_pty_sim

        sim = start_pty_sim(115200)
        link = ArmLink(url or sim.link_path, 115200, backoff=(0.05, 0.4), **kw)
        h = Harness(link, sim)
        ticker = asyncio.create_task(h.ticker())
        await link.start()
        try:
            await link.wait_connected()
            await link.power_up(HOME)
            await body(h)
            assert h.max_lag < 0.6, f"event loop blocked for {h.max_lag:.3f} s"
        finally:
            ticker.cancel()
            await link.close()
            sim.stop()

    asyncio.run(asyncio.wait_for(main(), 60))
