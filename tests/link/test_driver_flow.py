"""Flow control, jog streaming (latest wins) and the thread-safe E-stop, on a real pty."""

from __future__ import annotations

import asyncio
import threading

from app.link import ArmLink, CommandRefused
from tests.link.conftest import async_wait_for

HOME = [0, 0, 0, 0, 0, 45]


async def connected(url: str, baud: int) -> ArmLink:
    link = ArmLink(url, baud)
    await link.start()
    await link.wait_connected()
    await link.power_up(HOME)
    return link


def test_window_never_exceeds_rx_and_nothing_overruns() -> None:
    async def main() -> None:
        link = await connected("sim", 9600)
        try:
            bodies = [f"M {i % 50} 0 0 0 0 F90" for i in range(25)]
            results = await asyncio.gather(
                *(link.command(b, timeout=10) for b in bodies), return_exceptions=True
            )
            assert all(r == [] for r in results), results
            assert 40 < link.stats.max_inflight_bytes <= 63  # pipelined, within the window
            assert link.sim.arm.stats.overruns == 0
            assert link.sim.arm.targets[0] == 24
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(main(), 60))


def test_jog_latest_wins_when_window_is_full() -> None:
    async def main() -> None:
        link = await connected("sim", 9600)
        try:
            setpoints = [[float(i), 0, 0, 0, 0] for i in range(1, 11)]
            results = await asyncio.gather(*(link.jog(q) for q in setpoints))
            assert results[-1] is True
            assert False in results  # some were replaced before they were sent
            assert link.stats.superseded_jogs == results.count(False)
            await async_wait_for(lambda: link.sim.arm.targets[0] == 10, what="latest target")
            assert link.sim.arm.stats.overruns == 0
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(main(), 60))


def test_estop_from_another_thread_stops_at_once() -> None:
    async def main() -> None:
        link = await connected("sim", 115200)
        try:
            await link.move([80, 0, 0, 0, 0], speed=20)
            await async_wait_for(lambda: link.sim.arm.current[0] > 1, what="moving")
            t = threading.Thread(target=link.estop)
            t.start()
            t.join()
            await async_wait_for(lambda: link.sim.arm.state == "Stop", 1, "stop")
            assert link.sim.arm.targets[0] < 80
            try:
                await link.jog([1, 0, 0, 0, 0])
                raise AssertionError("jog accepted while stopped")
            except CommandRefused as exc:
                assert exc.code == 7
            await link.clear()
            await async_wait_for(lambda: link.status.state == "Idle", what="cleared")
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(main(), 60))
