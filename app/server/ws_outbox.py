"""The outgoing side of one WebSocket, and the budget on what one client may send.

Two kinds of outgoing message, two rules:

- state frames are coalesced: only the newest waits to be sent (a slow client sees fewer of
  them, never stale ones), and one made before a reply or an event goes out before it, so a
  client sees everything in the server's order;
- replies and events are never dropped: they wait in order in a bounded queue. A client that
  lets it fill (it does not read) is closed with code 1013 and a reason saying so.

The reader of a client's messages stops reading (TCP backpressure) while that client's own
replies pile up, and a client may send at most ``RATE`` messages/s (bursts of ``BURST``):
beyond that its messages are read more slowly, none refused. Readers and senders hand the
event loop back every ``SLICE_S``, so a flood cannot starve the motion loop, the link or the
other clients, and the server stays mostly idle (the OS then wakes it on time).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import deque

OUTBOX_MAX = 1024  # replies and events waiting to be sent; one more closes the client
READ_PAUSE_AT = 256  # this many of its replies waiting: stop reading the client's messages...
READ_RESUME_AT = 64  # ...until it has read them down to this
STALL_S = 10.0  # a client that reads none of its replies for this long is closed
RATE = 1000.0  # messages/s a client may send...
BURST = 1000  # ...in bursts of this many
SLICE_S = 0.001  # a reader or sender hands the event loop back at least this often
TOO_SLOW = 1013  # "try again later": the client did not keep up


class Outbox:
    """Newest state frame + a never-dropping queue of replies and events; ``run`` sends them."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self._queue: deque[str] = deque()
        self._state: str | None = None
        self._wake = asyncio.Event()
        self._drained = asyncio.Event()
        self._drained.set()
        self.coalesced = 0  # state frames replaced by a newer one before they went out
        self.sent = 0
        self.close_code: int | None = None
        self.close_reason: str | None = None

    @property
    def closing(self) -> bool:
        return self.close_reason is not None

    @property
    def waiting(self) -> int:
        return len(self._queue)

    def state(self, text: str) -> None:
        """The newest state frame; an unsent older one is replaced."""
        if self.closing:
            return
        if self._state is not None:
            self.coalesced += 1
        self._state = text
        self._wake.set()

    def put(self, text: str) -> None:
        """A reply or an event: sent in order, or the client is closed (never dropped)."""
        if self.closing:
            return
        if len(self._queue) >= OUTBOX_MAX:
            self.close(TOO_SLOW, f"client too slow: {OUTBOX_MAX} replies and events not read")
            return
        if self._state is not None:
            # the server's order: a state frame made before this reply or event goes first
            # (the page draws an event over the state it follows, e.g. a program's end)
            self._queue.append(self._state)
            self._state = None
        self._queue.append(text)
        if len(self._queue) >= READ_PAUSE_AT:
            self._drained.clear()
        self._wake.set()

    def close(self, code: int, reason: str) -> None:
        """Close the socket with ``code`` and ``reason`` (after what is being sent now)."""
        if self.close_reason is None:
            self.close_code, self.close_reason = code, reason[:120]
        self._drained.set()
        self._wake.set()

    async def room(self) -> None:
        """Wait (not reading) while this client's replies pile up; close it if it never reads."""
        if self._drained.is_set():
            return
        try:
            await asyncio.wait_for(self._drained.wait(), STALL_S)
        except TimeoutError:
            self.close(TOO_SLOW, f"client too slow: its replies were not read for {STALL_S:g} s")

    async def run(self) -> None:
        """The sender task: the queue in order, then the newest state frame."""
        pace = Slice()
        while not self.closing:
            if not self._queue and self._state is None:
                self._wake.clear()
                await self._wake.wait()
                continue
            if self._queue:
                text = self._queue.popleft()
                if len(self._queue) <= READ_RESUME_AT:
                    self._drained.set()
            else:
                text, self._state = self._state, None
            await self.ws.send_text(text)
            self.sent += 1
            await pace.step()  # a writable socket does not yield: let the others in
        with contextlib.suppress(Exception):  # the socket may be gone already
            await asyncio.wait_for(self.ws.close(self.close_code, self.close_reason), 2.0)


class Slice:
    """``await step()`` after each unit of work: yields to the event loop once ``SLICE_S`` of
    work has run without a pause (a message at a time would cost a loop pass per message)."""

    def __init__(self) -> None:
        self._since = time.monotonic()

    async def step(self) -> None:
        now = time.monotonic()
        if now - self._since >= SLICE_S:
            await asyncio.sleep(0)
            self._since = time.monotonic()


class Budget:
    """Token bucket on incoming messages: ``take`` waits when a client sends too fast."""

    def __init__(self, rate: float = RATE, burst: int = BURST) -> None:
        self.rate, self.burst = rate, float(burst)
        self.tokens = float(burst)
        self._at = time.monotonic()

    async def take(self) -> None:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self._at) * self.rate)
        self._at = now
        if self.tokens < 1.0:
            pause = (min(self.burst, 20.0) - self.tokens) / self.rate  # refill a few at once
            await asyncio.sleep(pause)
            return await self.take()
        self.tokens -= 1.0
