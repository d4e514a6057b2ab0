"""viser's buffers are woken from many threads (the twin's updates, the callbacks); the
wake-up must never break on a busy machine (CI saw "deque mutated during iteration" from a
panel's text set by the twin's thread)."""

from __future__ import annotations

import asyncio
import sys
import threading

from viser.infra._async_message_buffer import AsyncMessageBuffer

from app.viewer import gate, loop_safe


def _hammer(event_for, seconds: float = 1.5) -> tuple[list[Exception], int]:
    """64 tasks wait on and clear the event in its loop while two threads set it as viser's
    buffer does (set, then set through call_soon_threadsafe); the errors and the wake-ups."""
    loop = asyncio.new_event_loop()
    event = event_for(loop)
    errors: list[Exception] = []
    done = threading.Event()
    woken = [0]

    async def waiter() -> None:
        while not done.is_set():
            await event.wait()
            event.clear()
            woken[0] += 1

    def setter() -> None:
        while not done.is_set():
            try:
                event.set()
                loop.call_soon_threadsafe(event.set)
            except Exception as exc:  # plain asyncio.Event: RuntimeError, InvalidStateError
                errors.append(exc)

    async def main() -> None:
        tasks = [asyncio.ensure_future(waiter()) for _ in range(64)]
        await asyncio.sleep(seconds)
        done.set()
        asyncio.Event.set(event)
        await asyncio.gather(*tasks)

    threads = [threading.Thread(target=setter) for _ in range(2)]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # threads switch often: the race shows within a second
    try:
        for t in threads:
            t.start()
        loop.run_until_complete(main())
    finally:
        done.set()
        for t in threads:
            t.join()
        sys.setswitchinterval(interval)
        loop.close()
    return errors, woken[0]


def test_a_loop_safe_event_set_from_threads_never_breaks_and_still_wakes():
    assert loop_safe.install()
    buffer = AsyncMessageBuffer(asyncio.new_event_loop(), persistent_messages=False)
    assert isinstance(buffer.message_event, loop_safe.LoopSafeEvent)
    assert isinstance(buffer.flush_event, loop_safe.LoopSafeEvent)
    errors, woken = _hammer(loop_safe.LoopSafeEvent)
    assert errors == []
    assert woken > 100  # the waiters were woken by the threads' sets, many times


def test_a_set_on_a_closed_loop_is_dropped_quietly():
    loop = asyncio.new_event_loop()
    event = loop_safe.LoopSafeEvent(loop)
    loop.close()
    event.set()  # a write after the 3D view stopped
    assert not event.is_set()


def test_the_3d_view_server_buffers_are_loop_safe():
    server, _secret = gate.start(host="127.0.0.1", port=0, verbose=False)
    try:
        buffer = server._websock_server._broadcast_buffer  # viser's own, built in its thread
        assert isinstance(buffer.message_event, loop_safe.LoopSafeEvent)
        assert buffer.message_event._home is server.get_event_loop()
    finally:
        gate.stop(server)
