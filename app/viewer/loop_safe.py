"""viser's message buffers, safe to write from any thread.

viser 1.1 wakes its senders by calling ``asyncio.Event.set()`` on the buffer's event from
whatever thread changed a scene or panel property (the twin's update thread, the callbacks'
executor), and again through ``call_soon_threadsafe``. ``asyncio.Event`` is not thread-safe:
the first call iterates the event's waiters while the loop thread adds and removes them, and a
busy machine sees ``RuntimeError: deque mutated during iteration`` (the property was buffered,
its wake-up was lost, the 3D view's update failed). :func:`install` gives every buffer viser
makes from then on events whose ``set()`` off their loop's thread is handed to that loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading

_lock = threading.Lock()
_installed = False


class LoopSafeEvent(asyncio.Event):
    """An ``asyncio.Event`` of ``loop`` whose ``set()`` may come from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._home = loop

    def set(self) -> None:
        try:
            on_home = asyncio.get_running_loop() is self._home
        except RuntimeError:  # no loop runs in this thread
            on_home = False
        if on_home:
            super().set()
            return
        with contextlib.suppress(RuntimeError):  # a closed loop: nobody is left to wake
            self._home.call_soon_threadsafe(asyncio.Event.set, self)


def install() -> bool:
    """Make viser's message buffers built after this call use :class:`LoopSafeEvent`; False
    when this viser has no such buffer (another version: left as it is)."""
    global _installed
    with _lock:
        if _installed:
            return True
        try:
            from viser.infra._async_message_buffer import AsyncMessageBuffer as cls
        except ImportError:
            return False
        built = cls.__init__

        def __init__(self, *args, **kwargs) -> None:
            built(self, *args, **kwargs)
            self.message_event = LoopSafeEvent(self.event_loop)
            self.flush_event = LoopSafeEvent(self.event_loop)

        cls.__init__ = __init__  # type: ignore[method-assign]
        _installed = True
        return True
