"""ArmLink against the simulated arm on a real pty, through pyserial."""

from __future__ import annotations

import asyncio

import pytest

from app.link import ArmLink, CommandRefused, LinkDown
from tests.link.conftest import async_wait_for

HOME = [0, 0, 0, 0, 0, 45]


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 30))


def test_sim_url_handshake_move_jog_status() -> None:
    async def main() -> None:
        link = ArmLink("sim")
        await link.start()
        try:
            await link.wait_connected()
            assert link.info is not None and link.info.firmware == "armpendant-sim"
            assert link.info.rx_window == 63 and len(link.info.channels) == 6
            await async_wait_for(lambda: link.status is not None, what="first status")
            assert link.status.state == "Limp"
            with pytest.raises(CommandRefused) as exc:
                await link.move([1, 0, 0, 0, 0])
            assert exc.value.code == 8
            await link.power_up(HOME)
            await link.move([10, -5, 5, 20, -10], 60, speed=90)
            await async_wait_for(
                lambda: link.status.state == "Idle" and link.status.angles[0] == 10,
                what="move done",
            )
            assert link.status.angles == (10, -5, 5, 20, -10, 60)
            assert await link.jog([12, -5, 5, 20, -10]) is True
            await async_wait_for(lambda: link.status.state == "Jog", what="jog state")
            # the deadman ends the jog when no further setpoint comes
            await async_wait_for(lambda: link.status.state == "Idle", what="deadman idle")
            assert link.status.angles[0] == 12
        finally:
            await link.close()
        assert link.state == "closed"
        with pytest.raises(LinkDown):
            await link.halt()

    run(main())


def test_driver_on_pty_path(pty_sim) -> None:
    async def main() -> None:
        link = ArmLink(pty_sim.path)
        await link.start()
        try:
            await link.wait_connected()
            await link.power_up(HOME)
            with pytest.raises(CommandRefused) as exc:
                await link.move([0, 0, 0, 0, 200])
            assert (exc.value.code, exc.value.detail) == (4, "ch5")
            assert pty_sim.arm.targets == HOME
            link.estop()
            await async_wait_for(lambda: link.status and link.status.state == "Stop", what="stop")
            with pytest.raises(CommandRefused) as exc:
                await link.jog([1, 0, 0, 0, 0])
            assert exc.value.code == 7
            await link.clear()
            await link.jog([1, 0, 0, 0, 0])
            await async_wait_for(lambda: pty_sim.arm.current[0] == 1, what="jog reached")
        finally:
            await link.close()

    run(main())


def test_second_link_on_the_same_port_is_refused(pty_sim) -> None:
    """The serial line is a door too: while one pendant holds the arm's port, another
    process opening it (a second pendant, a stray script) gets 'busy', never the arm."""

    async def main() -> None:
        first = ArmLink(pty_sim.path)
        await first.start()
        second = ArmLink(pty_sim.path)
        try:
            await first.wait_connected()
            await second.start()
            await async_wait_for(
                lambda: "is in use by another program" in second.last_error,
                what="the second open refused",
            )
            assert "close the other program" in second.last_error  # and what to do
            assert second.state != "connected"
            assert first.state == "connected"
            await first.power_up(HOME)  # the first pendant still drives its arm
        finally:
            await second.close()
            await first.close()

    run(main())


def test_the_embedded_sim_starved_for_a_second_keeps_the_link() -> None:
    """The embedded simulated arm runs in the server's process: held up 1.2 s (here its wire
    thread waits on its lock, as a starved host would hold it), the link stays up and its
    reports come back; a real arm's 0.6 s of silence still drops the link
    (test_driver_faults)."""
    import threading
    import time

    async def main() -> None:
        link = ArmLink("sim")
        events: list = []
        link.add_listener(lambda e: events.append(getattr(e, "kind", None)))
        await link.start()
        try:
            await link.wait_connected()
            await async_wait_for(lambda: link.status is not None, what="first status")
            seq = link.status.seq
            held, released = threading.Event(), threading.Event()

            def starve() -> None:
                with link.sim._lock:
                    held.set()
                    time.sleep(1.2)  # the scenario: the arm's loop starved this long
                released.set()

            threading.Thread(target=starve, daemon=True).start()
            await asyncio.to_thread(held.wait, 5)
            assert await asyncio.to_thread(released.wait, 30)
            await async_wait_for(lambda: link.status.seq != seq, what="reports again")
            assert link.state == "connected" and "lost" not in events, events
        finally:
            await link.close()

    run(main())
