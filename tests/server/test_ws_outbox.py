"""The WebSocket outbox rules on a transport that does not drain (a client that stops
reading): on loopback the kernel buffers megabytes before a real socket blocks, so the
socket here is a gate the test opens. The real-server tests are in test_ws_load.py."""

from __future__ import annotations

import asyncio
import time

from app.server import ws_outbox
from app.server.ws_outbox import Budget, Outbox


class GatedSocket:
    """``send_text`` blocks while the gate is shut, like a socket whose peer does not read."""

    def __init__(self) -> None:
        self.gate = asyncio.Event()
        self.sent: list[str] = []
        self.closed: tuple[int, str] | None = None

    async def send_text(self, text: str) -> None:
        await self.gate.wait()
        self.sent.append(text)

    async def close(self, code: int, reason: str) -> None:
        await self.gate.wait()
        self.closed = (code, reason)


async def settle(cond, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "condition not met"
        await asyncio.sleep(0.001)


def test_state_frames_coalesce_and_replies_never_drop():
    async def run():
        sock = GatedSocket()
        out = Outbox(sock)
        sender = asyncio.create_task(out.run())
        for i in range(300):
            out.state(f"s{i}")
            if i % 30 == 0:
                out.put(f"r{i}")
        sock.gate.set()
        await settle(lambda: len(sock.sent) == 21)
        sender.cancel()
        return sock.sent, out.coalesced

    sent, coalesced = asyncio.run(run())
    # every reply, in order, each after the newest state frame made before it; the states
    # in between are coalesced; the newest state last
    expected = [m for i in range(0, 300, 30) for m in (f"s{i}", f"r{i}")] + ["s299"]
    assert sent == expected
    assert coalesced == 300 - 11


def test_a_client_that_does_not_read_is_closed_with_1013_and_a_reason():
    async def run():
        sock = GatedSocket()
        out = Outbox(sock)
        sender = asyncio.create_task(out.run())
        for i in range(ws_outbox.OUTBOX_MAX + 2):  # one is in flight, blocked in send_text
            out.put(f"e{i}")
            await asyncio.sleep(0)
        assert out.closing and out.close_code == 1013 and "too slow" in out.close_reason
        out.put("after")  # nothing is queued once it is closing
        sock.gate.set()  # the client reads again: the frame in flight, then the close
        await asyncio.wait_for(sender, 5)
        return sock

    sock = asyncio.run(run())
    assert sock.sent == ["e0"]
    assert sock.closed is not None and sock.closed[0] == 1013 and "too slow" in sock.closed[1]


def test_reading_pauses_while_the_clients_replies_pile_up():
    async def run():
        sock = GatedSocket()
        out = Outbox(sock)
        sender = asyncio.create_task(out.run())
        for i in range(ws_outbox.READ_PAUSE_AT):
            out.put(f"r{i}")
        room = asyncio.create_task(out.room())
        await asyncio.sleep(0.05)
        paused = not room.done()
        sock.gate.set()
        await asyncio.wait_for(room, 5)
        waiting = out.waiting
        sender.cancel()
        return paused, waiting

    paused, waiting = asyncio.run(run())
    assert paused
    assert waiting <= ws_outbox.READ_RESUME_AT


def test_the_budget_slows_a_flood_down_and_refuses_nothing():
    async def run():
        budget = Budget(rate=1000.0, burst=10)
        t0 = time.monotonic()
        for _ in range(60):
            await budget.take()
        return time.monotonic() - t0

    took = asyncio.run(run())
    assert took >= (60 - 10) / 1000 * 0.9  # all 60 taken, the 50 past the burst at 1000/s
