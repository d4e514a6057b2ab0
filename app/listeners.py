"""One listener fan-out for the link, the controller and the program runner."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, Generic, TypeVar

T = TypeVar("T")

log = logging.getLogger("armpendant")


class Listeners(Generic[T]):
    """Callbacks of one kind of message. ``notify`` calls each in turn; a broken one is
    logged and never stops the others (nor the caller: the link, the 50 Hz loop)."""

    def __init__(self, what: str) -> None:
        self.what = what
        self._cbs: list[Callable[[T], Any]] = []

    def add(self, cb: Callable[[T], Any]) -> Callable[[], None]:
        """Add ``cb``; returns the function that removes it again."""
        self._cbs.append(cb)
        return lambda: self._cbs.remove(cb) if cb in self._cbs else None

    def __bool__(self) -> bool:
        return bool(self._cbs)

    def notify(self, message: T) -> None:
        for cb in list(self._cbs):
            try:
                cb(message)
            except Exception:
                log.exception("%s listener failed", self.what)
