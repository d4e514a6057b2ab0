"""Each injected fault against ArmLink on a real pty: the driver reports it, the arm does not
move on corrupted input, and the link comes back (re-handshaking, never replaying motion)."""

from __future__ import annotations

import asyncio
import time

import pytest

from app.link import ArmLink, CommandRefused, LinkDown, LinkEvent
from tests.link.conftest import async_wait_for
from tests.support.link_harness import HOME, Harness, run_with_link


def test_corrupted_command_is_refused_and_arm_does_not_move() -> None:
    async def body(h: Harness) -> None:
        h.arm.faults.corrupt_next(1, after=4)  # a byte inside the next line
        with pytest.raises(CommandRefused) as exc:
            await h.link.move([30, 0, 0, 0, 0])
        assert exc.value.code in (2, 3)
        assert "refused" in h.kinds()
        assert h.arm.targets == HOME and h.arm.current == HOME
        assert h.link.state == "connected"
        await h.link.move([30, 0, 0, 0, 0])  # the link is fine afterwards
        assert h.arm.targets[0] == 30

    run_with_link(body)


def test_random_corruption_never_moves_the_arm() -> None:
    async def body(h: Harness) -> None:
        h.arm.faults.set_rates(corrupt=0.05)
        refused = 0
        for i in range(40):
            q = [10 + i * 0.1, 0, 0, 0, 0]
            try:
                await h.link.move(q)
            except CommandRefused:
                refused += 1
                continue
            except (LinkDown, TimeoutError):  # a corrupted newline merges lines
                await async_wait_for(lambda: h.link.state == "connected", 6, "back")
                continue
            assert h.arm.targets[0] == q[0]  # every accepted line is exactly what was sent
        h.arm.faults.clear()
        assert refused > 0
        await h.link.move([1, 2, 3, 4, 5])
        assert h.arm.targets[:5] == [1, 2, 3, 4, 5]

    run_with_link(body)


def test_dropped_newline_is_detected_and_link_recovers() -> None:
    async def body(h: Harness) -> None:
        first = "M 20 0 0 0 0"
        h.arm.faults.drop_next(1, after=len(first) + 3)  # the newline: two lines become one
        a = asyncio.ensure_future(h.link.move([20, 0, 0, 0, 0]))
        b = asyncio.ensure_future(h.link.move([25, 0, 0, 0, 0]))
        results = await asyncio.gather(a, b, return_exceptions=True)
        assert all(isinstance(r, (LinkDown, CommandRefused)) for r in results), results
        await h.reconnected()
        assert "lost" in h.kinds()
        assert h.arm.targets == HOME  # the merged line was refused, nothing replayed
        await h.link.move([5, 0, 0, 0, 0])
        assert h.arm.targets[0] == 5

    run_with_link(body, reply_timeout=0.3)


def test_garbage_from_the_arm_is_reported_then_link_lost_and_back() -> None:
    async def body(h: Harness) -> None:
        h.arm.faults.corrupt_next(1, direction="tx", after=3)  # inside the next status report
        await async_wait_for(lambda: "garbage" in h.kinds(), 2, "garbage event")
        assert h.link.state == "connected"  # one bad line is not a lost link
        h.arm.faults.set_rates(corrupt=0.5, direction="tx")
        await async_wait_for(lambda: "lost" in h.kinds(), 3, "lost on a garbage run")
        h.arm.faults.clear()
        await h.reconnected()
        await h.link.halt()

    run_with_link(body)


def test_stall_is_detected_and_stale_motion_is_never_replayed() -> None:
    async def body(h: Harness) -> None:
        h.arm.stall(2.0)
        t0 = time.monotonic()
        with pytest.raises((LinkDown, TimeoutError)):
            await h.link.move([40, 0, 0, 0, 0])  # sits in the ring of a stalled arm
        await async_wait_for(lambda: "lost" in h.kinds(), 2, "lost")
        lost = next(e for e in h.events if e.kind == "lost")
        assert lost.at - t0 < 1.5, "no status for 3 report periods must be noticed quickly"
        assert "dropped" in h.kinds()
        await h.reconnected()
        # reconnect sent Ctrl-X, which discarded the stale line: the arm never moved
        assert h.arm.targets == HOME and h.arm.current == HOME
        assert h.link.status is not None and h.link.status.state == "Idle"

    run_with_link(body)


def test_unplugged_cable_is_reported_and_link_comes_back() -> None:
    async def body(h: Harness) -> None:
        h.sim.disconnect(down_for=0.5)
        await async_wait_for(lambda: h.link.state != "connected", 2, "lost")
        with pytest.raises(LinkDown):
            await h.link.move([10, 0, 0, 0, 0])
        # the state turns before the event is sent (the port closes in between): wait for it
        await async_wait_for(
            lambda: any(e.kind == "lost" and "failed" in e.message for e in h.events),
            2,
            "a lost event saying what failed",
        )
        await h.reconnected()
        await h.link.move([10, 0, 0, 0, 0])
        assert h.arm.targets[0] == 10

    run_with_link(body)


def test_sim_url_survives_disconnect() -> None:
    async def main() -> None:
        link = ArmLink("sim", backoff=(0.05, 0.4))
        await link.start()
        try:
            await link.wait_connected()
            link.sim.disconnect(down_for=0.3)
            await async_wait_for(lambda: link.stats.connects >= 2, 6, "reconnect")
            assert link.state == "connected" and link.sim.connected
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(main(), 30))


def test_port_gone_for_good_keeps_retrying_without_blocking() -> None:
    async def body(h: Harness) -> None:
        h.sim.disconnect(down_for=None)
        await async_wait_for(lambda: h.kinds().count("lost") >= 3, 5, "repeated lost reports")
        assert h.link.state in ("lost", "connecting")
        h.sim.reconnect()
        await h.reconnected()

    run_with_link(body)


def test_loop_url_without_an_arm_reports_failed_handshake() -> None:
    async def main() -> None:
        link = ArmLink("loop://", handshake_timeout=0.5, backoff=(0.05, 0.1))
        events: list[LinkEvent] = []
        link.add_listener(lambda e: events.append(e) if isinstance(e, LinkEvent) else None)
        await link.start()
        try:
            await async_wait_for(lambda: any(e.kind == "lost" for e in events), 3, "lost")
            assert "no answer from the arm on loop://" in events[0].message
            assert "armpendant flash" in events[0].message and "9600" in events[0].message
            with pytest.raises(LinkDown):
                await link.halt()
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(main(), 30))


def test_arm_reset_is_a_lost_link_and_comes_back_limp() -> None:
    async def body(h: Harness) -> None:
        h.arm.reboot()  # brown-out: the arm forgets it was powered
        await h.reconnected()
        assert any(e.kind == "lost" and "reset" in e.message for e in h.events), h.events
        assert h.link.status.state == "Limp"  # the server decides when to send P again
        with pytest.raises(CommandRefused) as exc:
            await h.link.move([1, 0, 0, 0, 0])
        assert exc.value.code == 8

    run_with_link(body)


def test_an_arm_speaking_another_protocol_is_refused_with_what_to_do() -> None:
    """The $I reply of a firmware from another release: the link says which firmware, both
    protocol versions and what to do, instead of "unsupported arm: P:2"."""
    with pytest.raises(ValueError) as err:
        ArmLink._parse_info(["[INFO|FW:armpendant-uno|V:0.9.0|P:2|CH:6|RX:63|DM:500|EE:1]"])
    text = str(err.value)
    assert "armpendant-uno 0.9.0 speaks protocol 2" in text
    assert "this pendant speaks protocol 1" in text and "armpendant flash" in text
